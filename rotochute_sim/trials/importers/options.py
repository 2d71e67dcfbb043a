"""The options of an import (the keywords of load_trial and `rotochute import`), checked: marker map, layout file
(marker layout, internal mass, Tracker object origin), up axis, length unit, time of the first frame, rotation encoding.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rotochute_sim.errors import TrialError
from rotochute_sim.sensing.markers import MarkerLayout
from rotochute_sim.trials.format import InternalMass

__all__ = [
    "UP_CHOICES",
    "UNIT_CHOICES",
    "ROTATION_CHOICES",
    "ImportOptions",
    "options_from",
    "parse_marker_map",
    "load_layout",
]

UP_CHOICES = ("z", "y")
UNIT_CHOICES = ("mm", "m")
ROTATION_CHOICES = ("helical", "euler-xyz")
_LAYOUT_KEYS = ("markers_cm", "rotor_markers", "internal_mass", "object_origin_cm")


@dataclass
class ImportOptions:
    """How to read an export: marker map, layout file, up axis, length unit, time of the first frame (s)."""

    marker_map: dict[str, str]
    layout: MarkerLayout
    internal_mass: InternalMass | None
    object_origin_F: np.ndarray  # m, [SL, BL, WL] of a Tracker object's origin
    layout_file: str | None
    up: str | None
    units: str | None
    t0: float
    rotation: str | None


def options_from(
    marker_map: str | Mapping[str, str] | None = None,
    layout: str | Path | None = None,
    up: str | None = None,
    units: str | None = None,
    t0: float | str | None = None,
    rotation: str | None = None,
    **unknown: Any,
) -> ImportOptions:
    """Checked import options (the keywords load_trial and `rotochute import` pass); a bad one is a TrialError."""
    if unknown:
        raise TrialError(
            f"unknown import option(s) {', '.join(sorted(unknown))}; known: marker_map, layout, up, units, t0, rotation"
        )
    if up is not None and up not in UP_CHOICES:
        raise TrialError(f"--up: expected z or y, got {up!r}")
    if units is not None and units not in UNIT_CHOICES:
        raise TrialError(f"--units: expected mm or m, got {units!r}")
    if rotation is not None and rotation not in ROTATION_CHOICES:
        raise TrialError(f"--rotation: expected {' or '.join(ROTATION_CHOICES)}, got {rotation!r}")
    try:
        t0f = 0.0 if t0 is None else float(t0)
    except (TypeError, ValueError):
        raise TrialError(f"--t0: expected a time in s, got {t0!r}") from None
    if not math.isfinite(t0f):
        raise TrialError(f"--t0: expected a finite time in s, got {t0!r}")
    lay, im, origin = load_layout(layout)
    return ImportOptions(
        marker_map=parse_marker_map(marker_map, lay),
        layout=lay,
        internal_mass=im,
        object_origin_F=origin,
        layout_file=str(layout) if layout is not None else None,
        up=up,
        units=units,
        t0=t0f,
        rotation=rotation,
    )


def parse_marker_map(spec: str | Mapping[str, str] | None, layout: MarkerLayout) -> dict[str, str]:
    """``g1=NAME,g2=NAME`` (or a mapping) -> {marker: file name}; a marker the layout lacks is a TrialError."""
    if spec is None:
        return {}
    if isinstance(spec, Mapping):
        items = [(str(k), str(v)) for k, v in spec.items()]
    else:
        items = []
        for part in str(spec).split(","):
            if not part.strip():
                continue
            key, eq, val = part.partition("=")
            if not eq or not key.strip() or not val.strip():
                raise TrialError(f"--map: expected MARKER=NAME pairs separated by commas, got {part.strip()!r}")
            items.append((key.strip(), val.strip()))
    known = set(layout.names) | {"object"}
    out: dict[str, str] = {}
    for k, v in items:
        if k not in known:
            raise TrialError(f"--map: unknown marker {k!r}; the layout has {', '.join(layout.names)} (and 'object')")
        if k in out:
            raise TrialError(f"--map: marker {k} given twice")
        out[k] = v
    return out


# ---- layout -----------------------------------------------------------------------------------
def load_layout(path: str | Path | None) -> tuple[MarkerLayout, InternalMass | None, np.ndarray]:
    """Layout, internal mass (None: from the commands) and Tracker object origin (m from F) of a layout YAML, defaults where absent."""
    default = MarkerLayout.default()
    if path is None:
        return default, None, np.zeros(3)
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8-sig"))
    except FileNotFoundError:
        raise TrialError(f"{p}: layout file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise TrialError(f"{p}: cannot be read ({exc})") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{p}:{mark.line + 1}:{mark.column + 1}" if mark is not None else str(p)
        raise TrialError(f"{where}: not valid YAML ({getattr(exc, 'problem', None) or exc})") from None
    if not isinstance(data, Mapping):
        raise TrialError(f"{p}: expected a YAML mapping with some of {', '.join(_LAYOUT_KEYS)}")
    unknown = [k for k in data if k not in _LAYOUT_KEYS]
    if unknown:
        raise TrialError(f"{p}: unknown key '{unknown[0]}'; a layout file has {', '.join(_LAYOUT_KEYS)}")
    d = {**default.to_trial_dict(), **{k: data[k] for k in ("markers_cm", "rotor_markers") if k in data}}
    layout = MarkerLayout.from_trial_dict(d, str(p))
    im = None
    if "internal_mass" in data:
        v = data["internal_mass"]
        if not isinstance(v, Mapping) or set(v) != {"d_im_cm", "psi_im_deg"}:
            raise TrialError(f"{p}: 'internal_mass' must be {{d_im_cm: ..., psi_im_deg: ...}}, got {v!r}")
        try:
            d_im, psi = float(v["d_im_cm"]) * 1e-2, math.radians(float(v["psi_im_deg"]))
        except (TypeError, ValueError):
            raise TrialError(f"{p}: 'internal_mass' values must be numbers (cm, deg), got {v!r}") from None
        if not (math.isfinite(d_im) and math.isfinite(psi) and d_im >= 0):
            raise TrialError(f"{p}: 'internal_mass' needs a finite d_im_cm >= 0 and psi_im_deg, got {v!r}")
        im = InternalMass(d_im, psi)
    origin = np.zeros(3)
    if "object_origin_cm" in data:
        try:
            origin = np.asarray(data["object_origin_cm"], dtype=float) * 1e-2
        except (TypeError, ValueError):
            origin = np.full(1, np.nan)
        if origin.shape != (3,) or not np.all(np.isfinite(origin)):
            raise TrialError(f"{p}: 'object_origin_cm' must be [SL, BL, WL] in cm, got {data['object_origin_cm']!r}")
    return layout, im, origin


# ---- names -----------------------------------------------------------------------------------
