"""`rotochute compare`: the model against measured trials, per channel and per flight phase.

    rotochute compare TRIAL ... [--effect E ...] [--set K=V ...] [--params overlay.yaml]
                      [--report DIR] [--json]

For each trial (a directory or a rosbag2 recording):

1. **Measured states**: :func:`rotochute_sim.sensing.estimator.estimate_trial` rebuilds the mass-center
   position, Euler angles, body velocities, body rates and rotor speed from the markers
   (mass center from the *model's* mass properties at the commanded internal-mass angle).
2. **Start** (:func:`initial_state`): the model starts from the measured state at the first
   valid sample ``t0``.  If the vehicle is then at rest on the ground (phase ``resting`` for
   most of the first REST_START_S) the model is *settled* on its cushion instead of dropped in at
   the measured pose: upright, at the measured x, y and yaw, for integrator.settle_time,
   so that its springs are loaded as at rest; its roll and pitch are then the model's own
   rest attitude (the measured ones differ by noise and model error only, and dropping a
   vehicle 1 mm into its springs would start it bouncing).  Otherwise (a drop, a trial
   starting in flight) it starts exactly at the estimate at ``t0``: position, Euler
   angles, body velocities, body rates and rotor speed.
3. **Run**: the trial's radio commands (shifted by t0) drive the model to the last frame;
   it is recorded at the frame period (or every step) and interpolated to the frame times.
   A trial with several hops is cut into one run per hop (:func:`segment_starts`): each
   later hop is simulated from its own measured start at rest, so one landing's scatter
   does not swamp the comparison of the next hop (``--no-restart`` for one run).
4. **Phases** (:func:`phase_labels`) are judged from the *measured* motion and the commands,
   and the same labels are used for the simulated series:
   ``contact`` when the lowest hull vertex (the model's hull at the measured pose) is within
   CONTACT_MARGIN_M of the ground; in contact and slow (|v| < REST_SPEED_M_S and
   |omega| < REST_RATE_DEG_S) is ``resting``, else ``contact`` (ground contact / impact);
   airborne with the rotor commanded (> 0) is ``powered_flight``, airborne with the motor
   off ``unpowered_flight``.  Runs shorter than MIN_PHASE_S join the phase before them.
5. **Errors** simulated - measured per channel (:data:`CHANNELS`, paper units: mm, deg, m/s,
   deg/s, rpm; yaw wrapped to +-180 deg), per phase and overall: RMS, peak |error|, mean,
   sample count.  ``overall.rms_position_mm`` is the RMS length of the 3-D position error
   vector (x, y, altitude), ``overall.rms_attitude_deg`` the RMS over the three Euler-angle
   errors pooled (roll, pitch, yaw samples together).

Data structures (for diagnose/fit): :class:`Comparison` holds :class:`TrialComparison` s
(time, measured and simulated series by channel, phase codes, validity masks, the start
used) and pooled :class:`ErrorStats` by channel and phase; :meth:`Comparison.to_json` is
what ``--json`` prints.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from rotochute_sim.errors import UserError
from rotochute_sim.model import dynamics as dyn
from rotochute_sim.model.frames import T_IB as T_IB_of
from rotochute_sim.model.frames import omega_from_euler_rates, paper_to_world
from rotochute_sim.model.massprops import compose
from rotochute_sim.model.simulator import Commands, Simulator, Trajectory
from rotochute_sim.model.vehicle import InitialCondition, Model, build_model
from rotochute_sim.trials.commands import commands_from_trial
from rotochute_sim.trials.format import Trial
from rotochute_sim.trials.load import load_trial

__all__ = [
    "CHANNELS",
    "PHASES",
    "PHASE_CODES",
    "ChannelInfo",
    "ErrorStats",
    "TrialComparison",
    "Comparison",
    "Start",
    "compare_trials",
    "compare_trial",
    "phase_labels",
    "lowest_point_altitude",
    "measured_series",
    "initial_state",
    "simulate_from",
    "configure_parser",
    "run",
    "FIT_WINDOW_S",
    "CONTACT_MARGIN_M",
    "REST_SPEED_M_S",
    "REST_RATE_DEG_S",
    "MIN_PHASE_S",
    "REST_START_S",
    "SEGMENT_REST_S",
    "SEGMENT_LEAD_S",
    "segment_starts",
]

# ---- phase judgement thresholds (documented in the module docstring) ---------------------------
#: lowest hull point below this altitude = in ground contact, m (cushion rest penetration ~1 mm,
#: pose noise at 0.5 mm marker noise ~ 1 mm at the cushion rim)
CONTACT_MARGIN_M = 0.005
#: in contact and slower than this = resting, m/s (estimated-velocity noise ~0.01 m/s at 0.5 mm)
REST_SPEED_M_S = 0.05
#: ... and turning slower than this, deg/s (estimated-rate noise ~10 deg/s at 0.5 mm)
REST_RATE_DEG_S = 30.0
#: phase runs shorter than this (3 frames at 500 Hz) join the phase before them, s (an impact lasts ~10-20 ms)
MIN_PHASE_S = 0.006
#: a trial whose first REST_START_S are mostly (>= 60 %) 'resting' starts the model settled on the ground, s
REST_START_S = 0.05
#: a hop after at least this long at rest is simulated from its own measured start, s (segment_starts)
SEGMENT_REST_S = 0.3
#: ... starting this long before the rotor is commanded, s
SEGMENT_LEAD_S = 0.1
#: a start not at rest takes its state from a quadratic fit of the measured pose over this long, s
FIT_WINDOW_S = 0.1


@dataclass(frozen=True)
class ChannelInfo:
    """One compared quantity: key, label, unit (paper units), group."""

    key: str
    label: str
    unit: str
    group: str


#: compared channels, in report order; x is range, y cross range (paper frame), altitude up
CHANNELS: tuple[ChannelInfo, ...] = (
    ChannelInfo("x_mm", "range x", "mm", "position"),
    ChannelInfo("y_mm", "cross range y", "mm", "position"),
    ChannelInfo("altitude_mm", "altitude", "mm", "position"),
    ChannelInfo("roll_deg", "roll", "deg", "attitude"),
    ChannelInfo("pitch_deg", "pitch", "deg", "attitude"),
    ChannelInfo("yaw_deg", "yaw", "deg", "attitude"),
    ChannelInfo("u_m_s", "body velocity u", "m/s", "velocity"),
    ChannelInfo("v_m_s", "body velocity v", "m/s", "velocity"),
    ChannelInfo("w_m_s", "body velocity w", "m/s", "velocity"),
    ChannelInfo("p_deg_s", "roll rate p", "deg/s", "rate"),
    ChannelInfo("q_deg_s", "pitch rate q", "deg/s", "rate"),
    ChannelInfo("r_deg_s", "yaw rate r", "deg/s", "rate"),
    ChannelInfo("rotor_speed_rpm", "rotor speed", "rpm", "rotor"),
)
CHANNEL = {c.key: c for c in CHANNELS}
#: phase names by code (phase_labels returns the codes)
PHASES: tuple[str, ...] = ("resting", "contact", "powered_flight", "unpowered_flight")
PHASE_CODES = {p: i for i, p in enumerate(PHASES)}
PHASE_TEXT = {
    "resting": "resting",
    "contact": "ground contact / impact",
    "powered_flight": "powered flight",
    "unpowered_flight": "unpowered flight",
}
_POS = ("x_mm", "y_mm", "altitude_mm")
_ATT = ("roll_deg", "pitch_deg", "yaw_deg")


class CompareError(UserError):
    """A trial cannot be compared (no valid samples, nothing to run)."""


# ---- error statistics ------------------------------------------------------------------------
@dataclass
class ErrorStats:
    """Error (simulated - measured) statistics of one channel over some samples, in the channel's unit."""

    n: int = 0
    sum: float = 0.0
    sum_sq: float = 0.0
    peak: float = 0.0  # largest |error|
    peak_time_s: float = math.nan
    peak_trial: str = ""

    @classmethod
    def of(cls, err: np.ndarray, t: np.ndarray, trial: str = "") -> ErrorStats:
        """Statistics of the finite entries of err (channel unit) at times t (s)."""
        ok = np.isfinite(err)
        e, tt = err[ok], t[ok]
        if e.size == 0:
            return cls()
        k = int(np.argmax(np.abs(e)))
        return cls(int(e.size), float(e.sum()), float(np.dot(e, e)), float(abs(e[k])), float(tt[k]), trial)

    def merged(self, other: ErrorStats) -> ErrorStats:
        """Pooled statistics of both sample sets."""
        big = self if self.peak >= other.peak else other
        return ErrorStats(
            self.n + other.n,
            self.sum + other.sum,
            self.sum_sq + other.sum_sq,
            big.peak,
            big.peak_time_s,
            big.peak_trial,
        )

    @property
    def rms(self) -> float:
        """Root mean square error (NaN without samples)."""
        return math.sqrt(self.sum_sq / self.n) if self.n else math.nan

    @property
    def mean(self) -> float:
        """Mean error, i.e. bias (NaN without samples)."""
        return self.sum / self.n if self.n else math.nan

    def to_json(self) -> dict:
        """{"n", "rms", "peak", "mean", "peak_time_s"} (+ "peak_trial" when pooled), NaN as null."""
        d = {
            "n": self.n,
            "rms": _num(self.rms),
            "peak": _num(self.peak if self.n else math.nan),
            "mean": _num(self.mean),
            "peak_time_s": _num(self.peak_time_s),
        }
        if self.peak_trial:
            d["peak_trial"] = self.peak_trial
        return d


