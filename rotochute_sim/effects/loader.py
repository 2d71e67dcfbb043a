"""Loading effects by library name or from a user's file (``file.py:Class[:k=v,...]``)."""

from __future__ import annotations

import importlib.util
import inspect
from pathlib import Path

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
    spec = importlib.util.spec_from_file_location(f"rotochute_user_effect_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except Exception as exc:  # a user's file: report, don't crash with its traceback
        raise EffectError(f"{where}: importing '{path}' failed: {type(exc).__name__}: {exc}") from None
    cls = getattr(module, cls_name, None)
    if not (inspect.isclass(cls) and issubclass(cls, Effect)):
        raise EffectError(f"{where}: '{path}' has no Effect subclass named '{cls_name}'")
    return cls
