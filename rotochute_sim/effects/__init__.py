"""Physical effects: named extra loads that can be switched on, off and fitted (spec EFFECTS.md).

A user writes::

    from rotochute_sim.effects import Effect

    class RoomDraft(Effect):
        name = "room_draft"
        params = {"wind_x": 0.0, "wind_y": 0.0}
        def loads(self, s):
            ...
            return force_B, moment_B

and loads it by library name (``--effect climb_inflow``, ``--effect climb_inflow:k=0.2``)
or from a file (``--effect path/to/file.py:RoomDraft``, ``...:RoomDraft:wind_x=0.3``).
"""
from __future__ import annotations

import importlib
import importlib.util
import inspect
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from rotochute_sim.errors import UserError


class EffectError(UserError):
    """An effect cannot be loaded or returned bad loads (names the effect and what is wrong)."""


class Effect:
    """Base class of a physical effect: override ``loads(s)``; declare ``params`` (SI defaults)."""

    name: ClassVar[str] = "effect"
    params: ClassVar[dict[str, float]] = {}
    states: ClassVar[dict[str, float]] = {}
    #: optional: a short equation and reference, shown by diagnose/fit
    equation: ClassVar[str] = ""
    reference: ClassVar[str] = ""

    def __init__(self, **overrides: float) -> None:
        unknown = set(overrides) - set(self.params)
        if unknown:
            raise EffectError(f"effect '{self.name}' has no parameter(s) {sorted(unknown)} (has: {sorted(self.params)})")
        self.p: dict[str, float] = {k: float(v) for k, v in self.params.items()}
        for k, v in overrides.items():
            try:
                self.p[k] = float(v)
            except (TypeError, ValueError):
                raise EffectError(f"effect '{self.name}': parameter '{k}' must be a number, got {v!r}") from None

    def loads(self, s: Any) -> tuple[np.ndarray, np.ndarray]:
        """Extra force (N) and moment about the mass center (N m), body axes B."""
        raise NotImplementedError

    def derivatives(self, s: Any, x: np.ndarray) -> np.ndarray:
        """Time derivative of this effect's own states (declared in ``states``)."""
        return np.zeros(len(self.states))

    def __repr__(self) -> str:
        pars = ", ".join(f"{k}={v:.4g}" for k, v in self.p.items())
        return f"{self.name}({pars})"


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


def library() -> dict[str, type[Effect]]:
    """The project's effect library: name -> class."""
    lib = importlib.import_module("rotochute_sim.effects.library")  # the submodule, not this function
    return {cls.name: cls for cls in lib.LIBRARY}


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
        lib = library()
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