def _num(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else round(float(x), 6)


def _pool(stats: Iterable[ErrorStats]) -> ErrorStats:
    out = ErrorStats()
    for s in stats:
        out = out.merged(s)
    return out


# ---- per trial -------------------------------------------------------------------------------
@dataclass
class Start:
    """How the model was started: mode 'settled' or 'measured', the trial time t0 (s) and the initial condition (SI)."""

    mode: str
    t0: float
    init: InitialCondition

    def to_json(self) -> dict:
        """Start in the CLI's units (m, deg, m/s world, deg/s, rpm)."""
        ic = self.init
        d = {
            "mode": self.mode,
            "t0_s": round(self.t0, 6),
            "altitude_m": round(ic.altitude, 6),
            "x_m": round(ic.x, 6),
            "y_m": round(ic.y, 6),
        }
        for k in ("roll", "pitch", "yaw", "p", "q", "r"):
            d[f"{k}_deg" if k in ("roll", "pitch", "yaw") else f"{k}_deg_s"] = round(math.degrees(getattr(ic, k)), 4)
        for k in ("vx", "vy", "vz"):
            d[f"{k}_m_s"] = round(getattr(ic, k), 6)
        d["rotor_speed_rpm"] = round(ic.rotor_speed * 30.0 / math.pi, 3)
        return d


@dataclass
class TrialComparison:
    """Model vs one trial on the trial's frame times from t0: series by channel key (CHANNELS units), phases, errors."""

    name: str
    source: str
    t: np.ndarray  # (N,) s, trial time stamps (frames from the first valid one)
    measured: dict[str, np.ndarray]  # channel -> (N,), NaN where not measured
    simulated: dict[str, np.ndarray]  # channel -> (N,), NaN after a divergence
    phase: np.ndarray  # (N,) int codes into PHASES
    valid: np.ndarray  # (N,) bool: pose measured (estimator) and model alive
    rotor_cmd_rpm: np.ndarray  # (N,) commanded rotor speed in force, rpm
    start: Start
    errors: dict[str, dict[str, ErrorStats]]  # channel -> {"all" | phase name -> ErrorStats}
    position_error: dict[str, ErrorStats]  # {"all" | phase -> stats of the 3-D position error length, mm}
    attitude_error: dict[str, ErrorStats]  # {"all" | phase -> pooled Euler-angle errors, deg}
    diverged: str | None = None
    truth: dict[str, np.ndarray] | None = None  # channel -> (N,) from truth.csv (simulated trials), where known
    truth_errors: dict[str, dict[str, float]] = field(default_factory=dict)  # "measured"/"simulated" -> rms numbers
    starts: list = field(default_factory=list)  # every Start of the model: the first, then one per later hop

    def error(self, channel: str) -> np.ndarray:
        """Simulated - measured of one channel, (N,), channel unit (yaw wrapped), NaN where invalid."""
        e = self.simulated[channel] - self.measured[channel]
        if channel in ("roll_deg", "pitch_deg", "yaw_deg"):
            e = (e + 180.0) % 360.0 - 180.0
        return np.where(self.valid, e, np.nan)

    def phase_durations(self) -> dict[str, float]:
        """Time spent in each phase, s (frame intervals attributed to the earlier frame)."""
        dt = np.diff(self.t, append=self.t[-1] + (np.median(np.diff(self.t)) if len(self.t) > 1 else 0.0))
        return {p: float(dt[self.phase == i].sum()) for i, p in enumerate(PHASES)}

    def to_json(self) -> dict:
        """Summary of this trial (no series)."""
        d = {
            "name": self.name,
            "source": self.source,
            "duration_s": round(float(self.t[-1] - self.t[0]), 6),
            "start": self.start.to_json(),
            "restarts_s": [round(st.t0, 4) for st in self.starts[1:]],
            "diverged": self.diverged,
            "rms_position_mm": _num(self.position_error["all"].rms),
            "rms_attitude_deg": _num(self.attitude_error["all"].rms),
            "phase_durations_s": {k: round(v, 4) for k, v in self.phase_durations().items()},
            "channels": {
                k: {"rms": _num(v["all"].rms), "peak": _num(v["all"].peak if v["all"].n else math.nan)}
                for k, v in self.errors.items()
            },
        }
        if self.truth_errors:
            d["truth"] = self.truth_errors
        return d


def _stats_by_phase(err: np.ndarray, t: np.ndarray, phase: np.ndarray, trial: str) -> dict[str, ErrorStats]:
    out = {"all": ErrorStats.of(err, t, trial)}
    for i, p in enumerate(PHASES):
        m = phase == i
        out[p] = ErrorStats.of(err[m], t[m], trial)
    return out


def lowest_point_altitude(
    model: Model, pos_I: np.ndarray, euler: np.ndarray, psi_im: np.ndarray | float, d_im: float | None = None
) -> np.ndarray:
    """Altitude (m) of the lowest hull vertex of the model's hull at poses (N,3) paper m, (N,3) rad, with the internal mass at psi_im (rad)."""
    n = len(pos_I)
    d = float(model.prm[dyn.D_IM]) if d_im is None else float(d_im)
    psi = np.broadcast_to(np.asarray(psi_im, dtype=float), (n,))
    uniq, inv = np.unique(psi, return_inverse=True)
    cg = np.array([compose(model.bare, d, p).cg_F for p in uniq])[inv]  # (N,3)
    T = T_IB_of(np.asarray(euler, dtype=float))
    # z (down) of each vertex = z_cg + row 3 of T_IB . (v - cg); the lowest point has the largest z
    zrow = T[:, 2, :]  # (N,3)
    zmax = model.verts @ zrow.T  # (V,N)
    zmax = zmax.max(axis=0) - np.einsum("nj,nj->n", zrow, cg)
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
) -> np.ndarray:
    """Phase code per sample (PHASES order) from times (s), lowest hull point altitude (m), body velocities (m/s), rates (rad/s) and the commanded rotor speed (rad/s)."""
    contact = np.asarray(lowest_altitude) < contact_margin
    speed = np.linalg.norm(np.asarray(vel_B), axis=1)
    rate = np.degrees(np.linalg.norm(np.asarray(omega_B), axis=1))
    slow = (speed < rest_speed) & (rate < rest_rate_deg_s)
    powered = np.asarray(rotor_cmd) > 0.0
    code = np.where(contact, np.where(slow, 0, 1), np.where(powered, 2, 3)).astype(np.int64)
    return _merge_short_runs(np.asarray(t, dtype=float), code, min_phase_s)


