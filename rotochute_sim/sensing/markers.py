"""Vicon marker layout and simulated marker measurements (paper section III.C, Fig. 4).

Body-fixed marker coordinates are ``[SL, BL, WL]`` from the reference point F (top of
the vehicle on its axis) along the paper body axes (I_B forward, J_B right, K_B down),
in metres here.  Marker positions handed out are in the ROS/Vicon ``world`` frame
(Z up), metres (docs/CONVENTIONS.md sections 1-2).  g4 and g5 turn with the lower rotor:
at rotor phase ``a`` g4 = (r cos a, r sin a, WL), g5 = -(r cos a, r sin a) at the same WL.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rotochute_sim.errors import TrialError
from rotochute_sim.model import frames

__all__ = [
    "MarkerLayout",
    "BASE_NAMES",
    "load_vicon_defaults",
    "vicon_params_path",
    "markers_body_F",
    "marker_positions_world",
    "marker_positions_world_batch",
    "add_vicon_noise",
]

#: The three base markers that define the body axes (Eqs. 41-43): left, front, right.
BASE_NAMES = ("g1", "g2", "g3")


def vicon_params_path() -> Path:
    """Path of the shipped params/vicon.yaml (source tree first, then the installed share/ copy)."""
    from rotochute_sim.model.params import params_dir

    return params_dir() / "vicon.yaml"


def load_vicon_defaults(path: str | Path | None = None) -> dict[str, Any]:
    """Entries of params/vicon.yaml converted to SI (m, rad, Hz, s, -) by the shared loader: key -> float or np.ndarray."""
    from rotochute_sim.model.params import load_section

    return load_section(path if path is not None else vicon_params_path())


def _vec3_cm(value: Any, where: str, key: str) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TrialError(f"{where}: '{key}' must be a list of 3 numbers [SL, BL, WL] in cm, got {value!r}") from None
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise TrialError(f"{where}: '{key}' must be a list of 3 finite numbers [SL, BL, WL] in cm, got {value!r}")
    return a * 1e-2


def _num_cm(value: Any, where: str, key: str) -> float:
    if isinstance(value, bool):
        raise TrialError(f"{where}: '{key}' must be a number in cm, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise TrialError(f"{where}: '{key}' must be a number in cm, got {value!r}") from None
    if not np.isfinite(x):
        raise TrialError(f"{where}: '{key}' must be finite, got {value!r}")
    return x * 1e-2


@dataclass(eq=False)
class MarkerLayout:
    """Body-fixed Vicon markers: base markers [SL, BL, WL] from F in m, rotor markers radius and WL in m."""

    base_names: tuple[str, ...]
    base_F: np.ndarray  # (K, 3) m, rows in base_names order
    rotor_radius: float  # m, radius of g4/g5 about the shaft (body axis)
    rotor_wl: float  # m, WL of g4/g5 from F
    rotor_names: tuple[str, str] = ("g4", "g5")
    marker_diameter: float = 9e-3  # m (paper section III.C)
    _index: dict[str, int] = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        self.base_names = tuple(str(n) for n in self.base_names)
        self.rotor_names = tuple(str(n) for n in self.rotor_names)  # type: ignore[assignment]
        self.base_F = np.asarray(self.base_F, dtype=float).reshape(len(self.base_names), 3)
        self.rotor_radius = float(self.rotor_radius)
        self.rotor_wl = float(self.rotor_wl)
        self._index = {n: i for i, n in enumerate(self.names)}

    # -- names and indices ------------------------------------------------------------
    @property
    def names(self) -> tuple[str, ...]:
        """Marker names in markers.csv order: g1, g2, g3, the rotor markers, then the other base markers (g6)."""
        rest = tuple(n for n in self.base_names if n not in BASE_NAMES)
        return BASE_NAMES + tuple(self.rotor_names) + rest

    def index(self, name: str) -> int:
        """Row of marker ``name`` in a (6, 3) marker array."""
        return self._index[name]

    def position_F(self, name: str) -> np.ndarray:
        """Body-fixed position [SL, BL, WL] of a base marker from F, m."""
        return self.base_F[self.base_names.index(name)].copy()

    @property
    def extra_base_names(self) -> tuple[str, ...]:
        """Body-fixed markers other than g1, g2, g3 (e.g. g6 on the cage top)."""
        return tuple(n for n in self.base_names if n not in BASE_NAMES)

    # -- construction -----------------------------------------------------------------
    @classmethod
    def default(cls) -> MarkerLayout:
        """Default layout of docs/CONVENTIONS.md section 2, read from params/vicon.yaml."""
        p = load_vicon_defaults()
        names = [k for k in ("g1", "g2", "g3", "g6") if k in p]
        return cls(
            base_names=tuple(names),
            base_F=np.array([p[k] for k in names]),
            rotor_radius=p["rotor_marker_radius"],
            rotor_wl=p["rotor_marker_wl"],
            marker_diameter=p.get("marker_diameter", 9e-3),
        ).validated(str(vicon_params_path()))

    @classmethod
    def from_trial_dict(cls, d: Mapping[str, Any], where: str) -> MarkerLayout:
        """Layout from the trial.yaml ``markers_cm`` and ``rotor_markers`` blocks (cm); TrialError naming ``where`` if malformed."""
        if not isinstance(d, Mapping):
            raise TrialError(f"{where}: expected a mapping with 'markers_cm' and 'rotor_markers'")
        for key in ("markers_cm", "rotor_markers"):
            if key not in d:
                raise TrialError(f"{where}: missing required key '{key}'")
        mk = d["markers_cm"]
        if not isinstance(mk, Mapping) or not mk:
            raise TrialError(f"{where}: 'markers_cm' must map marker names to [SL, BL, WL] in cm")
        names = [str(n) for n in mk]
        missing = [n for n in BASE_NAMES if n not in names]
        if missing:
            raise TrialError(
                f"{where}: 'markers_cm' needs the 3 base markers g1, g2, g3 (missing {', '.join(missing)})"
            )
        base = np.array([_vec3_cm(mk[n], where, f"markers_cm.{n}") for n in mk])
        rm = d["rotor_markers"]
        if not isinstance(rm, Mapping):
            raise TrialError(f"{where}: 'rotor_markers' must be a mapping with radius_cm, wl_cm, names")
        for key in ("radius_cm", "wl_cm"):
            if key not in rm:
                raise TrialError(f"{where}: missing required key 'rotor_markers.{key}'")
        rnames = rm.get("names", ["g4", "g5"])
        if (
            not isinstance(rnames, (list, tuple))
            or len(rnames) != 2
            or not all(isinstance(n, str) and n for n in rnames)
            or rnames[0] == rnames[1]
        ):
            raise TrialError(
                f"{where}: 'rotor_markers.names' must be a list of 2 distinct marker names, got {rnames!r}"
            )
        clash = [n for n in rnames if n in names]
        if clash:
            raise TrialError(f"{where}: rotor marker {clash[0]} is also listed in 'markers_cm'")
        lay = cls(
            base_names=tuple(names),
            base_F=base,
            rotor_radius=_num_cm(rm["radius_cm"], where, "rotor_markers.radius_cm"),
            rotor_wl=_num_cm(rm["wl_cm"], where, "rotor_markers.wl_cm"),
            rotor_names=(rnames[0], rnames[1]),
        )
        return lay.validated(where)

    def validated(self, where: str) -> MarkerLayout:
        """This layout, after checking g1, g2, g3 exist and are not collinear and the rotor radius is positive."""
        for n in BASE_NAMES:
            if n not in self.base_names:
                raise TrialError(f"{where}: marker layout needs base marker {n}")
        g1, g2, g3 = (self.position_F(n) for n in BASE_NAMES)
        a, b = g3 - g1, g2 - g1
        la, lb = np.linalg.norm(a), np.linalg.norm(b)
        # collinear (or coincident) base markers cannot define the body axes (Eqs. 41-43)
        if la < 1e-4 or lb < 1e-4 or np.linalg.norm(np.cross(b, a)) < 1e-3 * la * lb:
            raise TrialError(
                f"{where}: base markers g1, g2, g3 are collinear or coincident; "
                "expected 3 non-collinear markers to define the body axes"
            )
        if not self.rotor_radius > 0:
            raise TrialError(f"{where}: 'rotor_markers.radius_cm' must be positive, got {self.rotor_radius * 100:g}")
        return self

    def to_trial_dict(self) -> dict[str, Any]:
        """The ``markers_cm`` and ``rotor_markers`` blocks of trial.yaml (cm)."""
        return {
            "markers_cm": {
                n: [round(float(c) * 100.0, 6) for c in self.base_F[i]] for i, n in enumerate(self.base_names)
            },
            "rotor_markers": {
                "radius_cm": round(self.rotor_radius * 100.0, 6),
                "wl_cm": round(self.rotor_wl * 100.0, 6),
                "names": list(self.rotor_names),
            },
        }

    def marker_frame_in_body(self) -> np.ndarray:
        """T_BM: the axes that Eqs. 41-43 build from g1, g2, g3, expressed in body axes (identity for the default layout)."""
        g1, g2, g3 = (self.position_F(n) for n in BASE_NAMES)
        return _axes_from_three(g1, g2, g3)


def _axes_from_three(g1: np.ndarray, g2: np.ndarray, g3: np.ndarray) -> np.ndarray:
    """Columns I, J, K of Eqs. 41-43 built from three points (any frame); shape (..., 3, 3)."""
    J = g3 - g1
    J = J / np.linalg.norm(J, axis=-1, keepdims=True)
    K = np.cross(g2 - g1, J)
    K = K / np.linalg.norm(K, axis=-1, keepdims=True)
    I = np.cross(J, K)
    I = I / np.linalg.norm(I, axis=-1, keepdims=True)
    return np.stack([I, J, K], axis=-1)


def markers_body_F(layout: MarkerLayout, rotor_phase: float | np.ndarray = 0.0) -> np.ndarray:
    """Body-fixed positions [SL, BL, WL] from F (m) of all markers in ``layout.names`` order at a lower-rotor phase (rad); (..., M, 3)."""
    a = np.asarray(rotor_phase, dtype=float)
    out = np.empty(a.shape + (len(layout.names), 3))
    for i, n in enumerate(layout.names):
        if n in layout.rotor_names:
            continue
        out[..., i, :] = layout.position_F(n)
    r = layout.rotor_radius
    i4, i5 = layout.index(layout.rotor_names[0]), layout.index(layout.rotor_names[1])
    c, s = r * np.cos(a), r * np.sin(a)
    out[..., i4, 0], out[..., i4, 1], out[..., i4, 2] = c, s, layout.rotor_wl
    out[..., i5, 0], out[..., i5, 1], out[..., i5, 2] = -c, -s, layout.rotor_wl
    return out


def marker_positions_world_batch(
    pos_cg_I: np.ndarray, T_IB: np.ndarray, cg_F: np.ndarray, rotor_phase: np.ndarray, layout: MarkerLayout
) -> np.ndarray:
    """Marker centres in world (Z up), m, (N, M, 3), from N mass-centre positions (paper frame, m), T_IB (N,3,3), cg_F (3,) or (N,3) m and rotor phases (N,) rad."""
    pos = np.asarray(pos_cg_I, dtype=float).reshape(-1, 3)
    T = np.asarray(T_IB, dtype=float).reshape(-1, 3, 3)
    n = max(len(pos), len(T))
    cg = np.broadcast_to(np.asarray(cg_F, dtype=float), (n, 3))
    phase = np.broadcast_to(np.asarray(rotor_phase, dtype=float), (n,))
    rel_B = markers_body_F(layout, phase) - cg[:, None, :]  # CG -> marker, body axes
    r_I = pos[:, None, :] + np.einsum("nij,nmj->nmi", np.broadcast_to(T, (n, 3, 3)), rel_B)
    return frames.paper_to_world(r_I)


def marker_positions_world(
    pos_cg_I: np.ndarray, T_IB: np.ndarray, cg_F: np.ndarray, rotor_phase: float, layout: MarkerLayout
) -> np.ndarray:
    """Marker centres in world (Z up), m, (M, 3) = (6, 3), from the mass-centre position (paper frame, m), T_IB, cg_F from F (m) and rotor phase (rad)."""
    return marker_positions_world_batch(
        np.asarray(pos_cg_I, dtype=float)[None],
        np.asarray(T_IB, dtype=float)[None],
        np.asarray(cg_F, dtype=float).reshape(3),
        np.asarray([rotor_phase], dtype=float),
        layout,
    )[0]


def add_vicon_noise(
    markers: np.ndarray, sigma_m: float, occlusion_rate: float, rng: np.random.Generator | int | None = None
) -> np.ndarray:
    """Copy of marker positions (..., M, 3), m, with per-axis Gaussian noise sigma_m (m) and markers occluded (all 3 coords NaN) with probability occlusion_rate."""
    if not (np.isfinite(sigma_m) and sigma_m >= 0):
        raise ValueError(f"sigma_m must be a finite non-negative length in m, got {sigma_m}")
    if not (0.0 <= occlusion_rate <= 1.0):
        raise ValueError(f"occlusion_rate must be in [0, 1], got {occlusion_rate}")
    g = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    m = np.array(markers, dtype=float, copy=True)
    if m.shape[-1:] != (3,):
        raise ValueError(f"markers must have shape (..., M, 3), got {m.shape}")
    if sigma_m > 0:
        m += g.normal(0.0, sigma_m, size=m.shape)
    if occlusion_rate > 0:
        occ = g.random(m.shape[:-1]) < occlusion_rate
        m[occ] = np.nan
    return m
