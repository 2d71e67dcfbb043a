"""Loading effects by library name or from a user's file (``file.py:Class[:k=v,...]``).

An effect class loaded from a file lives in a module no other process can import by name,
so its instances are registered with ``copyreg`` to pickle as (file path, class name, the
file's text, instance state): a worker process (``parallel_map``, a Dask worker) rebuilds the
class from that text once, even where the file is not on its disk, and every instance from it.
"""

from __future__ import annotations

import copyreg
import hashlib
import importlib.util
import inspect
import os
import sys
from pathlib import Path
from typing import Any

from rotochute_sim.effects.contract import Effect, EffectError


def _parse_values(text: str, where: str) -> dict[str, float]:
    out = {}
    for item in filter(None, text.split(",")):
        key, eq, val = item.partition("=")
        if not eq:
            raise EffectError(f"{where}: expected NAME=VALUE, got '{item}'")
        try:
            out[key.strip()] = float(val)
        except ValueError:
            raise EffectError(f"{where}: '{val}' is not a number") from None
    return out


def library_effects() -> dict[str, type[Effect]]:
    """The project's effect library: name -> class."""
    from rotochute_sim.effects.library import LIBRARY

    return {cls.name: cls for cls in LIBRARY}


def effect_spec(effect: Effect, relative_to: str | Path | None = None) -> str | None:
    """How an overlay names an effect: its library name, or ``file.py:Class`` for one loaded from a user's file (the
    path relative to the directory ``relative_to`` where it can be, as apply_overlay resolves it); None for a class
    defined in this process only (a notebook's, a script's), which no file can name."""
    cls = type(effect)
    if library_effects().get(effect.name) is cls:
        return effect.name
    source = getattr(cls, "_rotochute_source", None)
    if source is None:
        return None
    path, cls_name, _ = source
    if relative_to is not None:
        try:
            path = os.path.relpath(path, Path(relative_to).resolve())
        except ValueError:  # another drive (Windows): keep it absolute
            pass
    return f"{path}:{cls_name}"


def load_effect(spec: str | Effect | type[Effect], values: dict[str, float] | None = None) -> Effect:
    """An effect from a library name or ``file.py:Class``, optionally ``...:k=v,k2=v2``."""
    if isinstance(spec, Effect):
        return spec
    if inspect.isclass(spec) and issubclass(spec, Effect):
        return spec(**(values or {}))
    text = str(spec)
    vals = dict(values or {})
    if ".py:" in text:
        path, _, rest = text.partition(".py:")
        path += ".py"
        cls_name, _, val_text = rest.partition(":")
        vals.update(_parse_values(val_text, text))
        cls = _class_from_file(Path(path), cls_name, text)
    else:
        name, _, val_text = text.partition(":")
        vals.update(_parse_values(val_text, text))
        lib = library_effects()
        if name not in lib:
            raise EffectError(f"unknown effect '{name}' (library: {', '.join(sorted(lib))}; or give file.py:ClassName)")
        cls = lib[name]
    return cls(**vals)


def _class_from_file(path: Path, cls_name: str, where: str) -> type[Effect]:
    if not path.is_file():
        raise EffectError(f"{where}: effect file '{path}' not found")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise EffectError(f"{where}: cannot read '{path}': {exc}") from None
    return _class_from_source(str(path.resolve()), cls_name, text, where)


#: (path, sha256 of the text, class name) -> class, so the instances a process unpickles share one class
_FROM_SOURCE: dict[tuple[str, str, str], type[Effect]] = {}


def _class_from_source(path: str, cls_name: str, text: str, where: str) -> type[Effect]:
    """The Effect subclass ``cls_name`` of a user's effect file, executed from its text (``path`` names it)."""
    key = (path, hashlib.sha256(text.encode()).hexdigest(), cls_name)
    if key in _FROM_SOURCE:
        return _FROM_SOURCE[key]
    spec = importlib.util.spec_from_loader(f"rotochute_user_effect_{Path(path).stem}_{key[1][:12]}", loader=None)
    module = importlib.util.module_from_spec(spec)
    module.__file__ = path
    sys.modules[module.__name__] = module  # dataclasses and typing look their module up by name
    try:
        exec(compile(text, path, "exec"), module.__dict__)
    except Exception as exc:  # a user's file: report, don't crash with its traceback
        sys.modules.pop(module.__name__, None)
        raise EffectError(f"{where}: importing '{path}' failed: {type(exc).__name__}: {exc}") from None
    cls = getattr(module, cls_name, None)
    if not (inspect.isclass(cls) and issubclass(cls, Effect)):
        raise EffectError(f"{where}: '{path}' has no Effect subclass named '{cls_name}'")
    cls._rotochute_source = (path, cls_name, text)  # type: ignore[attr-defined]
    copyreg.pickle(cls, _reduce_file_effect)
    _FROM_SOURCE[key] = cls
    return cls


def _reduce_file_effect(effect: Effect) -> tuple[Any, ...]:
    """Pickle an instance of a file-loaded effect by its file's text (see the module docstring)."""
    path, cls_name, text = type(effect)._rotochute_source  # type: ignore[attr-defined]
    return _effect_from_source, (path, cls_name, text), dict(effect.__dict__)


def _effect_from_source(path: str, cls_name: str, text: str) -> Effect:
    """An uninitialised instance of a file-loaded effect class; pickle then restores its state."""
    cls = _class_from_source(path, cls_name, text, f"{path}:{cls_name}")
    return cls.__new__(cls)