def _merge_short_runs(t: np.ndarray, code: np.ndarray, min_s: float) -> np.ndarray:
    """Runs of one code shorter than min_s (s) take the code of the run before them (the first run: after it)."""
    if len(code) < 2 or min_s <= 0:
        return code
    out = code.copy()
    for _ in range(3):  # merging can create new short runs; a few passes settle it
        edges = np.flatnonzero(np.diff(out)) + 1
        starts = np.r_[0, edges]
        ends = np.r_[edges, len(out)]
        changed = False
        for s, e in zip(starts, ends):
            dur = t[e - 1] - t[s] + (t[min(e, len(t) - 1)] - t[e - 1] if e < len(t) else 0.0)
            if dur < min_s and len(starts) > 1:
                fill = out[s - 1] if s > 0 else out[e]
                if fill != out[s]:
                    out[s:e] = fill
                    changed = True
        if not changed:
            break
    return out


def _cg_fn(model: Model):
    return lambda psi_im, d_im: compose(model.bare, d_im, psi_im).cg_F


def measured_series(trial: Trial, model: Model):
    """The estimator's output for a trial (rotochute_sim.sensing.estimator.Estimate), mass center from the model's mass properties."""
    from rotochute_sim.sensing.estimator import estimate_trial

    return estimate_trial(trial, cg_F_fn=_cg_fn(model))


