"""Residual loads: what the measured motion needs (Eqs. 1-5 on smoothed kinematics) minus what the model gives.

For every frame of a trial the mass-center pose is rebuilt from the body-fixed markers
(least-squares rigid fit, Eqs. 41-45 generalised to any visible markers), smoothed, and
differentiated. The needed force is m a_I (inertial axes, Eq. 4 written in I) and the
needed moment I dw/dt + w x I w (body axes, Eq. 5). The model's loads are evaluated at
the measured state: the rotor-lag filter states (Eqs. 15-16) and the contact springs
(Eqs. 37-40) are integrated along the measured motion, the actuators (motor, servo,
battery charge) along the trial's commands. The model's load series is smoothed by the
same kernel the needed loads carry, so the residual is the (smoothed) missing load.

Candidates (``candidate_*``) are regressed on these residuals: an effect's loads along
its parameters at the measured states, or a model parameter by finite differences.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.ndimage import gaussian_filter1d

from rotochute_sim.analysis.discovery import differentiate
from rotochute_sim.analysis.discovery.differentiate import Differentiator
from rotochute_sim.errors import UserError
from rotochute_sim.model import dynamics as dyn
from rotochute_sim.model.frames import T_IB as T_IB_of
from rotochute_sim.model.frames import euler_from_T_IB, omega_from_euler_rates
from rotochute_sim.model.simulator import Commands, Simulator, Snapshot, Trajectory
from rotochute_sim.model.vehicle import InitialCondition, Model
from rotochute_sim.trials.commands import commands_from_trial

PHASES = ("ground", "powered flight", "unpowered flight", "impact")
LOAD_AXES = ("F_x", "F_y", "F_z", "M_x", "M_y", "M_z")  # force inertial (paper I), moment body
D_REF = 0.254  # m: reference diameter (vehicle.ref_diameter, Table 1 D)
L_REF = 0.05  # m: moment arm that makes a moment comparable to a force (CG to rotor ~ 7 cm)
SMOOTH_LOAD_S = 0.020  # s: the residual's time scale near contacts and edges (weights)
SMOOTH_ERROR_S = 0.020  # s: smoothing of the output error (simulated minus measured motion)


class DiagnoseError(UserError):
    """Trials cannot be diagnosed or fitted (too few markers, too short, a model that diverges)."""


# ---- pose from markers --------------------------------------------------------------------
@dataclass
class MarkerPose:
    """Pose of the marker body frame per frame on a uniform time grid: F point (paper I, m), T_IB, valid mask."""

    t: np.ndarray
    pos_F_I: np.ndarray
    T: np.ndarray
    valid: np.ndarray
    noise_m: float = 0.0  # marker noise per axis, from the rigid-fit residuals, m
    occlusion: float = 0.0  # share of body-marker samples missing


def marker_pose(trial: Any) -> MarkerPose:
    """Rigid fit of the visible body-fixed markers per frame, resampled to the nominal frame rate (s, m, rad)."""
    layout = trial.layout
    names = [n for n in trial.marker_names if n not in layout.rotor_names]
    idx = [list(trial.marker_names).index(n) for n in names]
    body = np.array([layout.position_F(n) for n in names])  # (K,3) from F, body axes
    mk = np.asarray(trial.markers, dtype=float)[:, idx, :] * np.array([1.0, -1.0, -1.0])  # world -> paper I
    n = len(trial.time)
    pos = np.full((n, 3), np.nan)
    T = np.tile(np.eye(3), (n, 1, 1))
    ok = np.zeros(n, dtype=bool)
    ss, dof = 0.0, 0
    for k in range(n):
        vis = np.all(np.isfinite(mk[k]), axis=1)
        if vis.sum() < 3:
            continue
        b, w = body[vis], mk[k, vis]
        bc, wc = b.mean(0), w.mean(0)
        H = (b - bc).T @ (w - wc)
        U, _, Vt = np.linalg.svd(H)
        d = np.sign(np.linalg.det(Vt.T @ U.T))
        R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
        T[k] = R
        pos[k] = wc - R @ bc
        ok[k] = True
        if vis.sum() > 3:
            ss += float(np.sum((w - (pos[k] + b @ R.T)) ** 2))
            dof += 3 * int(vis.sum()) - 6
    if ok.sum() < 10:
        raise DiagnoseError(f"trial '{trial.name}': fewer than 10 frames with 3 or more body markers visible")
    t_raw = np.asarray(trial.time, dtype=float)[ok]
    rate = float(trial.frame_rate_hz)
    t = np.arange(t_raw[0], t_raw[-1] + 0.5 / rate, 1.0 / rate)
    eul = np.unwrap(euler_from_T_IB(T[ok]), axis=0)
    pos_u = np.stack([np.interp(t, t_raw, pos[ok, j]) for j in range(3)], axis=1)
    eul_u = np.stack([np.interp(t, t_raw, eul[:, j]) for j in range(3)], axis=1)
    valid = np.interp(t, np.asarray(trial.time, float), ok.astype(float)) > 0.5
    noise = math.sqrt(ss / dof) if dof > 0 else 0.0
    occl = float(np.mean(~np.all(np.isfinite(mk), axis=2)))
    return MarkerPose(t, pos_u, T_IB_of(eul_u), valid, noise, occl)


# ---- actuators along the commands ---------------------------------------------------------
def actuator_history(model: Model, trial: Any, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Actuator states a (N,4: rotor rad/s, phase rad, charge C, psi_IM rad) and commands (N,2) at times t, from the trial's commands."""
    prm, dt = model.prm, model.dt
    t0, t1 = float(t[0]), float(t[-1])
    n = int(math.ceil((t1 - t0) / dt)) + 2
    tt = t0 + dt * np.arange(n)
    cmds = _link_output(trial)  # what the vehicle acts on: the Futaba link's output (commands are as sent)
    rot, srv = commands_at(cmds, tt)
    om, ph, q, psi = 0.0, 0.0, 0.0, float(trial.internal_mass.psi_im)
    a = np.zeros((n, 4))
    eu, ed = math.exp(-dt / prm[dyn.TAU_UP]), math.exp(-dt / prm[dyn.TAU_DOWN])
    for k in range(n):
        a[k] = om, ph, q, psi
        c = rot[k]
        powered = c > 0
        cur = prm[dyn.I_0] + prm[dyn.I_LIN] * abs(om) + prm[dyn.I_QUAD] * om * om if powered else 0.0
        q += cur * dt
        ph += om * dt
        om = c + (om - c) * (eu if c >= om else ed)
        rate = np.clip((srv[k] - psi) / prm[dyn.SERVO_TAU], -prm[dyn.SERVO_RATE], prm[dyn.SERVO_RATE])
        psi += rate * dt
    A = np.stack([np.interp(t, tt, a[:, j]) for j in range(4)], axis=1)
    r_c, s_c = commands_at(cmds, t)
    return A, np.stack([r_c, s_c], axis=1)


