"""What a figure shows, not what the analysis computes: attitude without branch jumps, phases without flicker.

Euler angles (deg) are drawn continuous: each sample takes whichever of its two
equivalent forms, (phi, theta, psi) or (phi + 180, 180 - theta, psi + 180), is nearer
the previous sample (the same pair compare uses for errors), then each angle is
unwrapped (numpy.unwrap, period 360 deg). A model's angles are drawn the same way,
started in the form and turn nearest the measured ones (and started again so after a
restart of the model), so no curve jumps by 180 or 360 deg where the attitude does not.

Phases are drawn as runs of at least DISPLAY_MIN_PHASE_S: shorter runs join their
neighbour through the project's one debounce (analysis.phases.debounce, the labelling's own).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rotochute_sim.analysis.phases import debounce

#: the shortest phase run a figure shades, s (shorter runs join the run before them)
DISPLAY_MIN_PHASE_S = 0.05

EULER_KEYS = ("roll_deg", "pitch_deg", "yaw_deg")


def _wrap180(a: np.ndarray) -> np.ndarray:
    return (a + 180.0) % 360.0 - 180.0


def _other_form(a: np.ndarray) -> np.ndarray:
    """The equivalent Euler triple (phi + 180, 180 - theta, psi + 180) of (N,3) angles, deg, wrapped to +-180."""
    return _wrap180(np.column_stack([a[:, 0] + 180.0, 180.0 - a[:, 1], a[:, 2] + 180.0]))


def unwrap_deg(a: np.ndarray) -> np.ndarray:
    """An angle series (deg) without 360-deg jumps (numpy.unwrap, period 360); NaN gaps kept, each finite stretch continued across them."""
    a = np.asarray(a, dtype=float)
    out = np.full_like(a, np.nan)
    ok = np.isfinite(a)
    if ok.any():
        out[ok] = np.unwrap(a[ok], period=360.0)
    return out


def continuous_euler(euler_deg: np.ndarray) -> np.ndarray:
    """Euler angles (N,3) deg as a display series: per sample the equivalent form nearer the previous sample, then unwrapped."""
    a = np.asarray(euler_deg, dtype=float)
    b = _other_form(a)
    out = a.copy()
    prev = None
    for k in range(len(a)):  # a sequential choice: each sample depends on the one chosen before it
        if not np.all(np.isfinite(a[k])):
            continue
        if prev is not None and np.linalg.norm(_wrap180(b[k] - prev)) < np.linalg.norm(_wrap180(a[k] - prev)):
            out[k] = b[k]
        prev = out[k]
    return np.column_stack([unwrap_deg(out[:, j]) for j in range(3)])


#: a model's angles moving more than this between two samples (deg) have restarted: drawn anew near the measurement
JUMP_DEG = 30.0


def _nearest(a: np.ndarray, b: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, float]:
    """Of the two equivalent forms a, b (3,) deg, the one nearer target, in the turn nearest it, and its distance (deg)."""
    da, db = np.linalg.norm(_wrap180(a - target)), np.linalg.norm(_wrap180(b - target))
    near = b if db < da else a
    return target + _wrap180(near - target), float(min(da, db))


def euler_near(euler_deg: np.ndarray, ref_deg: np.ndarray, anchors: Sequence[int] = ()) -> np.ndarray:
    """Euler angles (N,3) deg drawn beside a reference (N,3) (the measured display series): continuous from sample to sample, started in the form and turn nearest the reference, and so again at the sample indices anchors (the model's restarts) and after a jump of more than JUMP_DEG."""
    a = np.asarray(euler_deg, dtype=float)
    ref = np.asarray(ref_deg, dtype=float)
    b = _other_form(a)
    out = np.full_like(a, np.nan)
    prev = None
    anchor = set(int(k) for k in anchors)
    for k in range(len(a)):  # sequential: each sample continues the one drawn before it
        if not np.all(np.isfinite(a[k])):
            continue
        have_ref = bool(np.all(np.isfinite(ref[k])))
        if prev is None or (k in anchor and have_ref):
            out[k] = _nearest(a[k], b[k], ref[k])[0] if have_ref else a[k]
        else:
            out[k], jump = _nearest(a[k], b[k], prev)
            if jump > JUMP_DEG and have_ref:  # a restart of the model (or the end of a gap): anchor again
                out[k] = _nearest(a[k], b[k], ref[k])[0]
        prev = out[k]
    return out


def display_attitude(
    measured: dict, models: dict[str, dict], t: np.ndarray | None = None, restarts: dict[str, list[float]] | None = None
) -> tuple[dict, dict[str, dict]]:
    """Copies of measured and model channel dicts with roll/pitch/yaw (deg) as display series (continuous_euler / euler_near, each model anchored again at its restart times, s)."""
    if not all(k in measured for k in EULER_KEYS):
        return measured, models
    meas = dict(measured)
    m = continuous_euler(np.column_stack([measured[k] for k in EULER_KEYS]))
    for j, k in enumerate(EULER_KEYS):
        meas[k] = m[:, j]
    out = {}
    for label, ch in models.items():
        ch = dict(ch)
        if all(k in ch for k in EULER_KEYS):
            times = (restarts or {}).get(label) or []
            idx = np.searchsorted(t, times) if t is not None and len(times) else []
            s = euler_near(np.column_stack([ch[k] for k in EULER_KEYS]), m, idx)
            for j, k in enumerate(EULER_KEYS):
                ch[k] = s[:, j]
        out[label] = ch
    return meas, out


def phase_runs(
    t: np.ndarray, phase: np.ndarray, names: Sequence[str], min_s: float = DISPLAY_MIN_PHASE_S
) -> list[tuple[float, float, str]]:
    """(start s, end s, phase name) of each phase run to shade, runs shorter than min_s s joined to a neighbour."""
    t = np.asarray(t, dtype=float)
    code = np.asarray(phase)
    if len(t) == 0:
        return []
    code = debounce(t, code.astype(np.int64), min_s)  # the phase labelling's own debounce, a longer minimum
    edges = np.flatnonzero(np.diff(code)) + 1
    starts, ends = np.r_[0, edges], np.r_[edges, len(t)]
    return [(float(t[s]), float(t[e] if e < len(t) else t[-1]), str(names[int(code[s])])) for s, e in zip(starts, ends)]


def decimate(n: int, max_points: int = 2000) -> slice:
    """A stride slice keeping at most max_points of n samples (a browser draws a few thousand points per curve briskly)."""
    return slice(None, None, max(1, -(-n // max_points)))