def _channels_from_states(pos_I, euler, vel_B, omega_B, rotor_speed) -> dict[str, np.ndarray]:
    eul = np.degrees(np.asarray(euler, dtype=float))
    w = np.degrees(np.asarray(omega_B, dtype=float))
    return {
        "x_mm": pos_I[:, 0] * 1e3,
        "y_mm": pos_I[:, 1] * 1e3,
        "altitude_mm": -pos_I[:, 2] * 1e3,
        "roll_deg": eul[:, 0],
        "pitch_deg": eul[:, 1],
        "yaw_deg": (eul[:, 2] + 180.0) % 360.0 - 180.0,
        "u_m_s": vel_B[:, 0],
        "v_m_s": vel_B[:, 1],
        "w_m_s": vel_B[:, 2],
        "p_deg_s": w[:, 0],
        "q_deg_s": w[:, 1],
        "r_deg_s": w[:, 2],
        "rotor_speed_rpm": np.asarray(rotor_speed, dtype=float) * 30.0 / math.pi,
    }


def initial_state(est, k0: int, phase: np.ndarray, t: np.ndarray, psi_im: float) -> Start:
    """The model's start from the estimate at sample k0: 'settled' at the measured x, y, yaw if resting for REST_START_S, else 'measured' (full state)."""
    t0 = float(t[k0])
    first = (t >= t0) & (t <= t0 + REST_START_S)
    pos, eul = est.pos_I[k0], est.euler[k0]
    # the estimator's rates at the first samples are one-sided and noisy: a majority vote
    if np.mean(phase[first] == PHASE_CODES["resting"]) >= 0.6:
        return Start(
            "settled", t0, InitialCondition(x=float(pos[0]), y=float(pos[1]), yaw=float(eul[2]), psi_im=psi_im)
        )
    # a drop or a start in flight: the state at t0 from a local quadratic fit of the measured
    # pose over the first FIT_WINDOW_S (cut at the first change of phase): the estimator's
    # rates at the very first sample are one-sided and several times noisier than inside
    sel = np.flatnonzero((t >= t0) & (t <= t0 + FIT_WINDOW_S))
    change = np.flatnonzero(phase[sel] != phase[sel[0]])
    if change.size:
        sel = sel[: change[0]]
    if len(sel) >= 5:
        tt = t[sel] - t0
        eu = np.unwrap(est.euler[sel], axis=0)
        pos_fit, vel_I = _fit_at_zero(tt, est.pos_I[sel])
        eul_fit, eul_dot = _fit_at_zero(tt, eu)
        pos, eul = pos_fit, eul_fit
        w = omega_from_euler_rates(eul, eul_dot)
        v_W = paper_to_world(vel_I)
        rotor = float(np.polyval(np.polyfit(tt, est.rotor_speed[sel], 1), 0.0))
    else:
        v_W = paper_to_world(T_IB_of(eul) @ est.vel_B[k0])
        w = est.omega_B[k0]
        rotor = float(est.rotor_speed[k0])
    return Start(
        "measured",
        t0,
        InitialCondition(
            altitude=float(-pos[2]),
            x=float(pos[0]),
            y=float(pos[1]),
            roll=float(eul[0]),
            pitch=float(eul[1]),
            yaw=float(eul[2]),
            vx=float(v_W[0]),
            vy=float(v_W[1]),
            vz=float(v_W[2]),
            p=float(w[0]),
            q=float(w[1]),
            r=float(w[2]),
            rotor_speed=max(rotor, 0.0),
            psi_im=psi_im,
        ),
    )