# ---- kinematics -----------------------------------------------------------------------------
@dataclass
class Kinematics:
    """Smoothed measured motion of the mass center (paper frames, SI) on a uniform grid."""

    t: np.ndarray
    pos_I: np.ndarray
    euler: np.ndarray
    vel_B: np.ndarray
    omega_B: np.ndarray
    acc_I: np.ndarray  # needed-load smoothing
    omega_dot_B: np.ndarray  # needed-load smoothing
    omega_Bh: np.ndarray  # needed-load smoothing
    valid: np.ndarray


def _cg_F(model: Model, psi: np.ndarray) -> np.ndarray:
    out = np.zeros(dyn.N_OUT)
    res = np.zeros((len(psi), 3))
    cache: dict[float, np.ndarray] = {}
    for k, p in enumerate(psi):
        key = round(float(p), 6)
        if key not in cache:
            dyn.mass_properties(model.prm, float(p), out)
            cache[key] = out[dyn.OUT_CG : dyn.OUT_CG + 3].copy()
        res[k] = cache[key]
    return res


def kinematics(pose: MarkerPose, model: Model, psi_im: np.ndarray, diff: Differentiator | None = None) -> Kinematics:
    """Mass-center kinematics for this model's mass center: light smoothing for the state, the differentiator's
    bandwidth (discovery.differentiate, Savitzky-Golay by default) for the needed loads."""
    diff = diff or differentiate.DEFAULT
    dt = float(pose.t[1] - pose.t[0])
    cg = _cg_F(model, psi_im)
    pos = pose.pos_F_I + np.einsum("nij,nj->ni", pose.T, cg)
    eul = np.unwrap(euler_from_T_IB(pose.T), axis=0)
    st = differentiate.STATE
    ps, es = st.smooth(pos, dt), st.smooth(eul, dt)
    vel_I = st.derivative(pos, dt, 1)
    ed = st.derivative(eul, dt, 1)
    T = T_IB_of(es)
    vel_B = np.einsum("nji,nj->ni", T, vel_I)
    om = omega_from_euler_rates(es, ed)
    acc = diff.derivative(pos, dt, 2)
    eh = diff.smooth(eul, dt)
    omh = omega_from_euler_rates(eh, diff.derivative(eul, dt, 1))
    omd = np.gradient(omh, dt, axis=0, edge_order=2)
    return Kinematics(pose.t, ps, es, vel_B, om, acc, omd, omh, pose.valid)


def smooth_like_needed(series: np.ndarray, dt: float, diff: Differentiator | None = None) -> np.ndarray:
    """A load series through the kernel the needed loads carry (the differentiator's load_kernel)."""
    return (diff or differentiate.DEFAULT).load_kernel(series, dt)


# ---- model along the measured motion --------------------------------------------------------
@dataclass
class TrialResidual:
    """One trial diagnosed against one model: measured states, model outputs, needed/model/residual loads (N, N m)."""

    trial: Any
    t: np.ndarray
    kin: Kinematics
    act: np.ndarray
    cmd: np.ndarray
    x: np.ndarray  # (N,14) measured rigid state + rotor-lag filters
    out: np.ndarray  # (N, N_OUT) model diagnostics at the measured state
    T: np.ndarray
    needed: np.ndarray  # (N,6) F inertial, M body
    model_loads: np.ndarray  # (N,6) smoothed like needed
    residual: np.ndarray  # (N,6)
    phase: np.ndarray  # (N,) index into PHASES
    mass: np.ndarray
    snap_data: list = field(default_factory=list, repr=False)
    diff: Any = None  # the differentiator of the needed loads (discovery.differentiate)

    @property
    def dt(self) -> float:
        """Frame interval, s."""
        return float(self.t[1] - self.t[0])

    def residual_body(self) -> np.ndarray:
        """Residual force in body axes (N) and moment (N m), (N,6)."""
        f = np.einsum("nji,nj->ni", self.T, self.residual[:, :3])
        return np.concatenate([f, self.residual[:, 3:]], axis=1)

    def snapshots(self, model: Model) -> list[Snapshot]:
        """The effects' view of the model at every measured frame."""
        return [
            Snapshot(model, float(tk), xk, ak, dak, outk, rc, vd, vf, vv)
            for (tk, xk, ak, dak, outk, rc, vd, vf, vv) in self.snap_data
        ]


