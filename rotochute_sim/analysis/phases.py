"""Flight phases of a trial, judged from the measured motion and the commands (one set of names for every command).

``contact`` when the lowest hull vertex (the model's hull at the measured pose) is within
CONTACT_MARGIN_M of the ground; in contact and slow (|v| < REST_SPEED_M_S and |omega| <
REST_RATE_DEG_S) is ``resting``, else ``contact`` (ground contact / impact); airborne with the
rotor commanded (> 0) is ``powered_flight``, airborne with the motor off ``unpowered_flight``.

Two debounces keep the labels from flickering on noise: any run shorter than MIN_PHASE_S joins
the phase before it, and a ``resting`` or ``contact`` run shorter than GROUND_DEBOUNCE_S between
two runs of the other ground phase, or between the record's edge and one, takes their label (a
vehicle sitting still whose estimated rates cross REST_RATE_DEG_S for a few frames stays
``resting``; a short quiet moment while it rocks stays ``contact``; a record that starts at rest
starts ``resting``, though the estimate's first frames, extrapolated by the differentiation, read
as moving).
"""

from __future__ import annotations

import numpy as np

from rotochute_sim.model.frames import T_IB as T_IB_of
from rotochute_sim.model.vehicle import Model

__all__ = [
    "PHASES",
    "PHASE_CODES",
    "PHASE_TEXT",
    "CONTACT_MARGIN_M",
    "REST_SPEED_M_S",
    "REST_RATE_DEG_S",
    "MIN_PHASE_S",
    "GROUND_DEBOUNCE_S",
    "phase_labels",
    "lowest_point_altitude",
    "debounce",
]

#: phase names by code (phase_labels returns the codes); every JSON and report uses these names
PHASES: tuple[str, ...] = ("resting", "contact", "powered_flight", "unpowered_flight")
PHASE_CODES = {p: i for i, p in enumerate(PHASES)}
RESTING, CONTACT, POWERED, UNPOWERED = range(4)
PHASE_TEXT = {
    "resting": "resting",
    "contact": "ground contact / impact",
    "powered_flight": "powered flight",
    "unpowered_flight": "unpowered flight",
}

#: lowest hull point below this altitude = in ground contact, m (cushion rest penetration ~1 mm,
#: pose noise at 0.5 mm marker noise ~ 1 mm at the cushion rim)
CONTACT_MARGIN_M = 0.005
#: in contact and slower than this = resting, m/s (estimated-velocity noise ~0.01 m/s at 0.5 mm)
REST_SPEED_M_S = 0.05
#: ... and turning slower than this, deg/s (estimated-rate noise ~10 deg/s at 0.5 mm)
REST_RATE_DEG_S = 30.0
#: phase runs shorter than this (3 frames at 500 Hz) join the phase before them, s (an impact lasts ~10-20 ms)
MIN_PHASE_S = 0.006
#: a resting/contact run shorter than this between two runs of the other ground phase takes their label, s
GROUND_DEBOUNCE_S = 0.05


def lowest_point_altitude(
    model: Model, pos_I: np.ndarray, euler: np.ndarray, psi_im: np.ndarray | float, d_im: float | None = None
) -> np.ndarray:
    """Altitude (m) of the lowest hull vertex of the model's hull at poses (N,3) paper m, (N,3) rad, with the internal mass at psi_im (rad)."""
    n = len(pos_I)
    psi = np.broadcast_to(np.asarray(psi_im, dtype=float), (n,))
    uniq, inv = np.unique(psi, return_inverse=True)
    cg = np.array([model.cg_F(p, d_im) for p in uniq])[inv]  # (N,3)
    zrow = T_IB_of(np.asarray(euler, dtype=float))[:, 2, :]  # z (down) row of T_IB per sample
    # z of each vertex = z_cg + zrow . (v - cg); the lowest point has the largest z
    zmax = (model.verts @ zrow.T).max(axis=0) - np.einsum("nj,nj->n", zrow, cg)
    return -(np.asarray(pos_I, dtype=float)[:, 2] + zmax)


def phase_labels(
    t: np.ndarray,
    lowest_altitude: np.ndarray,
    vel_B: np.ndarray,
    omega_B: np.ndarray,
    rotor_cmd: np.ndarray,
    contact_margin: float = CONTACT_MARGIN_M,
    rest_speed: float = REST_SPEED_M_S,
    rest_rate_deg_s: float = REST_RATE_DEG_S,
    min_phase_s: float = MIN_PHASE_S,
    ground_debounce_s: float = GROUND_DEBOUNCE_S,
) -> np.ndarray:
    """Phase code per sample (PHASES order) from times (s), lowest hull point altitude (m), body velocities (m/s), rates (rad/s) and the commanded rotor speed (rad/s)."""
    contact = np.asarray(lowest_altitude) < contact_margin
    speed = np.linalg.norm(np.asarray(vel_B), axis=1)
    rate = np.degrees(np.linalg.norm(np.asarray(omega_B), axis=1))
    slow = (speed < rest_speed) & (rate < rest_rate_deg_s)
    powered = np.asarray(rotor_cmd) > 0.0
    code = np.where(contact, np.where(slow, RESTING, CONTACT), np.where(powered, POWERED, UNPOWERED)).astype(np.int64)
    return debounce(np.asarray(t, dtype=float), code, min_phase_s, ground_debounce_s)


def _runs(code: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    edges = np.flatnonzero(np.diff(code)) + 1
    return np.r_[0, edges], np.r_[edges, len(code)]


def _duration(t: np.ndarray, s: int, e: int) -> float:
    """Time covered by samples s..e-1 (s): to the next run's first sample (the last run: to its last sample)."""
    return float((t[e] if e < len(t) else t[-1]) - t[s])


def debounce(
    t: np.ndarray, code: np.ndarray, min_s: float = MIN_PHASE_S, ground_s: float = GROUND_DEBOUNCE_S
) -> np.ndarray:
    """Phase codes with short runs merged: a ground run (resting/contact) < ground_s between two runs of the
    other ground phase, or between the record's edge and one, takes their code (shortest first); then any run <
    min_s takes the code of the run before it (the first: after it)."""
    out = np.asarray(code, dtype=np.int64).copy()
    if len(out) < 2:
        return out
    if ground_s > 0:  # shortest flicker first, so that merging does not cascade through a noisy stretch
        while True:
            starts, ends = _runs(out)
            best, best_d = -1, ground_s
            for i in range(len(starts)):
                # its neighbours: both alike, or the one a run at the record's edge has (there the estimate's
                # rates carry the differentiation's edge error: a resting record's first frames read as moving)
                here = out[starts[i]]
                beside = {out[starts[j]] for j in (i - 1, i + 1) if 0 <= j < len(starts)}
                if len(beside) == 1 and {here, *beside} == {RESTING, CONTACT}:
                    d = _duration(t, starts[i], ends[i])
                    if d < best_d:
                        best, best_d = i, d
            if best < 0:
                break
            out[starts[best] : ends[best]] = out[starts[best - 1] if best > 0 else starts[best + 1]]
    if min_s > 0:
        for _ in range(3):  # merging can create new short runs; a few passes settle it
            starts, ends = _runs(out)
            changed = False
            for s, e in zip(starts, ends):
                if len(starts) > 1 and _duration(t, s, e) < min_s:
                    fill = out[s - 1] if s > 0 else out[e]
                    if fill != out[s]:
                        out[s:e] = fill
                        changed = True
            if not changed:
                break
    return out
