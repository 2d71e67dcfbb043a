"""Residual loads: what the measured motion needs (Eqs. 4-5 on smoothed kinematics) minus what the model gives.

For every frame of a trial the pose of the marker body comes from the estimator
(rotochute_sim.sensing.estimator, the vectorized rigid fit of the visible body-fixed markers,
via the replay's :class:`~rotochute_sim.analysis.replay.Measured`), resampled to the frame rate,
smoothed and differentiated. The needed force is m a_I (inertial axes, Eq. 4 written in I)
and the needed moment I dw/dt + w x I w (body axes, Eq. 5). The model's loads are evaluated
at the measured state: the rotor-lag filter states (Eqs. 15-16) and the contact springs
(Eqs. 37-40) are integrated along the measured motion; the actuators (rotor speed, servo)
are the model's own, from its replay through the trial. The model's load series is smoothed by
the same kernel the needed loads carry, so the residual is the (smoothed) missing load.

Candidates are regressed on these residuals (``regress_*``): an effect's loads along its
parameters at the measured states, or a model parameter by finite differences. The output
error that ranks them (:func:`output_error`) is the replay's error (simulated - measured),
smoothed and weighted by the noise floors of replicas of the trials (:func:`noise_floor`).
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.ndimage import gaussian_filter1d

from rotochute_sim.analysis.channels import ATTITUDE, LOAD_AXES, POSITION, num, pool
from rotochute_sim.analysis.discovery import differentiate
from rotochute_sim.analysis.discovery.differentiate import Differentiator
from rotochute_sim.analysis.parallel import parallel_map
from rotochute_sim.analysis.phases import PHASE_CODES, PHASES
from rotochute_sim.analysis.replay import Measured, Replay, measure, replay, replay_cost, replay_trials
from rotochute_sim.errors import UserError
from rotochute_sim.model import dynamics as dyn
from rotochute_sim.model.along import loads_along, rotor_lag_along
from rotochute_sim.model.frames import T_IB as T_IB_of
from rotochute_sim.model.frames import euler_from_T_IB, euler_rates, omega_from_euler_rates, world_to_paper
from rotochute_sim.model.params import get_param, set_param
from rotochute_sim.model.simulator import Commands, Snapshot
from rotochute_sim.model.vehicle import Model
from rotochute_sim.trials.commands import commands_from_trial

__all__ = [
    "PHASES",
    "LOAD_AXES",
    "OUTPUT_CHANNELS",
    "ROTOR_CHANNEL",
    "n_output",
    "MM_PER_RPM",
    "CHANNEL_MM",
    "judge_rotor_speed",
    "rotor_judged",
    "rotor_speed_judged",
    "JUDGE_ROTOR_ENV",
    "DIVERGED_ROW",
    "diverged_vector",
    "DiagnoseError",
    "MarkerPose",
    "marker_pose",
    "Kinematics",
    "kinematics",
    "TrialResidual",
    "model_along",
    "prepare",
    "weights",
    "stack",
    "effect_loads",
    "regress_effect",
    "regress_params",
    "Regression",
    "OutputError",
    "output_error",
    "pooled_output_error",
    "trial_output_error",
    "NoiseFloor",
    "noise_floor",
    "noise_floors",
    "block_power",
    "get_param",
    "set_param",
    "progress",
]

D_REF = 0.254  # m: reference diameter (vehicle.ref_diameter, Table 1 D)
L_REF = 0.05  # m: moment arm that makes a moment comparable to a force (CG to rotor ~ 7 cm)
SMOOTH_LOAD_S = 0.020  # s: the residual's time scale near contacts and the record's edges (weights)
SMOOTH_ERROR_S = 0.020  # s: smoothing of the output error (simulated minus measured motion)
#: the rotor speed measured from the rotor markers (g4, g5), where a trial measures it
ROTOR_CHANNEL = "rotor_speed_rpm"
#: output-error channels of the ranking (analysis.channels keys: position mm; attitude deg, counted as 10 mm per
#: deg; rotor speed rpm, counted as MM_PER_RPM mm per rpm where the trial measures it, else 0 and not counted)
OUTPUT_CHANNELS = POSITION + ATTITUDE + (ROTOR_CHANNEL,)
#: a rotor speed error counts as the position error it makes: a steady 1 rpm error of a 2540 or 3200 rpm hop's
#: 1 s pulse moves the model's mass center by 0.33 and 0.44 mm RMS over the pulse (thrust ~ Omega^2; measured
#: with the shipped model, 20 rpm steps), so 0.3 mm per rpm
MM_PER_RPM = 0.3
#: environment variable that switches the rotor speed's judgement off ("0"); on by default since the model's motor
#: can follow a current-limited spin-up (rotor.motor_inv_accel, which calibrate frees): with the first-order motor
#: alone the calibrated lag was as large as a battery's sag, and the channel's error that no candidate could lower
#: diluted every other candidate's gain (docs/MEASUREMENTS.md "The rotor speed as evidence"). Read at each use
#: (worker processes inherit it).
JUDGE_ROTOR_ENV = "ROTOCHUTE_JUDGE_ROTOR_SPEED"


def judge_rotor_speed() -> bool:
    """Whether the output error judges the measured rotor speed: yes unless ROTOCHUTE_JUDGE_ROTOR_SPEED=0."""
    value = os.environ.get(JUDGE_ROTOR_ENV, "").strip().lower()
    if value in ("", "1", "true", "yes", "on"):
        return True
    if value in ("0", "false", "no", "off"):
        return False
    raise UserError(f"environment variable {JUDGE_ROTOR_ENV} must be 1 or 0 (on or off), got {value!r}")


def n_output() -> int:
    """Output-error channels per sample: the first n of OUTPUT_CHANNELS (7 with the rotor speed judged, else 6:
    the error vector is then exactly the pose's, as before the rotor speed existed)."""
    return len(OUTPUT_CHANNELS) if judge_rotor_speed() else len(OUTPUT_CHANNELS) - 1


#: mm the output error counts per unit of each channel (mm, deg, rpm)
CHANNEL_MM = np.array([1.0, 1.0, 1.0, 10.0, 10.0, 10.0, MM_PER_RPM])
#: a diverged trial (or a sample after the model stopped) is charged 1 m and 90 deg; its rotor speed nothing more
DIVERGED_ROW = np.array([1e3, 1e3, 1e3, 900.0, 900.0, 900.0, 0.0])


class DiagnoseError(UserError):
    """Trials cannot be diagnosed or fitted (too few markers, too short, a model that diverges)."""


# ---- pose of the marker body, from the estimator ---------------------------------------------
@dataclass
class MarkerPose:
    """Pose of the marker body frame per frame on a uniform time grid: F point (paper I, m), T_IB, valid mask."""

    t: np.ndarray
    pos_F_I: np.ndarray
    T: np.ndarray
    valid: np.ndarray
    noise_m: float = 0.0  # marker noise per axis, from the rigid-fit residuals, m
    occlusion: float = 0.0  # share of body-marker samples missing


def marker_pose(m: Measured) -> MarkerPose:
    """The estimator's marker-body pose of a measured trial resampled to the nominal frame rate (s, m, rad),
    with the marker noise (rigid-fit residual per axis) and the occlusion rate of the body-fixed markers."""
    trial = m.trial
    ok = np.asarray(m.valid, dtype=bool)
    if ok.sum() < 10:
        raise DiagnoseError(f"trial '{trial.name}': fewer than 10 frames with 3 or more body markers visible")
    layout = trial.layout
    idx = [layout.index(n) for n in layout.base_names]
    body = np.asarray(layout.base_F, dtype=float)  # (K,3) from F, body axes
    mk = world_to_paper(np.asarray(trial.markers, dtype=float)[m.k0 :, idx, :])  # (N,K,3) paper I
    r_F, T = m.r_F, m.T_IB
    vis = np.all(np.isfinite(mk), axis=2) & ok[:, None]
    pred = r_F[:, None, :] + np.einsum("nij,kj->nki", T, body)
    ss = float(np.nansum(np.where(vis[..., None], (mk - pred) ** 2, 0.0)[vis.sum(axis=1) > 3]))
    nvis = vis.sum(axis=1)
    dof = int(np.sum(np.where(nvis > 3, 3 * nvis - 6, 0)))
    t_raw = m.t[ok]
    rate = float(trial.frame_rate_hz)
    t = np.arange(t_raw[0], t_raw[-1] + 0.5 / rate, 1.0 / rate)
    eul = np.unwrap(euler_from_T_IB(T[ok]), axis=0)
    pos_u = np.stack([np.interp(t, t_raw, r_F[ok, j]) for j in range(3)], axis=1)
    eul_u = np.stack([np.interp(t, t_raw, eul[:, j]) for j in range(3)], axis=1)
    valid = np.interp(t, m.t, ok.astype(float)) > 0.5
    noise = math.sqrt(ss / dof) if dof > 0 else 0.0
    pose_only = trial.extra.get("pose_only")  # markers placed at a tracked pose are rigid: the import's estimate
    if isinstance(pose_only, dict) and "marker_noise_mm" in pose_only:
        noise = float(pose_only["marker_noise_mm"]) * 1e-3
    occl = float(np.mean(~np.all(np.isfinite(mk), axis=2)))
    return MarkerPose(t, pos_u, T_IB_of(eul_u), valid, noise, occl)


def commands_at(cmds: Commands, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Piecewise-constant commands (rad/s, rad) in force at times t (s); before the first: the first."""
    i = np.clip(np.searchsorted(cmds.time_s, np.asarray(t, float) + 1e-12, side="right") - 1, 0, len(cmds.time_s) - 1)
    return np.asarray(cmds.rotor, float)[i], np.asarray(cmds.psi, float)[i]


def actuators_along(r: Replay, t: np.ndarray) -> np.ndarray:
    """The model's own actuator states (N,4: rotor rad/s, phase rad, charge C, psi_IM rad) at times t (s), from its replay (held past its end)."""
    tr = r.trajectory
    return np.stack([np.interp(t, tr.t, tr.a[:, j]) for j in range(tr.a.shape[1])], axis=1)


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
    """Mass center from F (N,3), m, with the internal mass at psi (N,) rad (the model's cache, psi rounded to 1e-6 rad)."""
    uniq, inv = np.unique(np.round(np.asarray(psi, dtype=float), 6), return_inverse=True)
    return np.array([model.cg_F(p) for p in uniq])[inv]


def kinematics(pose: MarkerPose, model: Model, psi_im: np.ndarray, diff: Differentiator | None = None) -> Kinematics:
    """Mass-center kinematics for this model's mass center: light smoothing for the state, the differentiator's
    bandwidth (discovery.differentiate; Savitzky-Golay by default) for the needed loads."""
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
    act: np.ndarray  # (N,4) the model's actuator states
    cmd: np.ndarray  # (N,2) rotor (rad/s) and servo (rad) commands the vehicle acts on
    x: np.ndarray  # (N,14) measured rigid state + rotor-lag filters
    out: np.ndarray  # (N, N_OUT) model diagnostics at the measured state
    T: np.ndarray
    needed: np.ndarray  # (N,6) F inertial, M body
    model_loads: np.ndarray  # (N,6) smoothed like needed
    residual: np.ndarray  # (N,6)
    phase: np.ndarray  # (N,) codes into PHASES, by the model's contact force (see model_along)
    mass: np.ndarray
    static: np.ndarray  # (N,) bool: the model rests quasi-statically on the ground here
    impact: np.ndarray  # (N,) bool: the model's contact force exceeds twice the weight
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
    model: Model,
    m: Measured,
    run: Replay,
    pose: MarkerPose | None = None,
    keep_snapshots: bool = True,
    diff: Differentiator | None = None,
) -> TrialResidual:
    """The model's loads at every measured state of one trial (contact springs and rotor lag driven by the
    measured motion, actuators from the model's replay ``run``), the needed loads and their difference."""
    pose = pose if pose is not None else marker_pose(m)
    t = pose.t
    act = actuators_along(run, t)
    cmd = np.stack(commands_at(m.commands, t), axis=1)
    diff = diff or differentiate.DEFAULT
    kin = kinematics(pose, model, act[:, dyn.A_PSI], diff)
    n, dt_f = len(t), float(t[1] - t[0])
    prm, verts = model.prm, model.verts
    nx = model.n_states
    X = np.zeros((n, dyn.N_RIGID))
    X[:, 0:3], X[:, 3:6], X[:, 6:9], X[:, 9:12] = kin.pos_I, kin.euler, kin.vel_B, kin.omega_B
    # rotor-lag filters, Eqs. 15-16, driven by the measured attitude and its yaw rate (Eq. 2)
    g = 1.0 - math.exp(-dt_f / prm[dyn.TAU])
    psi_dot = np.zeros(n)
    if prm[dyn.LAG_INERTIAL] != 0.0:  # the yaw rate as the model's right-hand side takes it (0 where Eq. 2 is singular)
        regular = np.abs(np.cos(X[:, 4])) >= 1e-6
        psi_dot[regular] = euler_rates(X[regular, 3:6], X[regular, 9:12])[:, 2]
    lag = np.zeros((n, 2))
    rotor_lag_along(np.ascontiguousarray(X[:, 3:6]), psi_dot, g, dt_f, prm[dyn.TAU], prm[dyn.LAG_INERTIAL], lag)
    X[:, 12:14] = lag
    # a trial that starts on the ground starts with its springs loaded (the static split of each vertex's
    # depth, as the model's own start), not sinking in anew: no contact transient at the first samples
    x0 = np.zeros(nx)
    x0[: dyn.N_RIGID] = X[0]
    model._load_springs(x0, float(act[0, dyn.A_PSI]))
    nv = model.n_vertices
    outs = np.zeros((n, dyn.N_OUT))
    kept = n if keep_snapshots else 1
    das, vdepths, vfns = np.zeros((kept, dyn.N_AUX)), np.zeros((kept, nv)), np.zeros((kept, nv))
    vvels = np.zeros((kept, nv, 3))
    sub = max(int(round(dt_f / model.dt)), 1)  # the contact springs at the model's own step between frames
    act_c, cmd_c = np.ascontiguousarray(act, dtype=float), np.ascontiguousarray(cmd, dtype=float)
    loads_along(X, act_c, cmd_c, x0, dt_f, sub, prm, verts, model.rmax, keep_snapshots, outs, das, vdepths, vfns, vvels)
    snaps = (
        [(t[k], X[k], act_c[k], das[k], outs[k], float(cmd_c[k, 0]), vdepths[k], vfns[k], vvels[k]) for k in range(n)]
        if keep_snapshots
        else []
    )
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
    # the model's contact: quasi-static on the ground (the loads carry no information) or an impact (> 2 W)
    fc = np.linalg.norm(outs[:, dyn.O_FC : dyn.O_FC + 3], axis=1)
    in_contact = outs[:, dyn.O_NC] > 0
    wt = mass * model.params.get("environment.gravity")
    fc_s = gaussian_filter1d(fc, SMOOTH_LOAD_S / dt_f, mode="nearest")
    touching = in_contact | (fc_s > 0.2 * wt)
    impact = touching & (np.maximum(fc, fc_s) > 2.0 * wt)
    # phases (the one set of names), judged here by the model's contact force at the measured state, because the
    # residual's noise floor follows the contact force: quasi-static contact is 'resting', an impact 'contact'
    phase = np.where(
        touching,
        np.where(impact, PHASE_CODES["contact"], PHASE_CODES["resting"]),
        np.where(cmd[:, 0] > 0, PHASE_CODES["powered_flight"], PHASE_CODES["unpowered_flight"]),
    ).astype(int)
    return TrialResidual(
        m.trial,
        t,
        kin,
        act,
        cmd,
        X,
        outs,
        T,
        needed,
        model_loads,
        res,
        phase,
        mass,
        touching & ~impact,
        impact,
        snaps,
        diff,
    )


def prepare(
    measured: Sequence[Measured],
    model: Model,
    runs: Sequence[Replay] | None = None,
    keep_snapshots: bool = True,
    restart: str = "landings",
    poses: Sequence[MarkerPose] | None = None,
    diff: Differentiator | None = None,
) -> list[TrialResidual]:
    """Residual loads of every measured trial against the model (its replays ``runs`` give the actuators; made here if not given)."""
    runs = runs if runs is not None else replay_trials(model, measured, restart)
    poses = poses if poses is not None else [marker_pose(m) for m in measured]
    return [model_along(model, m, r, p, keep_snapshots, diff) for m, r, p in zip(measured, runs, poses)]


# ---- regression weights and shares -----------------------------------------------------------
def weights(r: TrialResidual) -> np.ndarray:
    """Per-sample, per-axis weights (1/N, 1/(N m)) making loads dimensionless (weight units) on observable samples;
    0 on quasi-static ground contact (by the model's contact force)."""
    wt = r.mass * 9.81
    w = np.concatenate([np.repeat(1.0 / wt[:, None], 3, 1), np.repeat(1.0 / (wt[:, None] * L_REF), 3, 1)], axis=1)
    obs = ~r.static & r.kin.valid
    # flight samples within the load smoothing of a contact carry the contact's artifacts
    near = gaussian_filter1d((r.static | r.impact).astype(float), 3 * SMOOTH_LOAD_S / r.dt, mode="nearest") > 1e-3
    obs &= ~(near & ~r.static & ~r.impact)
    # the edges of the record carry the smoothing's end effects
    edge = int(round(3 * SMOOTH_LOAD_S / r.dt))
    obs[:edge] = False
    obs[-edge:] = False
    # impacts: the noisiest loads (pose noise x contact stiffness); down-weight
    w = w * obs[:, None]
    w[r.impact] *= 0.3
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
    keys: Sequence[str],
    model: Model,
    rs: Sequence[TrialResidual],
    measured: Sequence[Measured],
    rel_step: float = 0.05,
    restart: str = "landings",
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
        rs2 = prepare(measured, m2, keep_snapshots=False, restart=restart)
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


# ---- output error -----------------------------------------------------------------------------
@dataclass
class OutputError:
    """Simulated minus measured motion of the trials: RMS position (mm), attitude (deg) and rotor speed (rpm, where
    measured), per channel and phase."""

    rms_position_mm: float
    rms_attitude_deg: float
    per_channel: dict[str, float]
    sq: dict[tuple[str, str], float]  # (phase, channel) -> summed squared error (mm^2 or deg^2 / 100 mm^2)
    vector: np.ndarray  # n_output() per sample (OUTPUT_CHANNELS, mm: CHANNEL_MM)
    raw: dict[str, float] = field(default_factory=dict)  # unweighted RMS (when floors weight the error)
    phase: np.ndarray | None = None  # (len(vector) // n_output(),) phase code of each sample (measured phases)
    mask: np.ndarray | None = None  # like vector: True where the element is a measurement (rotor speed: measured)
    rms_rotor_rpm: float | None = None  # weighted RMS of the rotor speed error where measured (None: not measured)
    #: unweighted summed squares of position (mm^2), attitude (deg^2) and rotor speed (rpm^2): what pools ``raw``
    raw_sums: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def cost(self) -> float:
        """Combined error: position mm, attitude deg scaled 10 mm per deg (rotor speed not included)."""
        return float(math.sqrt(self.rms_position_mm**2 + (10.0 * self.rms_attitude_deg) ** 2))

    def counted(self) -> np.ndarray:
        """``mask`` (all True where it is not set)."""
        return self.mask if self.mask is not None else np.ones(len(self.vector), bool)


#: output-error samples whose predictability floor (the error the model itself makes from an
#: estimated start) is this large (mm; 1 deg = 10 mm) count half; see NoiseFloor
SIGMA_PREDICT_MM = 1.0


def diverged_vector(n: int) -> np.ndarray:
    """The output error of a trial the model cannot run (n elements): 1 m on every pose element, 0 on its rotor
    speed."""
    v = np.full(n, 1e3)
    k = n_output()
    if k > 6:
        v.reshape(-1, k)[:, 6:] = 0.0
    return v


def rotor_speed_judged(absent: Iterable[str], measured: np.ndarray | None) -> bool:
    """Whether a trial's rotor speed is judged: switched on (judge_rotor_speed), not declared absent (trial.yaml
    ``channels_absent``), some sample of its measured series (rpm, NaN where not measured) finite."""
    if not judge_rotor_speed() or {str(c) for c in absent} & {"rotor_speed", ROTOR_CHANNEL}:
        return False
    return measured is not None and bool(np.any(np.isfinite(measured)))


def rotor_judged(r: Replay) -> bool:
    """Whether the rotor speed of the replay's trial is judged (rotor_speed_judged)."""
    return rotor_speed_judged(r.channels_absent, r.measured.get(ROTOR_CHANNEL))


def _error_samples(r: Replay, grid_dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The replay's error on a grid_dt grid: times (s from its start), errors (n, n_output(): mm, 10 x deg,
    MM_PER_RPM x rpm) smoothed over SMOOTH_ERROR_S (where the model did not run, diverged, charged DIVERGED_ROW),
    phases, and where the rotor speed is measured (n,) (its error 0 elsewhere)."""
    t = r.t
    step = max(int(round(grid_dt / float(np.median(np.diff(t))))), 1) if len(t) > 1 else 1
    nc = n_output()
    E = r.error_matrix() if nc == 6 else np.concatenate([r.error_matrix(), np.zeros((len(t), 1))], axis=1)
    ok = r.valid
    for j in range(6):  # frames without a measured pose: interpolated from their neighbours
        if ok.any():
            E[:, j] = np.where(ok, E[:, j], np.interp(t, t[ok], E[ok, j]))
    rot = np.zeros(len(t), bool)
    if rotor_judged(r):
        er = r.error(ROTOR_CHANNEL)
        rot = np.isfinite(er)
        if rot.any():  # smoothed across its gaps like the pose; counted only where measured
            E[:, 6] = np.where(rot, er, np.interp(t, t[rot], er[rot]))
    idx = np.arange(0, len(t), step)
    e, alive, rot = E[idx], r.alive[idx], rot[idx]
    e = np.where(alive[:, None] & np.isfinite(e), e, 0.0)
    e *= CHANNEL_MM[:nc]
    if len(idx) > 4:  # the error's bandwidth: marker noise out, model error (slow) kept
        e = gaussian_filter1d(e, SMOOTH_ERROR_S / (step * float(np.median(np.diff(t)))), axis=0, mode="nearest")
    e[~alive] = DIVERGED_ROW[:nc]
    if nc > 6:
        e[~rot, 6] = 0.0
    return t[idx] - t[0], e, r.phase[idx], rot


def output_error(
    runs: Sequence[Replay], grid_dt: float = 0.01, floors: Sequence[NoiseFloor | None] | None = None
) -> OutputError:
    """The replays' output error on a grid_dt grid (position mm, attitude deg, rotor speed rpm where measured),
    smoothed, for ranking and fitting.

    With ``floors`` every sample and channel is weighted by 1/sqrt(1 + f^2/SIGMA_PREDICT_MM^2),
    f its predictability floor: the part of the motion that the model cannot predict even
    when it is right (a bounce that amplifies the uncertainty of the start) counts less.
    The raw RMS errors are kept in ``raw``.
    """
    return pooled_output_error(
        [trial_output_error(r, grid_dt, floors[i] if floors is not None else None) for i, r in enumerate(runs)]
    )


def trial_output_error(run: Replay, grid_dt: float = 0.01, floor: NoiseFloor | None = None) -> OutputError:
    """One replay's output error (output_error of one trial), weighted by its noise floor if given."""
    nc = n_output()
    tm, e, ph, rot = _error_samples(run, grid_dt)
    raw = np.array([np.sum(e[:, :3] ** 2), np.sum((e[:, 3:6] / 10.0) ** 2), np.sum((e[:, 6:] / MM_PER_RPM) ** 2)])
    if floor is not None and floor.err_ms is not None:
        nf = min(floor.err_ms.shape[1], nc)  # a floor of position and attitude only weighs those
        f2 = np.zeros_like(e)
        f2[:, :nf] = np.stack([np.interp(tm, floor.err_t, floor.err_ms[:, j]) for j in range(nf)], axis=1)
        e = e / np.sqrt(1.0 + f2 / SIGMA_PREDICT_MM**2)
    m = np.ones_like(e, dtype=bool)
    m[:, 6:] = rot[:, None]
    return pooled_output_error([OutputError(0.0, 0.0, {}, {}, e.ravel(), phase=ph, mask=m.ravel(), raw_sums=raw)])


def pooled_output_error(parts: Sequence[OutputError]) -> OutputError:
    """Several trials' output errors (trial_output_error) as one: their samples one after the other, every RMS over
    all of them (each trial's sums added in turn)."""
    nc = n_output()
    sq: dict[tuple[str, str], float] = {}
    pos_sum = att_sum = rot_sum = 0.0
    raw = np.zeros(3)
    n_tot = n_rot = 0
    ch_sum = np.zeros(nc)
    for oe in parts:
        e = oe.vector.reshape(-1, nc)
        ph, rot = oe.phase, oe.counted().reshape(-1, nc)[:, 6] if nc > 6 else np.zeros(len(e), bool)
        raw += oe.raw_sums
        pos_sum += float(np.sum(e[:, :3] ** 2))
        att_sum += float(np.sum((e[:, 3:6] / 10.0) ** 2))
        rot_sum += float(np.sum((e[:, 6:] / MM_PER_RPM) ** 2))
        ch_sum += np.sum(e**2, axis=0)
        n_tot += len(e)
        n_rot += int(np.count_nonzero(rot))
        for pi, pname in enumerate(PHASES):
            sel = ph == pi
            for ci, c in enumerate(OUTPUT_CHANNELS[:nc]):
                if ci == 6 and not np.any(rot[sel]):
                    continue
                sq[(pname, c)] = sq.get((pname, c), 0.0) + float(np.sum(e[sel, ci] ** 2))
    n_tot = max(n_tot, 1)
    per = {c: float(math.sqrt(ch_sum[i] / n_tot)) / CHANNEL_MM[i] for i, c in enumerate(OUTPUT_CHANNELS[:6])}
    if n_rot:
        per[ROTOR_CHANNEL] = float(math.sqrt(ch_sum[6] / n_rot)) / MM_PER_RPM
    vec = np.concatenate([oe.vector for oe in parts]) if parts else np.zeros(0)
    out = OutputError(math.sqrt(pos_sum / n_tot), math.sqrt(att_sum / n_tot), per, sq, vec, raw_sums=raw)
    out.raw = {"rms_position_mm": math.sqrt(raw[0] / n_tot), "rms_attitude_deg": math.sqrt(raw[1] / n_tot)}
    if n_rot:
        out.raw["rms_rotor_rpm"] = math.sqrt(raw[2] / n_rot)
        out.rms_rotor_rpm = math.sqrt(rot_sum / n_rot)
    out.phase = np.concatenate([oe.phase for oe in parts]) if parts else np.zeros(0, int)
    out.mask = np.concatenate([oe.counted() for oe in parts]) if parts else np.zeros(0, bool)
    return out


def judged_summary(oe: OutputError, summary: dict[str, Any], runs: Sequence[Replay] = ()) -> dict[str, Any]:
    """The replays' error summary (replay.error_summary: RMS position mm, attitude deg) plus the noise-floor
    weighted error; where the trials measure the rotor speed, its RMS (rpm, the replays ``runs`` pooled) and weighted."""
    d = dict(summary)
    d["weighted_position_mm"] = round(oe.rms_position_mm, 3)
    d["weighted_attitude_deg"] = round(oe.rms_attitude_deg, 3)
    if oe.rms_rotor_rpm is not None:
        rot = [r.errors[ROTOR_CHANNEL]["all"] for r in runs if ROTOR_CHANNEL in r.errors]
        if rot:
            d["rms_rotor_rpm"] = num(pool(rot).rms)
        d["weighted_rotor_rpm"] = round(oe.rms_rotor_rpm, 3)
    return d


@dataclass
class NoiseFloor:
    """What the pipeline gives when the model is right, from replicas of a trial simulated by the model itself.

    A replica is the model run through the trial's commands from the trial's estimated start,
    seen by the same markers with the trial's own noise level and occlusion rate. Its residual
    loads are pure artifacts (pose noise through the differentiation and the contact springs):
    ``load_ms[phase, axis]`` is their weighted mean square per sample. Its output error, when
    simulated from the start estimated from its own markers, is the predictability floor:
    ``err_ms`` (n, n_output(); mm^2, (10 x deg)^2, (MM_PER_RPM x rpm)^2; rotor 0 where the trial does not
    measure it) at times ``err_t`` (s from the record start), the
    largest over the replicas, smoothed over 50 ms.
    """

    load_ms: np.ndarray
    err_t: np.ndarray | None = None
    err_ms: np.ndarray | None = None

    def window(self, t0: float, t1: float) -> NoiseFloor:
        """The floor over the record's times t0..t1 (s from its start) as the floor of a record starting at t0: the
        predictability floor cut and re-based, the residual loads' floor per block as it is."""
        if self.err_t is None or self.err_ms is None:
            return NoiseFloor(self.load_ms)
        sel = (self.err_t >= t0 - 1e-9) & (self.err_t <= t1 + 1e-9)
        return NoiseFloor(self.load_ms, self.err_t[sel] - t0, self.err_ms[sel])


def commands_as_sent(trial: Any, t0: float = 0.0) -> Commands:
    """The trial's commands as sent (rad/s, rad; not through the radio link) on a clock that starts at trial time t0."""
    c = commands_from_trial(trial, radio=False)
    t = np.asarray(c.time_s, float) - t0
    keep = np.r_[t[1:] > 0, True]  # the command in force at t0 and those after
    return Commands(np.maximum(t[keep], 0.0), np.asarray(c.rotor, float)[keep], np.asarray(c.psi, float)[keep])


#: the replicas' seeds (their marker noise and occlusions)
FLOOR_SEEDS = (101, 202)


def noise_floor(
    model: Model,
    m: Measured,
    run: Replay,
    pose: MarkerPose,
    seeds: Sequence[int] = FLOOR_SEEDS,
    grid_dt: float = 0.01,
    diff: Differentiator | None = None,
) -> NoiseFloor:
    """Replicas of a measured trial from the model (see NoiseFloor), started as its replay ``run`` starts, replayed under the same restart policy."""
    parts = [_replica(model, m, run, pose, seed, k == 0, grid_dt, diff) for k, seed in enumerate(seeds)]
    return _floor_of(parts)


#: one replica judged: its residual loads' mean square per (phase, axis) (the first replica only, else None),
#: the times and smoothed output-error squares of its replay; None where the model could not simulate it
_Replica = tuple[np.ndarray | None, np.ndarray, np.ndarray] | None


def _replica(
    model: Model,
    m: Measured,
    run: Replay,
    pose: MarkerPose,
    seed: int,
    first: bool,
    grid_dt: float,
    diff: Differentiator | None,
) -> _Replica:
    """One replica of a measured trial (seed: its marker noise and occlusions), simulated, measured and replayed;
    with ``first`` its residual loads too (NoiseFloor.load_ms comes from the first replica)."""
    from rotochute_sim.trials.synthetic import simulate_trial

    start = run.start
    init = None if start.mode == "settled" else start.init
    cmds = commands_as_sent(m.trial, float(m.t[0]))  # simulate_trial passes them through the link
    try:
        rep = simulate_trial(
            model,
            cmds,
            init=init,
            rate_hz=float(m.trial.frame_rate_hz),
            noise_m=pose.noise_m,
            occlusion=pose.occlusion,
            seed=seed,
            duration=float(m.t[-1] - m.t[0]),
            layout=m.trial.layout,
            name=f"{m.trial.name}-replica",
        )
    except UserError:
        return None
    rm = measure(rep, model)
    rr_run = replay(model, rm, run.restart)
    load = None
    if first:
        load = np.full((len(PHASES), 6), np.nan)
        rr = model_along(model, rm, rr_run, keep_snapshots=False, diff=diff)
        w = weights(rr)
        e = (rr.residual * w) ** 2
        for pi in range(len(PHASES)):
            sel = rr.phase == pi
            cnt = np.count_nonzero(w[sel] > 0, axis=0)
            load[pi] = np.where(cnt > 0, e[sel].sum(axis=0) / np.maximum(cnt, 1), np.nan)
    tm, ee, _, _ = _error_samples(rr_run, grid_dt)
    e2 = gaussian_filter1d(ee**2, 0.05 / grid_dt, axis=0, mode="nearest")
    if not rotor_judged(run):  # the trial does not measure its rotor speed: no floor of it counts
        e2[:, 6:] = 0.0
    return load, tm, e2


def _floor_of(parts: Sequence[_Replica]) -> NoiseFloor:
    """A trial's NoiseFloor from its replicas in seed order, up to the first the model could not simulate: the
    first one's loads, the largest smoothed error of them all."""
    load = np.full((len(PHASES), 6), np.nan)
    err_t = err_ms = None
    for k, part in enumerate(parts):
        if part is None:
            break
        ld, tm, e2 = part
        if k == 0:
            load = ld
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


def noise_floors(
    model: Model,
    measured: Sequence[Measured],
    runs: Sequence[Replay],
    poses: Sequence[MarkerPose] | None = None,
    diff: Differentiator | None = None,
) -> list[NoiseFloor]:
    """noise_floor of every measured trial, one job per replica (trial and seed) over the cores (parallel_map)."""
    poses = poses if poses is not None else [marker_pose(m) for m in measured]
    jobs = [
        (model, m, r, p, seed, k == 0, diff)
        for m, r, p in zip(measured, runs, poses)
        for k, seed in enumerate(FLOOR_SEEDS)
    ]
    # the longest trials first, the first replica of each (it also takes the residual loads) before the second
    parts = parallel_map(_replica_job, jobs, cost=lambda j: replay_cost(j[1]) * (1.5 if j[5] else 1.0))
    n = len(FLOOR_SEEDS)
    return [_floor_of(parts[i * n : (i + 1) * n]) for i in range(len(measured))]


def _replica_job(job: tuple[Model, Measured, Replay, MarkerPose, int, bool, Differentiator | None]) -> _Replica:
    """_replica of one (trial, seed), for parallel_map."""
    model, m, run, pose, seed, first, diff = job
    return _replica(model, m, run, pose, seed, first, 0.01, diff)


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


def progress(msg: str) -> None:
    """A progress line on stderr."""
    print(msg, file=sys.stderr, flush=True)