def _load_vectors(out: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return out[..., dyn.O_F : dyn.O_F + 3], out[..., dyn.O_M : dyn.O_M + 3]


def model_along(
    model: Model, trial: Any, pose: MarkerPose, keep_snapshots: bool = True, diff: Differentiator | None = None
) -> TrialResidual:
    """The model's loads at every measured state of one trial (contact springs and rotor lag driven by the measured motion)."""
    t = pose.t
    diff = diff or differentiate.DEFAULT
    act, cmd = actuator_history(model, trial, t)
    kin = kinematics(pose, model, act[:, dyn.A_PSI], diff)
    n, dt_f = len(t), float(t[1] - t[0])
    prm, verts = model.prm, model.verts
    nx = model.n_states
    X = np.zeros((n, dyn.N_RIGID))
    X[:, 0:3], X[:, 3:6], X[:, 6:9], X[:, 9:12] = kin.pos_I, kin.euler, kin.vel_B, kin.omega_B
    # rotor-lag filters, Eqs. 15-16, driven by the measured attitude
    g = 1.0 - math.exp(-dt_f / prm[dyn.TAU])
    X[0, 12:14] = X[0, 3:5]
    for k in range(1, n):
        X[k, 12:14] = X[k - 1, 12:14] + g * (0.5 * (X[k, 3:5] + X[k - 1, 3:5]) - X[k - 1, 12:14])
    x = np.zeros(nx)
    a = act[0].copy()
    outs = np.zeros((n, dyn.N_OUT))
    nv = model.n_vertices
    active = np.zeros(nv, dtype=np.bool_)
    vdepth, vfn, vvel = np.zeros(nv), np.zeros(nv), np.zeros((nv, 3))
    dx, da, out = np.zeros(nx), np.zeros(dyn.N_AUX), np.zeros(dyn.N_OUT)
    ext = np.zeros(6)
    h = model.dt
    sub = max(int(round(dt_f / h)), 1)
    hs = dt_f / sub
    snaps = []
    springs = slice(dyn.N_RIGID, nx)
    for k in range(n):
        x[: dyn.N_RIGID] = X[k]
        a[:] = act[k]
        rc, pc = cmd[k]
        dyn.mark_active(x, a, dt_f, prm, verts, model.rmax, active, out)
        dyn.derivatives(x, a, rc, pc, ext, prm, verts, active, dx, da, out, vdepth, vfn, vvel)
        outs[k] = out
        if keep_snapshots:
            snaps.append(
                (
                    t[k],
                    x[: dyn.N_RIGID].copy(),
                    a.copy(),
                    da.copy(),
                    out.copy(),
                    rc,
                    vdepth.copy(),
                    vfn.copy(),
                    vvel.copy(),
                )
            )
        if k == n - 1:
            break
        # integrate the contact springs to the next frame along the (linearly interpolated) measured motion
        n_act = dyn.mark_active(x, a, dt_f, prm, verts, model.rmax, active, out)
        if n_act == 0 and not np.any(x[springs]):
            continue
        if n_act == 0:
            x[springs] = 0.0
            continue
        for j in range(sub):
            s0, s1 = j / sub, (j + 1) / sub
            xa = X[k] + s0 * (X[k + 1] - X[k])
            xm = X[k] + 0.5 * (s0 + s1) * (X[k + 1] - X[k])
            xb = X[k] + s1 * (X[k + 1] - X[k])
            base = x[springs].copy()
            ks = []
            for xr, c in ((xa, 0.0), (xm, 0.5), (xm, 0.5), (xb, 1.0)):
                x[: dyn.N_RIGID] = xr
                x[springs] = base + (c * hs * ks[-1] if ks else 0.0)
                dyn.derivatives(x, a, rc, pc, ext, prm, verts, active, dx, da, out, vdepth, vfn, vvel)
                ks.append(dx[springs].copy())
            x[springs] = base + hs / 6.0 * (ks[0] + 2 * ks[1] + 2 * ks[2] + ks[3])
            x[: dyn.N_RIGID] = xb
            dyn.reset_released(x, a, prm, verts, active, out)
    T = T_IB_of(kin.euler)
    F_B, M_B = _load_vectors(outs)
    F_I = np.einsum("nij,nj->ni", T, F_B)
    mass = outs[:, dyn.OUT_MASS]
    model_loads = smooth_like_needed(np.concatenate([F_I, M_B], axis=1), dt_f, diff)
    # needed loads, Eqs. 4-5
    Iv = outs[:, dyn.OUT_I : dyn.OUT_I + 6]
    Imat = np.stack([Iv[:, [0, 1, 2]], Iv[:, [1, 3, 4]], Iv[:, [2, 4, 5]]], axis=1)
    w, wd = kin.omega_Bh, kin.omega_dot_B
    Mn = np.einsum("nij,nj->ni", Imat, wd) + np.cross(w, np.einsum("nij,nj->ni", Imat, w))
    needed = np.concatenate([mass[:, None] * kin.acc_I, Mn], axis=1)
    res = needed - model_loads
    # phases
    fc = np.linalg.norm(outs[:, dyn.O_FC : dyn.O_FC + 3], axis=1)
    in_contact = outs[:, dyn.O_NC] > 0
    wt = mass * model.params.get("environment.gravity")
    fc_s = gaussian_filter1d(fc, SMOOTH_LOAD_S / dt_f, mode="nearest")
    phase = np.where(
        in_contact | (fc_s > 0.2 * wt), np.where(np.maximum(fc, fc_s) > 2.0 * wt, 3, 0), np.where(cmd[:, 0] > 0, 1, 2)
    )
    # a frame is "ground" only if it is quasi-static: contact near a landing counts as impact
    return TrialResidual(
        trial, t, kin, act, cmd, X, outs, T, needed, model_loads, res, phase.astype(int), mass, snaps, diff
    )


def prepare(
    trials: Sequence[Any],
    model: Model,
    poses: Sequence[MarkerPose] | None = None,
    keep_snapshots: bool = True,
    diff: Differentiator | None = None,
) -> list[TrialResidual]:
    """Residual loads of every trial against the model."""
    poses = poses or [marker_pose(tr) for tr in trials]
    return [model_along(model, tr, p, keep_snapshots, diff) for tr, p in zip(trials, poses)]


# ---- regression weights and shares -----------------------------------------------------------
def weights(r: TrialResidual) -> np.ndarray:
    """Per-sample, per-axis weights (1/N, 1/(N m)) making loads dimensionless (weight units) on observable samples; 0 on quasi-static ground contact."""
    wt = r.mass * 9.81
    w = np.concatenate([np.repeat(1.0 / wt[:, None], 3, 1), np.repeat(1.0 / (wt[:, None] * L_REF), 3, 1)], axis=1)
    obs = (r.phase != 0) & r.kin.valid
    # flight samples within the load smoothing of a contact carry the contact's artifacts
    contact = r.phase == 0
    near = gaussian_filter1d(contact.astype(float) + (r.phase == 3), 3 * SMOOTH_LOAD_S / r.dt, mode="nearest") > 1e-3
    obs &= ~(near & ((r.phase == 1) | (r.phase == 2)))
    # the edges of the record carry the smoothing's end effects
    edge = int(round(3 * SMOOTH_LOAD_S / r.dt))
    obs[:edge] = False
    obs[-edge:] = False
    # impacts: the noisiest loads (pose noise x contact stiffness); down-weight
    w = w * obs[:, None]
    w[r.phase == 3] *= 0.3
    return w


def stack(rs: Sequence[TrialResidual], series: Sequence[np.ndarray] | None = None) -> np.ndarray:
    """Weighted, flattened residual (or other load series) of all trials (dimensionless)."""
    series = series if series is not None else [r.residual for r in rs]
    return np.concatenate([(s * weights(r)).ravel() for r, s in zip(rs, series)])


# ---- effect loads at the measured states -----------------------------------------------------
def effect_loads(effect: Any, r: TrialResidual, snaps: list[Snapshot]) -> np.ndarray:
    """An effect's loads along the measured motion, (N,6): force inertial (N), moment body (N m), smoothed like the needed loads."""
    out = np.zeros((len(snaps), 6))
    ns = len(getattr(effect, "states", {}) or {})
    xs = np.array(list(effect.states.values()), dtype=float) if ns else None
    for k, s in enumerate(snaps):
        f, m = effect.loads(s)
        out[k, :3] = s.T_IB @ np.asarray(f, dtype=float)
        out[k, 3:] = np.asarray(m, dtype=float)
        if ns:
            xs = xs + r.dt * np.asarray(effect.derivatives(s, xs), dtype=float)
    if not np.all(np.isfinite(out)):
        raise DiagnoseError(f"effect '{effect.name}' returned non-finite loads along the measured motion")
    return smooth_like_needed(out, r.dt, r.diff)


def param_scale(cls: type, name: str) -> float:
    """A step (SI) on an effect parameter: its typical size if declared, else its default, else 1e-3."""
    typ = getattr(cls, "typical", {}) or {}
    if typ.get(name):
        return abs(float(typ[name]))
    d = float(cls.params.get(name, 0.0))
    return abs(d) if d else 1e-3


@dataclass
class Regression:
    """A candidate fitted to the residual loads: parameters (SI), share explained, predicted loads per trial."""

    name: str
    kind: str  # "effect" or "param"
    params: dict[str, float]
    explained: float
    predicted: list[np.ndarray]
    sigma: dict[str, float] = field(default_factory=dict)
    removed: float = 0.0  # weighted residual power removed (dimensionless, as stack())
    removed_by_phase: np.ndarray = field(default_factory=lambda: np.zeros(len(PHASES)))


def power_by_phase(rs: Sequence[TrialResidual], v: np.ndarray) -> np.ndarray:
    """Power of a stacked (stack()) weighted series per phase."""
    out = np.zeros(len(PHASES))
    i = 0
    for r in rs:
        n = len(r.t)
        blk = v[i : i + 6 * n].reshape(n, 6)
        i += 6 * n
        for pi in range(len(PHASES)):
            out[pi] += float(np.sum(blk[r.phase == pi] ** 2))
    return out


def _share(r0: np.ndarray, r1: np.ndarray) -> float:
    s0 = float(r0 @ r0)
    return 0.0 if s0 <= 0 else 1.0 - float(r1 @ r1) / s0


def regress_effect(
    cls: type,
    rs: Sequence[TrialResidual],
    snaps: Sequence[list[Snapshot]],
    base_values: dict[str, float] | None = None,
    iterations: int = 4,
) -> Regression:
    """Gauss-Newton fit of an effect's parameters so that its loads match the residual loads (linear effects: one step)."""
    names = list(cls.params)
    theta = np.array([float((base_values or {}).get(k, cls.params[k])) for k in names])
    scale = np.array([param_scale(cls, k) for k in names])
    y = stack(rs)

    def pred(th):
        eff = cls(**dict(zip(names, th)))
        return [effect_loads(eff, r, s) for r, s in zip(rs, snaps)]

    p0 = pred(theta)
    f0 = stack(rs, p0)
    cov = None
    for _it in range(iterations):
        J = np.zeros((len(y), len(names)))
        for j in range(len(names)):
            th = theta.copy()
            th[j] += 0.1 * scale[j]
            J[:, j] = (stack(rs, pred(th)) - f0) / (0.1 * scale[j])
        Js = J * scale
        step, *_ = np.linalg.lstsq(Js, y - f0, rcond=None)
        theta = theta + step * scale
        p0 = pred(theta)
        f1 = stack(rs, p0)
        lin = np.linalg.norm(f1 - f0 - J @ (step * scale)) / max(np.linalg.norm(y), 1e-30)
        f0 = f1
        try:
            dof = max(len(y) - len(names), 1)
            s2 = float((y - f0) @ (y - f0)) / max(np.count_nonzero(y), 1)
            cov = np.linalg.pinv(Js.T @ Js) * s2 * (len(y) / dof)
        except np.linalg.LinAlgError:
            cov = None
        if lin < 1e-3:
            break
    res_after = [r.residual - p for r, p in zip(rs, p0)]
    sigma = (
        {k: float(math.sqrt(max(cov[i, i], 0.0)) * scale[i]) for i, k in enumerate(names)} if cov is not None else {}
    )
    y1 = stack(rs, res_after)
    return Regression(
        cls.name,
        "effect",
        dict(zip(names, theta.tolist())),
        _share(y, y1),
        p0,
        sigma,
        float(y @ y - y1 @ y1),
        power_by_phase(rs, y) - power_by_phase(rs, y1),
    )


def regress_params(
    keys: Sequence[str], model: Model, rs: Sequence[TrialResidual], poses: Sequence[MarkerPose], rel_step: float = 0.05
) -> Regression:
    """Linearised re-estimate of model parameters (``section.key`` or ``section.key[i]``) from the residual loads."""
    from rotochute_sim.model.params import ParamError

    y = stack(rs)
    J = np.zeros((len(y), len(keys)))
    steps = []
    vals = []
    for j, key in enumerate(keys):
        v0 = get_param(model.params, key)
        step = rel_step * (abs(v0) if v0 else 0.01)
        P = model.params.copy()
        try:
            set_param(P, key, v0 + step)
        except ParamError:
            step = -step
            set_param(P, key, v0 + step)
        m2 = model.with_params(P)
        rs2 = prepare([r.trial for r in rs], m2, poses, keep_snapshots=False)
        J[:, j] = (stack(rs2) - y) / step
        steps.append(step)
        vals.append(v0)
    # r(theta0 + d) ~ r0 + J d -> choose d to cancel r0
    d, *_ = np.linalg.lstsq(J, -y, rcond=None)
    after = y + J @ d
    params = {k: float(v + dd) for k, v, dd in zip(keys, vals, d)}
    return Regression(
        " ".join(keys),
        "param",
        params,
        _share(y, after),
        [],
        {},
        float(y @ y - after @ after),
        power_by_phase(rs, y) - power_by_phase(rs, after),
    )


# ---- parameters by dotted key with an optional component index -------------------------------
def _split_key(key: str) -> tuple[str, int | None]:
    if key.endswith("]") and "[" in key:
        base, _, idx = key[:-1].partition("[")
        return base, int(idx)
    return key, None


def get_param(P: Any, key: str) -> float:
    """SI value of ``section.key`` or of component i of ``section.key[i]``."""
    base, i = _split_key(key)
    v = P.get(base)
    if i is None:
        if not np.isscalar(v):
            raise DiagnoseError(f"parameter '{key}' is a vector; name a component, e.g. '{key}[0]'")
        return float(v)
    arr = np.asarray(v, dtype=float)
    if not 0 <= i < arr.size:
        raise DiagnoseError(f"parameter '{key}': index out of range (size {arr.size})")
    return float(arr[i])


def set_param(P: Any, key: str, value: float) -> None:
    """Set ``section.key`` or component i of ``section.key[i]`` to an SI value (in place)."""
    from rotochute_sim.model.params import UNITS

    base, i = _split_key(key)
    e = P.entry(base)
    if i is None:
        P.set(base, float(value) / UNITS[e.unit], where=f"fit {key}")
    else:
        arr = np.array(e.value, dtype=float)
        arr[i] = value
        P.set(base, (arr / UNITS[e.unit]).tolist(), where=f"fit {key}")


# ---- simulating a trial as measured ---------------------------------------------------------
_SETTLED: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}


