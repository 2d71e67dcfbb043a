"""State estimation from Vicon markers (paper section III.C, Eqs. 41-48).

Pipeline, shared by the offline :func:`estimate_trial` and the :class:`StreamingEstimator`
of the ROS node:

1. **Attitude and position** (:func:`pose_from_markers`).  Markers arrive in the ROS/Vicon
   ``world`` frame and are mapped to the paper inertial frame (z down).  With
   ``attitude="paper"`` the body axes come from g1, g2, g3 by Eqs. 41-43 (corrected for a
   layout whose base markers are not aligned with the body axes); with ``attitude="lsq"``
   (default) they come from a least-squares rigid fit of every visible body-fixed marker
   (g1, g2, g3, g6), which equals Eqs. 41-43 for noise-free data and has about half the
   noise, because g6 sits 20 cm above the base plane.  When a base marker is occluded
   both modes fall back on the fit of the visible body-fixed markers (plus the shaft
   centre, the midpoint of g4 and g5, if needed).  The position of F is the mean of
   ``r_marker - T_IB marker_F``; the mass centre is ``r_F + T_IB cg_F`` (cg_F moves with
   the internal mass).  Euler angles from T_IB by Eqs. 46-48.
2. **Occlusion**.  Fewer than three non-collinear body-fixed points: the sample keeps
   the last valid pose and velocities (``valid`` False, ``held`` True) and recovers when the
   markers return.  Differences use only valid samples with their real time stamps, so
   dropped frames, jitter and holds cause no spike.  Offline, samples before the first
   valid one take the first valid pose; streaming reports them as held at zero.
3. **Rates**.  Second-order finite differences of position and unwrapped Euler angles
   followed by a 10-sample running average (the paper's processing); Eqs. 1-2 then give
   (u, v, w) and (p, q, r) in body axes.  Offline the differences are central and the
   average centred (zero phase, ``centered=True``); streaming they are backward and
   trailing (causal).  ``estimate_trial(..., centered=False)`` reproduces the streaming
   estimator exactly.  Eq. 2 is singular at theta = +-90 deg.
4. **Rotor speed**: the angle of g4 - g5 in the body x-y plane (or of the one visible
   rotor marker about the shaft axis), unwrapped with a constant-speed prediction,
   differenced and averaged like the rates.  Positive about K_B, relative to the body.
   Offline, a trial in which no frame shows a rotor marker (a pose-only Vicon Tracker import)
   reports the commanded speed, ``rotor_valid`` False throughout: what a model started from
   the estimate should spin at, never a measurement.

Units: m, s, rad, rad/s; ``pos_I`` in the paper inertial frame (z down).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from rotochute_sim.errors import TrialError
from rotochute_sim.model import frames
from rotochute_sim.sensing.markers import BASE_NAMES, MarkerLayout, _axes_from_three

__all__ = [
    "Estimate",
    "EstimateSample",
    "StreamingEstimator",
    "body_frame_from_markers",
    "pose_from_markers",
    "estimate_trial",
    "rotor_angle_from_markers",
    "default_cg_F_fn",
    "D_IM_DEFAULT",
    "PSI_IM_DEFAULT",
]

if TYPE_CHECKING:  # pragma: no cover
    from rotochute_sim.trials.format import Trial

CgFn = Callable[[float, float], np.ndarray]

#: Internal-mass place of the validation tests (Table 1, section III.A): 6 cm at 180 deg.
D_IM_DEFAULT = 0.06
PSI_IM_DEFAULT = math.pi
#: Minimum spread (m^2, second eigenvalue of the point scatter) for a usable rigid fit.
_MIN_SPREAD = (5e-3) ** 2 / 3.0


# --------------------------------------------------------------------------------------
# mass centre from F
# --------------------------------------------------------------------------------------
def default_cg_F_fn() -> CgFn:
    """cg_F(psi_im rad, d_im m) -> mass centre from F in body axes (m), from rotochute_sim.model.massprops and the shipped params."""
    from rotochute_sim.model.massprops import mass_properties
    from rotochute_sim.model.params import load_params

    params = load_params()
    return lambda psi_im, d_im: np.asarray(mass_properties(params, psi_im, d_im).cg_F, dtype=float)


class _CachedCg:
    """cg_F_fn memoised on (psi_im, d_im): commands are piecewise constant."""

    def __init__(self, fn: CgFn | None):
        self._fn = fn
        self._cache: dict[tuple[float, float], np.ndarray] = {}

    def __call__(self, psi_im: float, d_im: float) -> np.ndarray:
        key = (float(psi_im), float(d_im))
        v = self._cache.get(key)
        if v is None:
            if self._fn is None:
                self._fn = default_cg_F_fn()
            v = np.asarray(self._fn(*key), dtype=float).reshape(3)
            if not np.all(np.isfinite(v)):
                raise ValueError(f"cg_F_fn({key[0]}, {key[1]}) returned a non-finite mass centre {v}")
            self._cache[key] = v
        return v


# --------------------------------------------------------------------------------------
# attitude and position
# --------------------------------------------------------------------------------------
def body_frame_from_markers(
    g1: np.ndarray, g2: np.ndarray, g3: np.ndarray, layout: MarkerLayout | None = None
) -> np.ndarray:
    """Body->inertial matrix T_IB (Eqs. 41-45) from base markers g1, g2, g3 in the world frame (any length unit); (3,) or (N,3) -> (3,3) or (N,3,3)."""
    p1, p2, p3 = (frames.world_to_paper(np.asarray(g, dtype=float)) for g in (g1, g2, g3))
    T_IM = _axes_from_three(p1, p2, p3)  # columns I_B, J_B, K_B (Eq. 45)
    if layout is not None:
        T_BM = layout.marker_frame_in_body()
        if not np.allclose(T_BM, np.eye(3), atol=1e-12):
            T_IM = T_IM @ T_BM.T
    return T_IM


def _body_points(layout: MarkerLayout) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, int]:
    """Cached per layout: indices of the body-fixed markers, their positions from F plus the shaft centre (K+1,3), g1-g3 indices, g4/g5 indices."""
    key = (layout.base_names, layout.base_F.tobytes(), layout.rotor_wl, layout.rotor_names)
    c = _POINTS_CACHE.get(id(layout))
    if c is None or c[0] != key:
        idx = np.array([layout.index(n) for n in layout.base_names])
        pts = np.concatenate([layout.base_F, [[0.0, 0.0, layout.rotor_wl]]])
        g123 = np.array([layout.index(k) for k in BASE_NAMES])
        c = (key, (idx, pts, g123, layout.index(layout.rotor_names[0]), layout.index(layout.rotor_names[1])))
        _POINTS_CACHE[id(layout)] = c
    return c[1]


_POINTS_CACHE: dict[int, tuple] = {}


def _T(a: np.ndarray) -> np.ndarray:
    return np.swapaxes(a, -1, -2)


def _kabsch(P_F: np.ndarray, P_I: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weighted rigid fit P_I ~ R P_F + c per sample: (N,K,3) or (K,3), (N,K,3), (N,K) -> R (N,3,3), r_F (N,3)."""
    ws = np.maximum(w.sum(axis=1), 1e-300)[:, None]
    wT = w[:, None, :]  # (N,1,K)
    cF = (wT @ P_F)[:, 0] / ws
    cI = (wT @ P_I)[:, 0] / ws
    H = _T((P_F - cF[:, None]) * w[..., None]) @ (P_I - cI[:, None])
    U, _, Vt = np.linalg.svd(H)
    V, Ut = _T(Vt), _T(U)
    # det(V U^T) = det(V) det(U): the sign of the reflection to undo
    d = np.sign(
        np.einsum("ni,ni->n", np.cross(V[:, :, 0], V[:, :, 1]), V[:, :, 2])
        * np.einsum("ni,ni->n", np.cross(U[:, :, 0], U[:, :, 1]), U[:, :, 2])
    )
    d[d == 0] = 1.0
    V = V.copy()
    V[:, :, 2] *= d[:, None]
    R = V @ Ut
    r_F = cI - (R @ cF[:, :, None])[:, :, 0]
    return R, r_F