def _fit_at_zero(tt: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Value and slope at tt = 0 of a least-squares quadratic through (tt, y) (N,), (N,k)."""
    V = np.column_stack([np.ones_like(tt), tt, tt * tt])
    coef, *_ = np.linalg.lstsq(V, y, rcond=None)
    return coef[0], coef[1]


def simulate_from(
    model: Model, start: Start, commands: Commands, t_end: float, record_dt: float | None = None
) -> Trajectory:
    """Run the model from a Start (settling it first if start.mode == 'settled') under trial-time commands until trial time t_end (s); trajectory time is trial time."""
    sim = Simulator(model, settle=False)
    ic = start.init
    if start.mode == "settled":
        psi = model.psi_im_ref if ic.psi_im is None else ic.psi_im
        sim.reset_on_ground(psi_im=psi, settle=True)  # the simulator's own settling (upright start)
        x, a = sim.state()
        x[0], x[1] = ic.x, ic.y  # contact springs are displacements: free to translate
        dpsi = ic.yaw - x[5]  # turn the settled vehicle about the vertical
        x[5] = ic.yaw
        c, s = math.cos(dpsi), math.sin(dpsi)
        springs = x[dyn.N_RIGID :].reshape(-1, 3)  # per vertex 4 springs (x, y, z) inertial
        sx, sy = springs[:, 0].copy(), springs[:, 1].copy()
        springs[:, 0], springs[:, 1] = c * sx - s * sy, s * sx + c * sy
        x[dyn.N_RIGID :] = springs.ravel()
        sim.set_state(x, a)
    else:
        sim.reset(ic)
    shifted = Commands(np.maximum(np.asarray(commands.time_s, float) - start.t0, 0.0), commands.rotor, commands.psi)
    tr = sim.run(shifted, t_end - start.t0, record_dt=record_dt or sim.dt)
    tr.t = tr.t + start.t0
    return tr


def _interp_states(tr: Trajectory, t: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Simulated channels at times t (s) by linear interpolation (yaw unwrapped); NaN beyond the run's end."""
    eul = tr.euler.copy()
    eul[:, 2] = np.unwrap(eul[:, 2])
    alive = (t >= tr.t[0] - 1e-9) & (t <= tr.t[-1] + 1e-9)

    def ip(v):
        return np.column_stack([np.interp(t, tr.t, v[:, j]) for j in range(v.shape[1])])

    ch = _channels_from_states(ip(tr.pos_I), ip(eul), ip(tr.vel_B), ip(tr.omega_B), np.interp(t, tr.t, tr.rotor_speed))
    for k in ch:
        ch[k] = np.where(alive, ch[k], np.nan)
    return ch, alive


def _truth_channels(truth: dict[str, np.ndarray], t: np.ndarray) -> dict[str, np.ndarray]:
    tt = truth["time_s"]
    ip = lambda k: np.interp(t, tt, truth[k])  # noqa: E731
    out = {
        "x_mm": ip("x_m") * 1e3,
        "y_mm": -ip("y_m") * 1e3,
        "altitude_mm": ip("z_m") * 1e3,
        "roll_deg": ip("roll_deg"),
        "pitch_deg": ip("pitch_deg"),
        "yaw_deg": np.interp(t, tt, np.degrees(np.unwrap(np.radians(truth["yaw_deg"])))),
        "rotor_speed_rpm": ip("rotor_speed_rpm"),
    }
    for k in ("u_m_s", "v_m_s", "w_m_s", "p_deg_s", "q_deg_s", "r_deg_s"):
        if k in truth:
            out[k] = ip(k)
    out["yaw_deg"] = (out["yaw_deg"] + 180.0) % 360.0 - 180.0
    return out


def _pos_att_errors(a: dict[str, np.ndarray], b: dict[str, np.ndarray], valid: np.ndarray, t, phase, name):
    ep = np.stack([a[k] - b[k] for k in _POS], axis=1)
    ea = np.stack([a[k] - b[k] for k in _ATT], axis=1)
    ea = (ea + 180.0) % 360.0 - 180.0  # angles wrap at +-180 deg
    pos_len = np.where(valid, np.linalg.norm(ep, axis=1), np.nan)
    ea = np.where(valid[:, None], ea, np.nan)
    pos = _stats_by_phase(pos_len, t, phase, name)
    att = {}
    for key in ["all", *PHASES]:
        m = np.ones(len(t), bool) if key == "all" else phase == PHASE_CODES[key]
        att[key] = ErrorStats.of(ea[m].ravel(), np.repeat(t[m], 3), name)
    return pos, att


def _wrap180(a: np.ndarray) -> np.ndarray:
    return (a + 180.0) % 360.0 - 180.0


def _match_euler_branch(sim: dict[str, np.ndarray], meas: dict[str, np.ndarray]) -> None:
    """Write the simulated Euler angles (deg) in whichever of their two equivalent forms is nearer the measured ones.

    (phi, theta, psi) and (phi + 180, 180 - theta, psi + 180) are the same attitude; near
    pitch +-90 deg a tiny attitude difference flips which one Eqs. 46-48 return, and an
    Euler error taken across the flip would be ~180 deg for no physical reason.
    """
    keys = ("roll_deg", "pitch_deg", "yaw_deg")
    a = np.stack([sim[k] for k in keys], axis=1)
    m = np.stack([meas[k] for k in keys], axis=1)
    other = _wrap180(
        np.column_stack([a[:, 0] + 180.0, 180.0 - a[:, 1], a[:, 2] + 180.0])
    )  # |pitch| > 90: over the pole
    e_a = np.linalg.norm(_wrap180(a - m), axis=1)
    e_b = np.linalg.norm(_wrap180(other - m), axis=1)
    use = np.isfinite(e_b) & (e_b < e_a)
    for j, k in enumerate(keys):
        sim[k] = np.where(use, other[:, j], a[:, j])


def segment_starts(t: np.ndarray, phase: np.ndarray, rotor_cmd: np.ndarray) -> list[int]:
    """Sample indices where the model (re)starts: 0, and before each hop that follows SEGMENT_REST_S on the ground.

    A landing's outcome (where it comes to rest, its yaw) is sensitive to small
    differences, so a multi-hop trial compared in one run would mostly measure the first
    landing's scatter. Each later hop is therefore simulated from the measured state at
    rest SEGMENT_LEAD_S before the rotor is commanded again, as a flight engineer
    re-initialises a simulation at each event; the first segment starts at the trial start.
    """
    ground = (phase == PHASE_CODES["resting"]) | (phase == PHASE_CODES["contact"])
    starts = [0]
    on = np.flatnonzero((rotor_cmd[1:] > 0) & (rotor_cmd[:-1] <= 0)) + 1  # rotor switched on
    for k_on in on:
        k = int(np.searchsorted(t, t[k_on] - SEGMENT_LEAD_S))
        lo = int(np.searchsorted(t, t[k_on] - SEGMENT_LEAD_S - SEGMENT_REST_S))
        if k <= starts[-1] or lo <= starts[-1]:
            continue
        if np.mean(ground[lo:k_on]) >= 0.9:  # on the ground (resting or rocking) before this hop
            starts.append(k)
    return starts


def compare_trial(trial: Trial, model: Model, restart: bool = True) -> TrialComparison:
    """Model vs one trial: estimate, start from the measured state (again at each later hop), run under the trial's commands, errors per channel and phase."""
    est = measured_series(trial, model)
    if not np.any(est.valid):
        raise CompareError(f"{trial.source or trial.name}: no frame with a measured pose")
    k0 = int(np.argmax(est.valid))
    t_all = np.asarray(est.t, dtype=float)
    t = t_all[k0:]
    sl = slice(k0, None)
    rot_cmd, psi_cmd = trial.command_at(t)
    rot_cmd = np.broadcast_to(np.asarray(rot_cmd, float), t.shape)
    low = lowest_point_altitude(model, est.pos_I[sl], est.euler[sl], psi_cmd, trial.internal_mass.d_im)
    phase = phase_labels(t, low, est.vel_B[sl], est.omega_B[sl], rot_cmd)
    cmds = commands_from_trial(trial)
    period = 1.0 / float(trial.frame_rate_hz)
    ratio = period / model.dt
    rec = period if abs(ratio - round(ratio)) < 1e-9 and round(ratio) >= 1 else model.dt
    # one model run per hop: each segment starts from the measured state (see segment_starts)
    bounds = segment_starts(t, phase, rot_cmd) if restart else [0]
    est_sl = _Sliced(est, sl)
    sim_parts, alive_parts, starts, diverged = [], [], [], None
    for i, k in enumerate(bounds):
        k_end = bounds[i + 1] if i + 1 < len(bounds) else len(t)
        psi_k = float(trial.command_at(float(t[k]))[1])
        start_k = initial_state(est_sl, k, phase, t, psi_k)  # settled if at rest, else the measured state
        tr = simulate_from(model, start_k, cmds, float(t[k_end - 1]) + rec, record_dt=rec)
        part, alive_k = _interp_states(tr, t[k:k_end])
        sim_parts.append(part)
        alive_parts.append(alive_k)
        starts.append(start_k)
        diverged = diverged or tr.meta.get("diverged")
    sim = {key: np.concatenate([p[key] for p in sim_parts]) for key in sim_parts[0]}
    alive = np.concatenate(alive_parts)
    start = starts[0]
    meas = _channels_from_states(est.pos_I[sl], est.euler[sl], est.vel_B[sl], est.omega_B[sl], est.rotor_speed[sl])
    _match_euler_branch(sim, meas)
    meas["rotor_speed_rpm"] = np.where(est.rotor_valid[sl], meas["rotor_speed_rpm"], np.nan)
    valid = est.valid[sl] & alive
    name = trial.name
    tc = TrialComparison(
        name=name,
        source=trial.source,
        t=t,
        measured=meas,
        simulated=sim,
        phase=phase,
        valid=valid,
        rotor_cmd_rpm=rot_cmd * 30.0 / math.pi,
        start=start,
        errors={},
        position_error={},
        attitude_error={},
        diverged=diverged,
        starts=starts,
    )
    tc.errors = {c.key: _stats_by_phase(tc.error(c.key), t, phase, name) for c in CHANNELS}
    tc.position_error, tc.attitude_error = _pos_att_errors(sim, meas, valid, t, phase, name)
    if trial.truth is not None:
        truth = _truth_channels(trial.truth, t)
        tc.truth = truth
        for label, series, mask in (("measured", meas, est.valid[sl]), ("simulated", sim, alive)):
            p, a = _pos_att_errors(series, truth, mask, t, phase, name)
            tc.truth_errors[label] = {
                "rms_position_mm": _num(p["all"].rms),
                "rms_attitude_deg": _num(a["all"].rms),
                "peak_position_mm": _num(p["all"].peak),
            }
    return tc


class _Sliced:
    """An Estimate viewed from sample sl.start on (only the fields initial_state reads)."""

    def __init__(self, est, sl: slice):
        for k in ("pos_I", "euler", "vel_B", "omega_B", "rotor_speed"):
            setattr(self, k, getattr(est, k)[sl])


# ---- several trials --------------------------------------------------------------------------
@dataclass
class Comparison:
    """Model vs trials: the per-trial comparisons and pooled stats; channels[ch][phase|'all'], phases[phase] position/attitude."""

    trials: list[TrialComparison]
    model_description: str = ""

    def channel_stats(self, channel: str, phase: str = "all") -> ErrorStats:
        """Pooled error statistics of one channel (CHANNELS unit) over all trials in one phase (or 'all')."""
        return _pool(tc.errors[channel][phase] for tc in self.trials)

    def position_stats(self, phase: str = "all") -> ErrorStats:
        """Pooled 3-D position error length (mm) over all trials in one phase (or 'all')."""
        return _pool(tc.position_error[phase] for tc in self.trials)

    def attitude_stats(self, phase: str = "all") -> ErrorStats:
        """Pooled Euler-angle errors (deg) over all trials in one phase (or 'all')."""
        return _pool(tc.attitude_error[phase] for tc in self.trials)

    @property
    def rms_position_mm(self) -> float:
        """RMS length of the 3-D position error over all trials and samples, mm."""
        return self.position_stats().rms

    @property
    def rms_attitude_deg(self) -> float:
        """RMS of the roll, pitch and yaw errors pooled over all trials and samples, deg."""
        return self.attitude_stats().rms

    def worst(self, phase: str = "all") -> list[tuple[str, float]]:
        """Channels by RMS error relative to the channel's RMS over all phases (largest first), in one phase."""
        out = []
        for c in CHANNELS:
            s, ref = self.channel_stats(c.key, phase), self.channel_stats(c.key)
            if s.n and ref.rms > 0:
                out.append((c.key, s.rms / ref.rms))
        return sorted(out, key=lambda kv: -kv[1])

    def to_json(self) -> dict:
        """The --json document: trials, overall, channels (by phase), phases (by channel)."""
        durations = {p: sum(tc.phase_durations()[p] for tc in self.trials) for p in PHASES}
        channels = {}
        for c in CHANNELS:
            d = {"label": c.label, "unit": c.unit, "group": c.group, **self.channel_stats(c.key).to_json()}
            d["by_phase"] = {p: self.channel_stats(c.key, p).to_json() for p in PHASES}
            channels[c.key] = d
        phases = {}
        for p in PHASES:
            pos, att = self.position_stats(p), self.attitude_stats(p)
            phases[p] = {
                "label": PHASE_TEXT[p],
                "duration_s": round(durations[p], 4),
                "n": pos.n,
                "rms_position_mm": _num(pos.rms),
                "rms_attitude_deg": _num(att.rms),
                "channels": {
                    c.key: {
                        "rms": _num(self.channel_stats(c.key, p).rms),
                        "peak": _num(self.channel_stats(c.key, p).peak if self.channel_stats(c.key, p).n else math.nan),
                    }
                    for c in CHANNELS
                },
            }
        pos, att = self.position_stats(), self.attitude_stats()
        overall = {
            "rms_position_mm": _num(pos.rms),
            "peak_position_mm": _num(pos.peak),
            "rms_attitude_deg": _num(att.rms),
            "peak_attitude_deg": _num(att.peak),
            "n": pos.n,
            "diverged": [tc.name for tc in self.trials if tc.diverged],
        }
        return {
            "model": self.model_description,
            "trials": [tc.to_json() for tc in self.trials],
            "overall": overall,
            "channels": channels,
            "phases": phases,
        }


def compare_trials(trials: Sequence[Trial], model: Model, progress: bool = False, restart: bool = True) -> Comparison:
    """Model vs each trial (see the module docstring), pooled into a Comparison; restart: a new model run per hop."""
    out = []
    for i, trial in enumerate(trials):
        if progress:
            print(
                f"rotochute compare: [{i + 1}/{len(trials)}] {trial.name} ({trial.duration:.2f} s) ...", file=sys.stderr
            )
        out.append(compare_trial(trial, model, restart=restart))
    effects = ", ".join(repr(e) for e in model.effects) or "no effects"
    return Comparison(out, model_description=f"paper model + {effects}")


# ---- CLI -------------------------------------------------------------------------------------
def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Options of `rotochute compare`."""
    parser.add_argument(
        "trials", nargs="+", metavar="TRIAL", help="trial directory or rosbag2 recording (several allowed)"
    )
    parser.add_argument(
        "--effect",
        action="append",
        default=[],
        metavar="E",
        help="add an effect to the model: library name[:k=v] or file.py:Class[:k=v] (repeatable)",
    )
    parser.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="change one parameter (repeatable)"
    )
    parser.add_argument(
        "--params", action="append", default=[], metavar="YAML", help="parameter overlay file (repeatable)"
    )
    parser.add_argument(
        "--report",
        metavar="DIR",
        default=None,
        help="write a self-contained index.html (interactive figures) and PNG/SVG figures into DIR",
    )
    parser.add_argument("--json", action="store_true", help="print the comparison as JSON on stdout")
    parser.add_argument(
        "--no-restart",
        action="store_true",
        help="one model run over the whole trial (default: a new run from the measured state at each later hop)",
    )


def run(args: argparse.Namespace) -> int:
    """Run `rotochute compare`."""
    trials = []
    for p in args.trials:
        print(f"rotochute compare: loading {p} ...", file=sys.stderr)
        trials.append(load_trial(p))
    model = build_model(overlays=args.params, sets=args.set, effects=args.effect)
    comp = compare_trials(trials, model, progress=True, restart=not args.no_restart)
    if args.report:
        from rotochute_sim.reports import write_compare_report

        index = write_compare_report(comp, args.report)
        print(f"rotochute compare: report in {index}", file=sys.stderr)
    if args.json:
        print(json.dumps(comp.to_json(), indent=1))
    else:
        print(summary_text(comp))
    return 0


def summary_text(comp: Comparison) -> str:
    """A plain-text table of the comparison: overall, per phase, per channel RMS / peak."""
    lines = [f"model: {comp.model_description}"]
    for tc in comp.trials:
        lines.append(
            f"trial {tc.name}: start {tc.start.mode} at t0 = {tc.start.t0:.3f} s, "
            f"position RMS {tc.position_error['all'].rms:.2f} mm, attitude RMS {tc.attitude_error['all'].rms:.3f} deg"
            + (f", DIVERGED {tc.diverged}" if tc.diverged else "")
        )
    lines.append(f"overall: position RMS {comp.rms_position_mm:.2f} mm, attitude RMS {comp.rms_attitude_deg:.3f} deg")
    head = f"{'channel':<18}{'unit':>6}{'all rms':>10}{'peak':>10}" + "".join(f"{p[:12]:>14}" for p in PHASES)
    lines.append(head)
    for c in CHANNELS:
        s = comp.channel_stats(c.key)
        row = f"{c.key:<18}{c.unit:>6}{s.rms:>10.3g}{(s.peak if s.n else math.nan):>10.3g}"
        row += "".join(f"{comp.channel_stats(c.key, p).rms:>14.3g}" for p in PHASES)
        lines.append(row)
    return "\n".join(lines)