_LINK: dict[bytes, Commands] = {}


def _link_output(trial: Any, radio: bool = True) -> Commands:
    """commands_from_trial(trial, radio), cached by the trial's commands and length (the link's
    parameters are read from params/radio.yaml on every call, ~0.1 s; diagnose asks hundreds of times)."""
    key = b"".join(
        np.ascontiguousarray(np.asarray(v, float)).tobytes()
        for v in (
            trial.cmd_time,
            trial.rotor_cmd,
            trial.servo_cmd,
            [trial.internal_mass.psi_im, float(trial.time[-1]), float(radio)],
        )
    )
    if key not in _LINK:
        if len(_LINK) > 256:
            _LINK.clear()
        _LINK[key] = commands_from_trial(trial, radio=radio)
    return _LINK[key]


def commands_at(cmds: Commands, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Piecewise-constant commands (rad/s, rad) in force at times t (s); before the first: the first."""
    i = np.clip(np.searchsorted(cmds.time_s, np.asarray(t, float) + 1e-12, side="right") - 1, 0, len(cmds.time_s) - 1)
    return np.asarray(cmds.rotor, float)[i], np.asarray(cmds.psi, float)[i]


def commands_of(trial: Any, t0: float = 0.0, radio: bool = True) -> Commands:
    """What the vehicle acts on (rad/s, rad): the trial's commands through the Futaba link (commands_from_trial,
    as simulate and compare drive the model), on a clock that starts at trial time t0 (a run starts at 0)."""
    c = _link_output(trial, radio)
    t = np.asarray(c.time_s, float) - t0
    keep = np.r_[t[1:] > 0, True]  # the command in force at t0 and those after
    return Commands(np.maximum(t[keep], 0.0), np.asarray(c.rotor, float)[keep], np.asarray(c.psi, float)[keep])


def start_of(model: Model, pose: MarkerPose, trial: Any) -> InitialCondition | None:
    """The initial condition of a trial: None (settled on the ground) if it starts resting, else the measured state (ballistic fit of the first 60 ms)."""
    psi = float(trial.internal_mass.psi_im)
    cg = _cg_F(model, np.array([psi]))[0]
    # the free flight before the first contact (at most 0.3 s) fixes the start best
    alt = -(pose.pos_F_I[:, 2] + (pose.T @ cg)[:, 2])
    low = np.nonzero(alt < model.resting_altitude(psi) + 0.06)[0]
    n_free = int(low[0]) if len(low) else len(pose.t)
    n25 = min(len(pose.t), 25)
    if np.mean(alt[:n25]) < model.resting_altitude(psi) + 0.01 and np.ptp(alt[:n25]) < 0.005:
        return None
    n = min(len(pose.t), int(round(0.3 / (pose.t[1] - pose.t[0]))), max(n_free, 8))
    ok = pose.valid[:n]
    tt = pose.t[:n] - pose.t[0]
    pos = pose.pos_F_I[:n] + pose.T[:n] @ cg
    eul = np.unwrap(euler_from_T_IB(pose.T[:n]), axis=0)
    cp = [np.polyfit(tt[ok], pos[ok, j], 3)[1:] for j in range(3)]
    ce = [np.polyfit(tt[ok], eul[ok, j], 3)[1:] for j in range(3)]
    p0 = np.array([c[2] for c in cp])
    v0 = np.array([c[1] for c in cp])
    e0 = np.array([c[2] for c in ce])
    ed = np.array([c[1] for c in ce])
    w = omega_from_euler_rates(e0, ed)
    v_w = v0 * np.array([1.0, -1.0, -1.0])
    return InitialCondition(
        altitude=float(-p0[2]),
        x=float(p0[0]),
        y=float(p0[1]),
        roll=float(e0[0]),
        pitch=float(e0[1]),
        yaw=float(e0[2]),
        vx=float(v_w[0]),
        vy=float(v_w[1]),
        vz=float(v_w[2]),
        p=float(w[0]),
        q=float(w[1]),
        r=float(w[2]),
        psi_im=psi,
    )


#: a hop after this long at rest is simulated from its own start on the ground (as compare does), s
SEGMENT_REST_S = 0.3
#: ... that start is this long before the rotor is commanded on, s
SEGMENT_LEAD_S = 0.1


def _settled_at(model: Model, psi: float, x0: float, y0: float, yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """The model settled on the ground (internal mass at psi), moved to x0, y0 and turned to yaw (springs turned with it)."""
    key = model.prm.tobytes() + np.float64(psi).tobytes()
    if key not in _SETTLED:
        P0 = model.params.copy()
        P0.effects = {}
        sim0 = Simulator(Model(P0, []), settle=False)
        sim0.reset_on_ground(psi_im=psi, settle=True)
        _SETTLED[key] = sim0.state()
    x, a = _SETTLED[key]
    x, a = x.copy(), a.copy()
    dpsi = yaw - x[5]
    x[0], x[1], x[5] = x0, y0, yaw
    c, s = math.cos(dpsi), math.sin(dpsi)
    springs = x[dyn.N_RIGID :].reshape(-1, 3)  # contact springs: inertial displacements per vertex
    sx, sy = springs[:, 0].copy(), springs[:, 1].copy()
    springs[:, 0], springs[:, 1] = c * sx - s * sy, s * sx + c * sy
    x[dyn.N_RIGID :] = springs.ravel()
    return x, a


def _rest_pose(model: Model, pose: MarkerPose, psi: float, sel: np.ndarray) -> tuple[bool, float, float, float]:
    """Is the vehicle at rest on the ground over the samples sel; its mass-center x, y (m) and yaw (rad) there."""
    cg = _cg_F(model, np.array([psi]))[0]
    c = pose.pos_F_I[sel] + pose.T[sel] @ cg
    alt = -c[:, 2]
    rest = bool(len(sel) > 3 and np.mean(alt) < model.resting_altitude(psi) + 0.01 and np.ptp(alt) < 0.005)
    yaw = float(np.mean(np.unwrap(euler_from_T_IB(pose.T[sel])[:, 2])))
    return rest, float(np.mean(c[:, 0])), float(np.mean(c[:, 1])), yaw


def segments_of(model: Model, trial: Any, pose: MarkerPose) -> list[float]:
    """Trial times at which the model (re)starts: the record start, and SEGMENT_LEAD_S before each later hop
    that follows SEGMENT_REST_S at rest on the ground (compare.segment_starts: a landing's outcome is too
    sensitive to carry one run across several hops)."""
    t0 = float(pose.t[0])
    raw = _link_output(trial, radio=False)
    rot = np.asarray(raw.rotor, float)
    on = [float(raw.time_s[k]) for k in range(1, len(rot)) if rot[k] > 0 and rot[k - 1] <= 0]
    starts = [t0]
    for t_on in on:
        ts = t_on - SEGMENT_LEAD_S
        if ts - SEGMENT_REST_S <= starts[-1] + 1e-9 or ts >= float(pose.t[-1]):
            continue
        psi = float(commands_at(raw, np.array([ts]))[1][0])
        sel = np.flatnonzero((pose.t >= ts - SEGMENT_REST_S) & (pose.t <= ts) & pose.valid)
        if _rest_pose(model, pose, psi, sel)[0]:
            starts.append(ts)
    return starts


#: a landing after this long in free flight is simulated from the measured state just before it, s
TOUCHDOWN_FLIGHT_S = 0.15
#: ... when the mass center is this far above its resting altitude (~10 ms before contact at 4 m/s), m
TOUCHDOWN_MARGIN_M = 0.04
#: ... its state from a quadratic fit of this much free flight before that, s
TOUCHDOWN_FIT_S = 0.08


def touchdowns(model: Model, trial: Any, pose: MarkerPose) -> list[float]:
    """Trial times just before each landing from free flight (TOUCHDOWN_*), when the vehicle comes down upright-ish."""
    psi = float(trial.internal_mass.psi_im)
    cg = _cg_F(model, np.array([psi]))[0]
    alt = -(pose.pos_F_I[:, 2] + (pose.T @ cg)[:, 2]) - model.resting_altitude(psi)
    dt = float(pose.t[1] - pose.t[0])
    n_air = int(round(TOUCHDOWN_FLIGHT_S / dt))
    out = []
    high = alt > TOUCHDOWN_MARGIN_M
    k = 0
    n = len(alt)
    while k < n:
        if not high[k]:
            k += 1
            continue
        j = k
        while j < n and high[j]:
            j += 1
        if j < n and j - k >= n_air and j - int(round(TOUCHDOWN_FIT_S / dt)) > 0:
            out.append(float(pose.t[j - 1]))
        k = j
    return out


def state_at(model: Model, pose: MarkerPose, psi: float, t_end: float, window: float) -> InitialCondition:
    """The measured state at trial time t_end from a quadratic fit of the pose over the window s before it (free flight)."""
    cg = _cg_F(model, np.array([psi]))[0]
    sel = np.flatnonzero((pose.t >= t_end - window - 1e-9) & (pose.t <= t_end + 1e-9) & pose.valid)
    tt = pose.t[sel] - t_end
    pos = pose.pos_F_I[sel] + pose.T[sel] @ cg
    eul = np.unwrap(euler_from_T_IB(pose.T[sel]), axis=0)
    V = np.column_stack([np.ones_like(tt), tt, tt * tt])
    cp, *_ = np.linalg.lstsq(V, pos, rcond=None)
    ce, *_ = np.linalg.lstsq(V, eul, rcond=None)
    p0, v0, e0, ed = cp[0], cp[1], ce[0], ce[1]
    w = omega_from_euler_rates(e0, ed)
    v_w = v0 * np.array([1.0, -1.0, -1.0])
    return InitialCondition(
        altitude=float(-p0[2]),
        x=float(p0[0]),
        y=float(p0[1]),
        roll=float(e0[0]),
        pitch=float(e0[1]),
        yaw=float(e0[2]),
        vx=float(v_w[0]),
        vy=float(v_w[1]),
        vz=float(v_w[2]),
        p=float(w[0]),
        q=float(w[1]),
        r=float(w[2]),
        psi_im=psi,
    )


def simulate_as(model: Model, trial: Any, pose: MarkerPose, record_dt: float = 0.01) -> Trajectory:
    """Simulate the model through a trial as compare does: from its start (settled or measured), under the commands
    the vehicle acts on (through the radio link), one run per hop (segments_of), to its end (trial time)."""
    rest = segments_of(model, trial, pose)
    land = [t for t in touchdowns(model, trial, pose) if all(abs(t - r) > 0.05 for r in rest)]
    starts = sorted(rest + land)
    t_last = float(pose.t[-1])
    parts = []
    for i, ts in enumerate(starts):
        te = starts[i + 1] if i + 1 < len(starts) else t_last
        cmds = commands_of(trial, ts)
        psi = float(commands_at(cmds, np.array([0.0]))[1][0]) if i else float(trial.internal_mass.psi_im)
        sim = Simulator(model, settle=False)
        if ts in land:  # just before a landing: the measured state, the actuators as the model ran them
            sim.reset(state_at(model, pose, psi, ts, TOUCHDOWN_FIT_S))
            x, _ = sim.state()
            sim.set_state(x, parts[-1].a[-1].copy() if parts else sim.state()[1], 0.0)
            init = False
        else:
            init = start_of(model, pose, trial) if i == 0 else None
        if init is False:
            pass
        elif init is None:
            sel = np.flatnonzero((pose.t >= ts - (0.05 if i else 0.0)) & (pose.t <= ts + (0.0 if i else 0.05)))
            _, x0, y0, yaw = _rest_pose(model, pose, psi, sel)
            x, a = _settled_at(model, psi, x0, y0, yaw)
            sim.set_state(x, a, 0.0)
        else:
            sim.reset(init)
        tr = sim.run(cmds, te - ts + record_dt, record_dt=record_dt)
        tr.t = tr.t + ts
        if i + 1 < len(starts):
            k = np.searchsorted(tr.t, te - 1e-9)
            tr = Trajectory(tr.t[:k], tr.x[:k], tr.a[:k], tr.out[:k], tr.rotor_cmd[:k], tr.psi_cmd[:k], tr.meta)
        parts.append(tr)
        if tr.meta.get("diverged"):
            break
    if len(parts) == 1:
        return parts[0]
    return Trajectory(
        np.concatenate([p.t for p in parts]),
        np.concatenate([p.x for p in parts]),
        np.concatenate([p.a for p in parts]),
        np.concatenate([p.out for p in parts]),
        np.concatenate([p.rotor_cmd for p in parts]),
        np.concatenate([p.psi_cmd for p in parts]),
        dict(parts[-1].meta, segments=starts),
    )


# ---- output error -----------------------------------------------------------------------------
@dataclass
class OutputError:
    """Simulated minus measured motion of the trials: RMS position (mm) and attitude (deg), per channel and phase."""

    rms_position_mm: float
    rms_attitude_deg: float
    per_channel: dict[str, float]
    sq: dict[tuple[str, str], float]  # (phase, channel) -> summed squared error (mm^2 or deg^2 / 100 mm^2)
    vector: np.ndarray
    raw: dict[str, float] = field(default_factory=dict)  # unweighted RMS (when floors weight the error)

    @property
    def cost(self) -> float:
        """Combined error: position mm, attitude deg scaled 10 mm per deg."""
        return float(math.sqrt(self.rms_position_mm**2 + (10.0 * self.rms_attitude_deg) ** 2))


CHANNELS = ("x", "y", "z", "roll", "pitch", "yaw")


#: output-error samples whose predictability floor (the error the model itself makes from an
#: estimated start) is this large (mm; 1 deg = 10 mm) count half; see NoiseFloor
SIGMA_PREDICT_MM = 1.0


def _error_samples(tr: Trajectory, r: TrialResidual, grid_dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Simulated minus measured on the grid: times (s from the record start), errors (n,6: mm, 10 x deg), phases, samples missing (diverged)."""
    step = max(int(round(grid_dt / r.dt)), 1)
    idx = np.arange(0, len(r.t), step)
    tm = r.t[idx]
    ok = tm <= tr.t[-1] + 1e-9
    idx, tm_ok = idx[ok], tm[ok]
    sim_p = np.stack([np.interp(tm_ok, tr.t, tr.pos_I[:, j]) for j in range(3)], 1)
    sim_e = np.stack([np.interp(tm_ok, tr.t, tr.euler[:, j]) for j in range(3)], 1)
    ep = (sim_p - r.kin.pos_I[idx]) * 1e3
    de = sim_e - r.kin.euler[idx]
    ea = np.degrees((de + np.pi) % (2 * np.pi) - np.pi)
    if len(tm_ok) > 4:  # the error's bandwidth: marker noise out, model error (slow) kept; same kernel on both sides
        g = SMOOTH_ERROR_S / (step * r.dt)
        ep, ea = gaussian_filter1d(ep, g, axis=0, mode="nearest"), gaussian_filter1d(ea, g, axis=0, mode="nearest")
    miss = int(np.sum(~ok))
    ph = r.phase[idx]
    if miss:  # a diverged run is charged a large error on the missing part
        ep = np.concatenate([ep, np.full((miss, 3), 1e3)])
        ea = np.concatenate([ea, np.full((miss, 3), 90.0)])
        ph = np.concatenate([ph, np.full(miss, 2)])
    return tm - r.t[0], np.concatenate([ep, 10.0 * ea], axis=1), ph, miss


