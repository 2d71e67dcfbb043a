"""Hidden effects of a world: the effect library's names, parameters and typical sizes, and the --world spec.

    parse_world_spec("mismatch:climb_inflow:k=0.15,yaw_torque")
    -> ("mismatch", {"climb_inflow": {"k": 0.15}, "yaw_torque": {"c_q": 2e-9}})

The world writes each effect's physics in its own terms (worlds/kernel.py); here only the
names and sizes, the same as rotochute_sim.effects.library (test_worlds checks it), with the
typical sizes read from the world's parameter file.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from rotochute_sim.errors import UserError
from rotochute_sim.worlds import kernel as K
from rotochute_sim.worlds.build import load_world_params, world_names, world_params_path

__all__ = ["EFFECTS", "WorldError", "typical_effect", "parse_effects", "parse_world_spec"]

#: hidden effects the world can add: library name -> {parameter: index in the kernel's effect vector}
EFFECTS: dict[str, dict[str, int]] = {
    "climb_inflow": {"k": K.K_CLIMB},
    "rotor_drag": {"c_h": K.C_H},
    "thrust_misalignment": {"tilt_x": K.TILT_X, "tilt_y": K.TILT_Y},
    "yaw_torque": {"c_q": K.C_Q},
    "hardening_cushion": {"k3": K.K3},
    "room_draft": {"wind_x": K.WIND_X, "wind_y": K.WIND_Y},
    "battery_sag": {"r_int": K.R_INT},
}


class WorldError(UserError):
    """A world specification, effect or start the world cannot take (names what is wrong)."""


def typical_effect(name: str, wp: Mapping[str, Any] | None = None) -> dict[str, float]:
    """Typical size of a hidden effect's parameters (SI), from the world's parameter file."""
    wp = wp if wp is not None else load_world_params()
    return {k: float(wp[f"{name}_{k}"]) for k in EFFECTS[name]}


def parse_effects(effects: Any, wp: Mapping[str, Any] | None = None) -> dict[str, dict[str, float]]:
    """Normalize ``effects`` (None, "name[:k=v,...],...", or {name: {param: value}}) to {name: {param: SI value}}.

    An effect named without values is at its typical size; with some values, the others are 0
    (as a library effect, whose defaults are 0).
    """
    if effects is None or effects == "" or effects == {}:
        return {}
    if isinstance(effects, str):
        effects = _parse_effect_text(effects)
    if not isinstance(effects, Mapping):
        raise WorldError(f"effects must be a mapping {{name: {{param: value}}}} or 'name:k=v,...', got {effects!r}")
    out: dict[str, dict[str, float]] = {}
    for name, vals in effects.items():
        if name not in EFFECTS:
            raise WorldError(f"unknown hidden effect '{name}' (the world has: {', '.join(EFFECTS)})")
        vals = dict(vals or {})
        unknown = sorted(set(vals) - set(EFFECTS[name]))
        if unknown:
            raise WorldError(
                f"effect '{name}': unknown parameter '{unknown[0]}' (parameters: {', '.join(EFFECTS[name])})"
            )
        if not vals:
            out[name] = typical_effect(name, wp)
            continue
        par = {k: 0.0 for k in EFFECTS[name]}
        for k, v in vals.items():
            try:
                par[k] = float(v)
            except (TypeError, ValueError):
                hint = (
                    f" (an effect's values are separated by commas: {name}:{k}=V1,OTHER=V2)"
                    if isinstance(v, str) and ":" in v
                    else ""
                )
                raise WorldError(f"effect '{name}': {k}={v!r} is not a number{hint}") from None
            if not math.isfinite(par[k]):
                raise WorldError(f"effect '{name}': {k}={v!r} is not finite")
        out[name] = par
    return out


def _parse_effect_text(text: str) -> dict[str, dict[str, str]]:
    """'climb_inflow:k=0.15,thrust_misalignment:tilt_x=0.02,tilt_y=-0.01,yaw_torque' -> {name: {k: v}}."""
    out: dict[str, dict[str, str]] = {}
    current: str | None = None
    for item in filter(None, (t.strip() for t in text.split(","))):
        if "=" not in item or ":" in item:  # a new effect, maybe with its first value
            name, _, kv = item.partition(":")
            current = name.strip()
            out.setdefault(current, {})
            if not kv:
                continue
            item = kv
        if current is None:
            raise WorldError(f"world effects '{text}': '{item}' comes before any effect name")
        key, eq, val = item.partition("=")
        if not eq:
            raise WorldError(f"world effects '{text}': expected NAME=VALUE, got '{item}'")
        out[current][key.strip()] = val.strip()
    return out


def parse_world_spec(spec: str) -> tuple[str, dict[str, dict[str, float]]]:
    """'WORLD[:effect[:k=v,...],...]' -> (WORLD, {effect: {param: value}}), WORLD one of params/worlds (e.g. mismatch)."""
    name, _, rest = str(spec).partition(":")
    name = name.strip()
    if name not in world_names():
        raise WorldError(f"unknown world '{name}' in '{spec}' (worlds: {', '.join(world_names())})")
    return name, parse_effects(rest, load_world_params(world_params_path(name)))