def _spread_ok(P_F: np.ndarray, w: np.ndarray) -> np.ndarray:
    """True where the weighted points are not (nearly) collinear: second scatter eigenvalue large enough."""
    ws = np.maximum(w.sum(axis=1), 1e-300)[:, None]
    c = (w[:, None, :] @ P_F)[:, 0] / ws
    d = P_F - c[:, None]
    S = (_T(d * w[..., None]) @ d) / ws[:, :, None]
    ev = np.linalg.eigvalsh(S)
    return (w.sum(axis=1) >= 3) & (ev[:, 1] > _MIN_SPREAD)


def pose_from_markers(
    markers_world: np.ndarray, layout: MarkerLayout, cg_F: np.ndarray, attitude: str = "lsq"
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per sample (T_IB, r_F paper frame m, mass-centre position paper frame m, ok) from world markers (N,M,3) m (NaN = occluded) and cg_F (3,) or (N,3) m."""
    if attitude not in ("lsq", "paper"):
        raise ValueError(f"attitude must be 'lsq' or 'paper', got {attitude!r}")
    m = np.asarray(markers_world, dtype=float)
    if m.ndim != 3 or m.shape[1:] != (len(layout.names), 3):
        raise ValueError(f"markers must have shape (N, {len(layout.names)}, 3), got {m.shape}")
    n = m.shape[0]
    idx, pts, j123, i4, i5 = _body_points(layout)
    p = frames.world_to_paper(m)
    vis = np.isfinite(p).all(axis=-1)  # (N, M)
    p = np.where(vis[..., None], p, 0.0)
    # body-fixed points: the base markers and, as a last resort, the shaft centre (g4+g5)/2
    P_F = np.broadcast_to(pts, (n,) + pts.shape)
    P_I = np.concatenate([p[:, idx], 0.5 * (p[:, i4] + p[:, i5])[:, None]], axis=1)
    shaft = vis[:, i4] & vis[:, i5]
    w_base = np.zeros((n, len(pts)))
    w_base[:, :-1] = vis[:, idx]
    ok = w_base[:, :-1].all(axis=1)  # all base markers: non-collinear by layout validation
    w = w_base
    part = np.flatnonzero(~ok)
    if part.size:
        w = w_base.copy()
        ok_base = _spread_ok(P_F[part], w_base[part])
        ok[part] = ok_base
        sh = part[~ok_base & shaft[part]]
        if sh.size:
            w[sh, -1] = 1.0
            ok[sh] = _spread_ok(P_F[sh], w[sh])
        bad = np.flatnonzero(~ok)
        w[bad] = 0.0
        w[bad, :3] = 1.0  # dummy weights keep the fit finite; result discarded
    T, r_F = _kabsch(P_F, P_I, w)
    g123 = vis[:, j123].all(axis=1)
    if attitude == "paper" and g123.any():
        Tp = body_frame_from_markers(m[g123, j123[0]], m[g123, j123[1]], m[g123, j123[2]], layout)
        T[g123] = Tp
        # F from every visible body-fixed marker with the Eqs. 41-43 attitude
        wb = w_base[g123]
        rF_k = P_I[g123] - P_F[g123] @ _T(Tp)
        r_F[g123] = (wb[:, None, :] @ rF_k)[:, 0] / wb.sum(axis=1)[:, None]
    cg = np.broadcast_to(np.asarray(cg_F, dtype=float), (n, 3))
    pos = r_F + (T @ cg[:, :, None])[:, :, 0]
    return T, r_F, pos, ok


def rotor_angle_from_markers(
    markers_world: np.ndarray, layout: MarkerLayout, T_IB: np.ndarray, r_F: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Lower-rotor phase (rad, wrapped, positive about K_B, relative to the body) and availability from g4/g5 (N,M,3) world m, T_IB (N,3,3), r_F (N,3) paper m."""
    m = np.asarray(markers_world, dtype=float)
    i4, i5 = layout.index(layout.rotor_names[0]), layout.index(layout.rotor_names[1])
    g4 = frames.world_to_paper(m[:, i4])
    g5 = frames.world_to_paper(m[:, i5])
    v4 = np.all(np.isfinite(g4), axis=-1)
    v5 = np.all(np.isfinite(g5), axis=-1)
    Tt = np.swapaxes(np.asarray(T_IB, dtype=float), -1, -2)
    both = np.einsum("nij,nj->ni", Tt, np.where((v4 & v5)[:, None], g4 - g5, 0.0))
    b4 = np.einsum("nij,nj->ni", Tt, np.where(v4[:, None], g4 - r_F, 0.0))  # from F, body axes
    b5 = -np.einsum("nij,nj->ni", Tt, np.where(v5[:, None], g5 - r_F, 0.0))  # g5 is opposite g4
    vec = np.where((v4 & v5)[:, None], both, np.where(v4[:, None], b4, b5))
    return np.arctan2(vec[:, 1], vec[:, 0]), v4 | v5


# --------------------------------------------------------------------------------------
# differences, running averages, unwrapping (one implementation for both paths)
# --------------------------------------------------------------------------------------
def _unwrap_corrections(
    e: np.ndarray, prev_e: np.ndarray | None = None, prev_c: np.ndarray | None = None
) -> np.ndarray:
    """Cumulative 2 pi corrections C with e + C continuous; continues (prev_e, prev_c) when given."""
    e = np.asarray(e, dtype=float)
    if prev_e is None:
        d = np.diff(e, axis=0)
        start = np.zeros((1,) + e.shape[1:])
    else:
        d = np.diff(np.concatenate([prev_e[None], e]), axis=0)
        start = None
    step = frames.wrap_angle(d) - d
    if start is not None:
        return np.concatenate([start, np.cumsum(step, axis=0)])
    return prev_c + np.cumsum(step, axis=0)


def _diff_backward(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Causal second-order (three-point, non-uniform) derivative of y (n,k) at every sample; first order at the 2nd sample, 0 at the 1st."""
    n = len(t)
    out = np.zeros_like(y)
    if n >= 2:
        out[1] = (y[1] - y[0]) / (t[1] - t[0])
    if n >= 3:
        h1 = (t[1:-1] - t[:-2])[:, None]
        h2 = (t[2:] - t[1:-1])[:, None]
        out[2:] = (
            y[:-2] * (h2 / (h1 * (h1 + h2)))
            - y[1:-1] * ((h1 + h2) / (h1 * h2))
            + y[2:] * ((2.0 * h2 + h1) / (h2 * (h1 + h2)))
        )
    return out


def _diff_central(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Second-order central (non-uniform) derivative of y (n,k), second-order one-sided at the ends."""
    n = len(t)
    if n >= 3:
        return np.gradient(y, t, axis=0, edge_order=2)
    if n == 2:
        return np.repeat((y[1:] - y[:1]) / (t[1] - t[0]), 2, axis=0)
    return np.zeros_like(y)


def _window_mean(x: np.ndarray, before: int, after: int) -> np.ndarray:
    """Mean of x (n,k) over samples k-before .. k+after (clipped at the ends), summed directly (no cumulative-sum cancellation)."""
    n = len(x)
    pad = np.concatenate([np.zeros((before,) + x.shape[1:]), x, np.zeros((after,) + x.shape[1:])])
    s = np.lib.stride_tricks.sliding_window_view(pad, before + after + 1, axis=0).sum(axis=-1)
    i = np.arange(n)
    cnt = np.minimum(i + after, n - 1) - np.maximum(i - before, 0) + 1
    return s / cnt.reshape((n,) + (1,) * (x.ndim - 1))


def _mean_trailing(x: np.ndarray, w: int) -> np.ndarray:
    """Running mean of the last w samples (fewer at the start) of x (n,k): causal."""
    return _window_mean(x, w - 1, 0)


def _trailing_mean_last(buf: deque) -> np.ndarray:
    """Mean of the (at most window) buffered differences: the last row of _mean_trailing, for streaming."""
    return np.add.reduce(np.array(buf), axis=0) / len(buf)


def _mean_centered(x: np.ndarray, w: int) -> np.ndarray:
    """Running mean over w samples centred on each sample (k - w//2 .. k + (w-1)//2, clipped at the ends) of x (n,k)."""
    return _window_mean(x, w // 2, (w - 1) // 2)


def _rate(t: np.ndarray, y: np.ndarray, window: int, centered: bool) -> np.ndarray:
    """Smoothed time derivative of y (n,k): central + centred mean, or backward + trailing mean (0 at the first sample, which has no backward difference)."""
    if centered:
        return _mean_centered(_diff_central(t, y), window)
    out = np.zeros_like(y)
    if len(t) >= 2:
        out[1:] = _mean_trailing(_diff_backward(t, y)[1:], window)
    return out


def _rotor_unwrap(
    t: float, a_meas: float, state: tuple[float, float, float] | None
) -> tuple[float, tuple[float, float, float]]:
    """One step of predictive unwrapping of the rotor phase; state = (t, unwrapped phase, raw speed)."""
    if state is None:
        return a_meas, (t, a_meas, 0.0)
    t0, a0, w0 = state
    pred = a0 + w0 * (t - t0)
    a = pred + float(frames.wrap_angle(a_meas - pred))
    return a, (t, a, (a - a0) / (t - t0))


# --------------------------------------------------------------------------------------
# results
# --------------------------------------------------------------------------------------
@dataclass(eq=False)
class Estimate:
    """Offline estimate: time (s), CG position (paper frame, m), Euler angles (rad), body velocities (m/s), body rates (rad/s), rotor speed (rad/s), flags."""

    t: np.ndarray  # (N,) s
    pos_I: np.ndarray  # (N,3) m, mass centre, paper inertial frame (z down)
    euler: np.ndarray  # (N,3) rad, (phi, theta, psi) each in (-pi, pi]
    vel_B: np.ndarray  # (N,3) m/s, (u, v, w) body axes
    omega_B: np.ndarray  # (N,3) rad/s, (p, q, r) body axes
    rotor_speed: np.ndarray  # (N,) rad/s, lower rotor relative to the body, positive about K_B (held where not
    # measured; the commanded speed throughout when no frame of the trial shows a rotor marker)
    valid: np.ndarray  # (N,) bool: pose measured at this sample
    held: np.ndarray  # (N,) bool: pose and rates held from the last valid sample
    rotor_valid: np.ndarray  # (N,) bool: rotor phase measured at this sample
    T_IB: np.ndarray  # (N,3,3) body->inertial

    @property
    def pos_world(self) -> np.ndarray:
        """Mass-centre position in the ROS/Vicon world frame (Z up), m, (N,3)."""
        return frames.paper_to_world(self.pos_I)

    def sample(self, k: int) -> EstimateSample:
        """Sample k as an EstimateSample."""
        return EstimateSample(
            float(self.t[k]),
            self.pos_I[k].copy(),
            self.euler[k].copy(),
            self.vel_B[k].copy(),
            self.omega_B[k].copy(),
            float(self.rotor_speed[k]),
            bool(self.valid[k]),
            bool(self.held[k]),
            bool(self.rotor_valid[k]),
            self.T_IB[k].copy(),
        )


@dataclass(eq=False)
class EstimateSample:
    """One streaming estimate at time t (s): same quantities and units as Estimate, one sample."""

    t: float
    pos_I: np.ndarray
    euler: np.ndarray
    vel_B: np.ndarray
    omega_B: np.ndarray
    rotor_speed: float
    valid: bool
    held: bool
    rotor_valid: bool
    T_IB: np.ndarray

    @property
    def pos_world(self) -> np.ndarray:
        """Mass-centre position in the world frame (Z up), m."""
        return frames.paper_to_world(self.pos_I)

    @property
    def quat_world(self) -> np.ndarray:
        """Orientation (x, y, z, w) of base_link in world."""
        return frames.quat_world_from_T_IB(self.T_IB)


# --------------------------------------------------------------------------------------
# offline
# --------------------------------------------------------------------------------------
def _ffill_index(mask: np.ndarray) -> np.ndarray:
    """For each sample the index of the last True at or before it (first True before any)."""
    idx = np.where(mask, np.arange(len(mask)), -1)
    idx = np.maximum.accumulate(idx)
    first = int(np.argmax(mask))
    idx[idx < 0] = first
    return idx


def _fill(values: np.ndarray, mask: np.ndarray, n: int, ffill: np.ndarray) -> np.ndarray:
    out = np.zeros((n,) + values.shape[1:])
    out[mask] = values
    return out[ffill]


def estimate_trial(
    trial: Trial, cg_F_fn: CgFn | None = None, window: int = 10, centered: bool = True, attitude: str = "lsq"
) -> Estimate:
    """Offline estimate of the mass-centre motion, attitude, body velocities and rotor speed from a Trial's markers (SI, paper frame)."""
    if window < 1:
        raise ValueError(f"window must be >= 1, got {window}")
    t = np.asarray(trial.time, dtype=float)
    n = len(t)
    src = getattr(trial, "source", "") or getattr(trial, "name", "trial")
    if n == 0:
        raise TrialError(f"{src}: the trial has no marker frames")
    layout = trial.layout
    cgf = _CachedCg(cg_F_fn)
    d_im = float(trial.internal_mass.d_im)
    rot_cmd, psi = trial.command_at(t)
    psi = np.broadcast_to(np.asarray(psi, dtype=float), (n,))
    uniq, inv = np.unique(psi, return_inverse=True)
    cg = np.array([cgf(p, d_im) for p in uniq])[inv]
    markers = np.asarray(trial.markers, dtype=float)
    T, r_F, pos, ok = pose_from_markers(markers, layout, cg, attitude)
    if not ok.any():
        raise TrialError(
            f"{src}: no frame has 3 visible non-collinear body markers "
            f"({', '.join(layout.base_names)}); cannot estimate the pose"
        )
    est = _assemble(t, markers, layout, T, r_F, pos, ok, window, centered)
    if not est.rotor_valid.any():  # no rotor marker in the whole take (a pose-only trial): the commanded speed
        est.rotor_speed = np.broadcast_to(np.asarray(rot_cmd, dtype=float), (n,)).copy()
    return est


def _assemble(
    t: np.ndarray,
    markers: np.ndarray,
    layout: MarkerLayout,
    T: np.ndarray,
    r_F: np.ndarray,
    pos: np.ndarray,
    ok: np.ndarray,
    window: int,
    centered: bool,
) -> Estimate:
    n = len(t)
    tv, Tv, posv = t[ok], T[ok], pos[ok]
    eul_v = frames.euler_from_T_IB(Tv)
    eul_u = eul_v + _unwrap_corrections(eul_v)
    pos_dot = _rate(tv, posv, window, centered)
    eul_dot = _rate(tv, eul_u, window, centered)
    vel_v = np.einsum("nji,nj->ni", Tv, pos_dot)  # Eq. 1: T_IB^T d(pos)/dt
    om_v = frames.omega_from_euler_rates(eul_v, eul_dot)  # inverse of Eq. 2
    ff = _ffill_index(ok)

    # rotor: measured where the pose is valid and a rotor marker is visible
    a, rv = rotor_angle_from_markers(markers, layout, T, r_F)
    rv = rv & ok
    speed = np.zeros(n)
    if rv.any():
        tr, ar = t[rv], a[rv]
        au = np.empty(len(tr))
        state = None
        for k in range(len(tr)):
            au[k], state = _rotor_unwrap(float(tr[k]), float(ar[k]), state)
        sp = _rate(tr, au[:, None], window, centered)[:, 0]
        speed = _fill(sp, rv, n, _ffill_index(rv))
    est = Estimate(
        t=t.copy(),
        pos_I=_fill(posv, ok, n, ff),
        euler=_fill(eul_v, ok, n, ff),
        vel_B=_fill(vel_v, ok, n, ff),
        omega_B=_fill(om_v, ok, n, ff),
        rotor_speed=speed,
        valid=ok.copy(),
        held=~ok,
        rotor_valid=rv,
        T_IB=_fill(Tv, ok, n, ff),
    )
    for name in ("pos_I", "euler", "vel_B", "omega_B", "rotor_speed", "T_IB"):
        if not np.all(np.isfinite(getattr(est, name))):
            raise RuntimeError(f"estimator produced a non-finite {name} (a bug, please report)")
    return est


# --------------------------------------------------------------------------------------
# streaming
# --------------------------------------------------------------------------------------
class StreamingEstimator:
    """Causal marker-to-state estimator for a ROS node: feed one frame at a time with update()."""

    def __init__(
        self,
        layout: MarkerLayout,
        cg_F_fn: CgFn | None = None,
        window: int = 10,
        *,
        d_im: float = D_IM_DEFAULT,
        psi_im: float = PSI_IM_DEFAULT,
        attitude: str = "lsq",
    ):
        if window < 1:
            raise ValueError(f"window must be >= 1, got {window}")
        if attitude not in ("lsq", "paper"):
            raise ValueError(f"attitude must be 'lsq' or 'paper', got {attitude!r}")
        self.layout = layout
        self.window = int(window)
        self.attitude = attitude
        self.d_im = float(d_im)
        self.psi_im = float(psi_im)
        self._cg = _CachedCg(cg_F_fn)
        self.reset()

    def reset(self) -> None:
        """Forget all history (e.g. after a jump in time)."""
        self._t_last: float | None = None
        self._hist: deque = deque(maxlen=3)  # (t, pos, euler unwrapped) of valid samples
        self._dstate: deque = deque(maxlen=self.window)  # backward differences of (pos, euler)
        self._eul_prev: np.ndarray | None = None
        self._eul_corr = np.zeros(3)
        self._rot_hist: deque = deque(maxlen=3)
        self._drot: deque = deque(maxlen=self.window)
        self._rot_state: tuple[float, float, float] | None = None
        self._last: EstimateSample | None = None
        self._speed = 0.0

    def update(
        self, t: float, markers_world: np.ndarray, psi_im: float | None = None, d_im: float | None = None
    ) -> EstimateSample:
        """Estimate at time t (s) from one Vicon frame (M,3) world m (NaN/inf = occluded) and the current internal-mass angle psi_im (rad)."""
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"time stamp must be finite, got {t}")
        if self._t_last is not None and t <= self._t_last:
            raise ValueError(f"time stamps must increase: {t} after {self._t_last}")
        m = np.array(markers_world, dtype=float)
        if m.shape != (len(self.layout.names), 3):
            raise ValueError(
                f"markers must have shape ({len(self.layout.names)}, 3) in the order "
                f"{', '.join(self.layout.names)}, got {m.shape}"
            )
        m[~np.all(np.isfinite(m), axis=-1)] = np.nan
        if psi_im is not None:
            self.psi_im = float(psi_im)
        if d_im is not None:
            self.d_im = float(d_im)
        self._t_last = t
        cg = self._cg(self.psi_im, self.d_im)
        T, r_F, pos, ok = pose_from_markers(m[None], self.layout, cg, self.attitude)
        if not ok[0]:
            last = self._last
            if last is None:
                return EstimateSample(
                    t, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), 0.0, False, True, False, np.eye(3)
                )
            return EstimateSample(
                t,
                last.pos_I.copy(),
                last.euler.copy(),
                last.vel_B.copy(),
                last.omega_B.copy(),
                last.rotor_speed,
                False,
                True,
                False,
                last.T_IB.copy(),
            )
        T, r_F, pos = T[0], r_F[0], pos[0]
        eul = frames.euler_from_T_IB(T)
        self._eul_corr = (
            _unwrap_corrections(eul[None], self._eul_prev, self._eul_corr)[-1]
            if self._eul_prev is not None
            else np.zeros(3)
        )
        self._eul_prev = eul
        self._hist.append((t, np.concatenate([pos, eul + self._eul_corr])))
        pos_dot = eul_dot = np.zeros(3)
        if len(self._hist) >= 2:  # the first sample has no backward difference
            th = np.array([h[0] for h in self._hist])
            self._dstate.append(_diff_backward(th, np.array([h[1] for h in self._hist]))[-1])
            rate = _trailing_mean_last(self._dstate)
            pos_dot, eul_dot = rate[:3], rate[3:]
        vel = T.T @ pos_dot
        om = frames.omega_from_euler_rates(eul, eul_dot)

        a, rv = rotor_angle_from_markers(m[None], self.layout, T[None], r_F[None])
        if rv[0]:
            au, self._rot_state = _rotor_unwrap(t, float(a[0]), self._rot_state)
            self._rot_hist.append((t, au))
            if len(self._rot_hist) >= 2:
                tr = np.array([h[0] for h in self._rot_hist])
                self._drot.append(_diff_backward(tr, np.array([[h[1]] for h in self._rot_hist]))[-1])
                self._speed = float(_trailing_mean_last(self._drot)[0])
        self._last = EstimateSample(t, pos, eul, vel, om, self._speed, True, False, bool(rv[0]), T)
        return self._last