def output_error(
    sims: Sequence[Trajectory],
    rs: Sequence[TrialResidual],
    grid_dt: float = 0.01,
    floors: Sequence[NoiseFloor | None] | None = None,
) -> OutputError:
    """Compare simulated and measured motion on a grid_dt grid (position mm, attitude deg).

    With ``floors`` every sample and channel is weighted by 1/sqrt(1 + f^2/SIGMA_PREDICT_MM^2),
    f its predictability floor: the part of the motion that the model cannot predict even
    when it is right (a bounce that amplifies the uncertainty of the start) counts less.
    The raw RMS errors are kept in ``raw``.
    """
    vecs, sq = [], {}
    pos_sum = att_sum = raw_p = raw_a = 0.0
    n_tot = 0
    ch_sum = np.zeros(6)
    for i, (tr, r) in enumerate(zip(sims, rs)):
        tm, e, ph, miss = _error_samples(tr, r, grid_dt)
        raw_p += float(np.sum(e[:, :3] ** 2))
        raw_a += float(np.sum((e[:, 3:] / 10.0) ** 2))
        fl = floors[i] if floors is not None else None
        if fl is not None and fl.err_ms is not None:
            f2 = np.stack([np.interp(tm, fl.err_t, fl.err_ms[:, j]) for j in range(6)], axis=1)
            e = e / np.sqrt(1.0 + f2 / SIGMA_PREDICT_MM**2)
        vecs.append(e.ravel())
        pos_sum += float(np.sum(e[:, :3] ** 2))
        att_sum += float(np.sum((e[:, 3:] / 10.0) ** 2))
        ch_sum += np.sum(e**2, axis=0)
        n_tot += len(e)
        for pi, pname in enumerate(PHASES):
            m = ph == pi
            for ci, c in enumerate(CHANNELS):
                sq[(pname, c)] = sq.get((pname, c), 0.0) + float(np.sum(e[m, ci] ** 2))
    n_tot = max(n_tot, 1)
    per = {c: float(math.sqrt(ch_sum[i] / n_tot)) / (10.0 if i >= 3 else 1.0) for i, c in enumerate(CHANNELS)}
    oe = OutputError(math.sqrt(pos_sum / n_tot), math.sqrt(att_sum / n_tot), per, sq, np.concatenate(vecs))
    oe.raw = {"rms_position_mm": math.sqrt(raw_p / n_tot), "rms_attitude_deg": math.sqrt(raw_a / n_tot)}
    return oe


# ---- noise floors from a replica --------------------------------------------------------------
@dataclass
class NoiseFloor:
    """What the pipeline gives when the model is right, from replicas of a trial simulated by the model itself.

    A replica is the model run through the trial's commands from the trial's estimated start,
    seen by the same markers with the trial's own noise level and occlusion rate. Its residual
    loads are pure artifacts (pose noise through the differentiation and the contact springs):
    ``load_ms[phase, axis]`` is their weighted mean square per sample. Its output error, when
    simulated from the start estimated from its own markers, is the predictability floor:
    ``err_ms`` (n,6; mm^2, (10 x deg)^2) at times ``err_t`` (s from the record start), the
    largest over the replicas, smoothed over 50 ms.
    """

    load_ms: np.ndarray
    err_t: np.ndarray | None = None
    err_ms: np.ndarray | None = None


def noise_floor(
    model: Model,
    trial: Any,
    pose: MarkerPose,
    seeds: Sequence[int] = (101, 202),
    grid_dt: float = 0.01,
    diff: Differentiator | None = None,
) -> NoiseFloor:
    """Replicas of the trial from the model (see NoiseFloor); one seed if the trial starts resting (its start is then exact)."""
    from rotochute_sim.cli.simulate import simulate_trial

    init = start_of(model, pose, trial)
    cmds = commands_of(trial, float(pose.t[0]), radio=False)  # as sent: simulate_trial passes them through the link
    dur = float(pose.t[-1] - pose.t[0])
    load = np.full((len(PHASES), 6), np.nan)
    err_t = err_ms = None
    for k, seed in enumerate(seeds):
        try:
            rep = simulate_trial(
                model,
                cmds,
                init=init,
                rate_hz=float(trial.frame_rate_hz),
                noise_m=pose.noise_m,
                occlusion=pose.occlusion,
                seed=seed,
                duration=dur,
                layout=trial.layout,
                name=f"{trial.name}-replica",
            )
        except UserError:
            break
        rp = marker_pose(rep)
        rr = model_along(model, rep, rp, keep_snapshots=False, diff=diff)
        if k == 0:
            w = weights(rr)
            e = (rr.residual * w) ** 2
            for pi in range(len(PHASES)):
                m = rr.phase == pi
                cnt = np.count_nonzero(w[m] > 0, axis=0)
                load[pi] = np.where(cnt > 0, e[m].sum(axis=0) / np.maximum(cnt, 1), np.nan)
        tm, ee, _, _ = _error_samples(simulate_as(model, rep, rp), rr, grid_dt)
        e2 = gaussian_filter1d(ee**2, 0.05 / grid_dt, axis=0, mode="nearest")
        if err_ms is None:
            err_t, err_ms = tm, e2
        else:
            n = min(len(err_t), len(tm))
            err_t, err_ms = err_t[:n], np.maximum(err_ms[:n], e2[:n])
    # a phase the replica did not visit: the largest floor of that axis
    top = np.nanmax(np.where(np.isnan(load), -np.inf, load), axis=0)
    top[~np.isfinite(top)] = 0.0
    load = np.where(np.isnan(load), top[None, :], load)
    return NoiseFloor(load, err_t, err_ms)


def noise_floors(model: Model, trials: Sequence[Any], poses: Sequence[MarkerPose]) -> list[NoiseFloor]:
    """noise_floor of every trial."""
    return [noise_floor(model, tr, p) for tr, p in zip(trials, poses)]


def block_power(
    rs: Sequence[TrialResidual], floors: Sequence[NoiseFloor] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Weighted residual power per (phase, axis) summed over the trials, and its noise floor (zeros without floors)."""
    E = np.zeros((len(PHASES), 6))
    F = np.zeros((len(PHASES), 6))
    for i, r in enumerate(rs):
        w = weights(r)
        e = (r.residual * w) ** 2
        for pi in range(len(PHASES)):
            m = r.phase == pi
            E[pi] += e[m].sum(axis=0)
            if floors is not None:
                F[pi] += floors[i].load_ms[pi] * np.count_nonzero(w[m] > 0, axis=0)
    return E, F


def simulate_all(
    model: Model, trials: Sequence[Any], poses: Sequence[MarkerPose], record_dt: float = 0.01
) -> list[Trajectory]:
    """Simulate every trial with the model."""
    return [simulate_as(model, tr, p, record_dt) for tr, p in zip(trials, poses)]


def progress(msg: str) -> None:
    """A progress line on stderr."""
    print(msg, file=sys.stderr, flush=True)
