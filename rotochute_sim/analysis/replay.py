"""The one replay of a model through a measured trial: measured states, phases, restarts, simulated run, output error.

    m = measure(trial, model)                  # estimator states, phases, commands the vehicle acts on
    r = replay(model, m, restart="hops")       # the model's run(s) through the trial and its errors
    r.position_error["all"].rms, r.attitude_error["powered_flight"].rms

compare, diagnose, fit and the demo all use it, so under the same restart policy they report
the same error for the same trials.

1. **Measured states** (:func:`measure`): rotochute_sim.sensing.estimator.estimate_trial with the
   mass center of *this model* at the commanded internal-mass angle; from the first valid frame.
2. **Phases** (rotochute_sim.analysis.phases): ``resting, contact, powered_flight,
   unpowered_flight`` from the measured motion and the commands, debounced.
3. **Restarts** under a named policy (:data:`RESTART_POLICIES`):

   - ``none``: one run over the whole trial from its start;
   - ``hops``: a new run SEGMENT_LEAD_S before each hop that follows SEGMENT_REST_S on the ground
     (settled at the measured place and yaw if the vehicle rests then, else from the measured
     state of the rocking vehicle, which is less exact: the contact springs' shear is not
     measured) (a landing's outcome - where it comes to rest, its yaw - is
     sensitive to small differences, so one run over several hops mostly measures the first
     landing's scatter);
   - ``landings``: also a new run just before each landing from TOUCHDOWN_FLIGHT_S or more of
     free flight, from the measured state then (quadratic fit of the last TOUCHDOWN_FIT_S of the
     flight) with the actuators (rotor, servo) as the model ran them: each bounce is judged on
     its own, not on the scatter of the flight before it.

   A run starts *settled* on the ground (the model's own rest, at the measured x, y and yaw) when
   the vehicle rests for most of the first REST_START_S, else at the measured state from a local
   quadratic fit of the pose over FIT_WINDOW_S (cut at the first change of phase).
4. **Simulated run** (rotochute_sim.model.run.run_from) under the commands the vehicle acts on
   (the trial's commands through the Futaba link), recorded at the frame period (or every step)
   and interpolated to the frame times.
5. **Output error** simulated - measured per channel (rotochute_sim.analysis.channels) and phase:
   ``position_error`` is the length of the 3-D position error (mm), ``attitude_error`` the three
   Euler-angle errors pooled (deg).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace
from typing import TYPE_CHECKING

import numpy as np

from rotochute_sim.analysis.channels import (
    ATTITUDE,
    CHANNELS,
    POSITION,
    ErrorStats,
    channels_from_states,
    match_euler_branch,
    num,
    pool,
)
from rotochute_sim.analysis.phases import PHASE_CODES, PHASES, lowest_point_altitude, phase_labels
from rotochute_sim.errors import UserError
from rotochute_sim.model.frames import T_IB as T_IB_of
from rotochute_sim.model.frames import omega_from_euler_rates, paper_to_world, wrap_angle
from rotochute_sim.model.params import RPM
from rotochute_sim.model.run import Start, run_from
from rotochute_sim.model.simulator import Commands, Trajectory
from rotochute_sim.model.vehicle import InitialCondition, Model
from rotochute_sim.sensing.estimator import Estimate, estimate_trial
from rotochute_sim.trials.commands import commands_from_trial
from rotochute_sim.trials.format import Trial

if TYPE_CHECKING:  # pragma: no cover - pandas and matplotlib are imported only when a table or figure is asked for
    import pandas as pd
    from matplotlib.figure import Figure


__all__ = [
    "RESTART_POLICIES",
    "DEFAULT_RESTART",
    "FOLDS",
    "ReplayError",
    "Measured",
    "Replay",
    "Start",
    "measure",
    "hop_parts",
    "replay",
    "replay_trials",
    "replay_cost",
    "restart_points",
    "start_at",
    "pooled_errors",
    "error_summary",
    "error_text",
]

#: restart policies: one run; a new run at each hop; also one just before each landing
RESTART_POLICIES = ("none", "hops", "landings")
#: default policy per command: compare judges each hop on its own, diagnose and fit each bounce too
DEFAULT_RESTART = {"compare": "hops", "diagnose": "landings", "fit": "landings"}
#: what diagnose holds out in turn (``--folds``): whole trials, or each hop of them (every trial cut at its hops'
#: starts, hop_parts)
FOLDS = ("trials", "hops")

#: a run whose first REST_START_S are mostly (>= 60 %) 'resting' starts settled on the ground, s
REST_START_S = 0.05
#: a hop after at least this long on the ground gets its own run (restart hops), s
SEGMENT_REST_S = 0.3
#: ... starting this long before the rotor is commanded, s
SEGMENT_LEAD_S = 0.1
#: a start not at rest takes its state from a polynomial fit of the measured pose over this long, s
FIT_WINDOW_S = 0.1
#: ... of this degree
FIT_DEGREE = 2
#: a landing after this long in free flight gets its own run (restart landings), s
TOUCHDOWN_FLIGHT_S = 0.15
#: ... from when the mass center is this far above its resting altitude (~10 ms before contact at 4 m/s), m
TOUCHDOWN_MARGIN_M = 0.04
#: ... its state from a quadratic fit of this much free flight before that, s
TOUCHDOWN_FIT_S = 0.08
#: a landing restart this close to a hop restart is dropped, s
LANDING_NEAR_HOP_S = 0.05


class ReplayError(UserError):
    """A trial cannot be replayed (no valid samples, an unknown restart policy)."""


def check_restart(restart: str) -> str:
    """The restart policy, or a one-line error naming the valid ones."""
    if restart not in RESTART_POLICIES:
        raise ReplayError(f"restart policy {restart!r}: expected one of {', '.join(RESTART_POLICIES)}")
    return restart


# ---- measured ----------------------------------------------------------------------------------
@dataclass(eq=False)
class Measured:
    """A trial as the replay sees it, from its first valid frame: estimator states (paper frames, SI), phases, commands."""

    trial: Trial
    est: Estimate  # the whole estimate (all frames)
    k0: int  # first valid frame
    t: np.ndarray  # (N,) s, trial time
    phase: np.ndarray  # (N,) codes into PHASES
    rotor_cmd: np.ndarray  # (N,) rad/s as sent
    psi_cmd: np.ndarray  # (N,) rad as sent
    cg_F: np.ndarray  # (N,3) m, mass center from F used by the estimate
    commands: Commands  # what the vehicle acts on (through the radio link), trial clock
    channels: dict[str, np.ndarray]  # measured channel series (rotor NaN where not measured)
    record_dt: float  # s, recording interval of the model runs

    def _sl(self, name: str) -> np.ndarray:
        return getattr(self.est, name)[self.k0 :]

    def part(self, k: int, k_end: int, name: str) -> Measured:
        """Samples k up to k_end (exclusive) as a measured trial of their own named ``name``: the trial's frames
        there (Trial.window), the estimates, phases and commands as measured over the whole trial."""
        g0, g1 = self.k0 + k, self.k0 + k_end  # the frames of the whole trial (and of its estimate)
        end = float(self.trial.time[g1]) if g1 < len(self.trial.time) else math.inf
        trial = self.trial.window(float(self.t[k]), end, name)
        est = replace(self.est, **{f.name: getattr(self.est, f.name)[g0:g1] for f in fields(self.est)})
        sl = slice(k, k_end)
        return Measured(
            trial,
            est,
            0,
            self.t[sl],
            self.phase[sl],
            self.rotor_cmd[sl],
            self.psi_cmd[sl],
            self.cg_F[sl],
            self.commands,
            {c: v[sl] for c, v in self.channels.items()},
            self.record_dt,
        )

    @property
    def name(self) -> str:
        """The trial's name."""
        return self.trial.name

    @property
    def pos_I(self) -> np.ndarray:
        """Mass center (N,3), paper inertial frame, m."""
        return self._sl("pos_I")

    @property
    def euler(self) -> np.ndarray:
        """Euler angles (N,3), rad."""
        return self._sl("euler")

    @property
    def vel_B(self) -> np.ndarray:
        """Body velocities (N,3), m/s."""
        return self._sl("vel_B")

    @property
    def omega_B(self) -> np.ndarray:
        """Body rates (N,3), rad/s."""
        return self._sl("omega_B")

    @property
    def rotor_speed(self) -> np.ndarray:
        """Rotor speed (N,), rad/s."""
        return self._sl("rotor_speed")

    @property
    def valid(self) -> np.ndarray:
        """(N,) pose measured at this frame."""
        return self._sl("valid")

    @property
    def T_IB(self) -> np.ndarray:
        """Body->inertial matrices (N,3,3)."""
        return self._sl("T_IB")

    @property
    def r_F(self) -> np.ndarray:
        """Point F (N,3), paper inertial frame, m: the marker body's origin, independent of the mass model."""
        return self.pos_I - np.einsum("nij,nj->ni", self.T_IB, self.cg_F)


def measure(trial: Trial, model: Model) -> Measured:
    """The measured states (the estimator, mass center from the model), phases and acted commands of a trial."""
    d_im = float(trial.internal_mass.d_im)
    est = estimate_trial(trial, cg_F_fn=lambda psi, d: model.cg_F(psi, d))
    if not np.any(est.valid):
        raise ReplayError(f"{trial.source or trial.name}: no frame with a measured pose")
    k0 = int(np.argmax(est.valid))
    t = np.asarray(est.t, dtype=float)[k0:]
    rot, psi = trial.command_at(t)
    rot = np.broadcast_to(np.asarray(rot, float), t.shape).copy()
    psi = np.broadcast_to(np.asarray(psi, float), t.shape).copy()
    uniq, inv = np.unique(psi, return_inverse=True)
    cg = np.array([model.cg_F(p, d_im) for p in uniq])[inv]
    sl = slice(k0, None)
    low = lowest_point_altitude(model, est.pos_I[sl], est.euler[sl], psi, d_im)
    phase = phase_labels(t, low, est.vel_B[sl], est.omega_B[sl], rot)
    ch = channels_from_states(est.pos_I[sl], est.euler[sl], est.vel_B[sl], est.omega_B[sl], est.rotor_speed[sl])
    ch["rotor_speed_rpm"] = np.where(est.rotor_valid[sl], ch["rotor_speed_rpm"], np.nan)
    period = 1.0 / float(trial.frame_rate_hz)
    ratio = period / model.dt
    rec = period if abs(ratio - round(ratio)) < 1e-9 and round(ratio) >= 1 else model.dt
    return Measured(trial, est, k0, t, phase, rot, psi, cg, commands_from_trial(trial), ch, rec)


# ---- restarts and starts -----------------------------------------------------------------------
def _hop_starts(m: Measured) -> list[int]:
    """Sample indices SEGMENT_LEAD_S before each hop that follows SEGMENT_REST_S on the ground (90 % resting or rocking)."""
    t, rot = m.t, m.rotor_cmd
    ground = (m.phase == PHASE_CODES["resting"]) | (m.phase == PHASE_CODES["contact"])
    starts = [0]
    on = np.flatnonzero((rot[1:] > 0) & (rot[:-1] <= 0)) + 1  # rotor switched on
    for k_on in on:
        k = int(np.searchsorted(t, t[k_on] - SEGMENT_LEAD_S))
        lo = int(np.searchsorted(t, t[k_on] - SEGMENT_LEAD_S - SEGMENT_REST_S))
        if k <= starts[-1] or lo <= starts[-1]:
            continue
        if np.mean(ground[lo:k_on]) >= 0.9:
            starts.append(k)
    return starts[1:]


def hop_parts(m: Measured) -> list[Measured]:
    """A measured trial cut at its hops' starts (the ``hops`` restart points: SEGMENT_LEAD_S before each hop that
    follows SEGMENT_REST_S on the ground) into one Measured per part, its estimates, phases and commands those of the
    whole trial (no filter starts anew at a cut); a leading part where the vehicle only rests joins the next. Replayed
    under a policy that restarts at hops, the parts are the trial's own runs, each a trial of its own."""
    cuts = _hop_starts(m)
    ground = (m.phase == PHASE_CODES["resting"]) | (m.phase == PHASE_CODES["contact"])
    if cuts and not np.any(m.rotor_cmd[: cuts[0]] > 0) and np.all(ground[: cuts[0]]):
        cuts = cuts[1:]  # nothing but rest before the first hop: no part of its own
    if not cuts:
        return [m]
    edges = [0, *cuts, len(m.t)]
    return [m.part(a, b, f"{m.name}-part{i + 1}") for i, (a, b) in enumerate(zip(edges[:-1], edges[1:]))]


def _resting_at(m: Measured, k: int) -> bool:
    """Is the vehicle resting for most (>= 60 %) of the REST_START_S from sample k (a start there is 'settled')?"""
    first = (m.t >= m.t[k]) & (m.t <= m.t[k] + REST_START_S)
    return bool(np.mean(m.phase[first] == PHASE_CODES["resting"]) >= 0.6)


def _landing_starts(m: Measured, model: Model) -> list[int]:
    """Sample indices just before each landing from TOUCHDOWN_FLIGHT_S or more of free flight (TOUCHDOWN_*)."""
    rest = np.array([model.resting_altitude(p) for p in np.unique(m.psi_cmd)])
    rest_alt = rest[np.searchsorted(np.unique(m.psi_cmd), m.psi_cmd)]
    high = (-m.pos_I[:, 2] - rest_alt > TOUCHDOWN_MARGIN_M) & m.valid
    return landing_ends(m.t, high)


def landing_ends(t: np.ndarray, high: np.ndarray) -> list[int]:
    """Last samples of each run of ``high`` (above the resting altitude by TOUCHDOWN_MARGIN_M) lasting
    TOUCHDOWN_FLIGHT_S or more and ending after TOUCHDOWN_FIT_S of record: the sample just before each landing."""
    n = len(t)
    out = []
    k = 0
    while k < n:
        if not high[k]:
            k += 1
            continue
        j = k
        while j < n and high[j]:
            j += 1
        if j < n and t[j - 1] - t[k] >= TOUCHDOWN_FLIGHT_S - 1e-9 and t[j - 1] - t[0] > TOUCHDOWN_FIT_S:
            out.append(j - 1)
        k = j
    return out


def restart_points(m: Measured, model: Model, restart: str) -> list[tuple[int, str]]:
    """(sample index, kind) of every run's start under a restart policy: (0, 'trial'), then 'hop' and 'landing' restarts in time order."""
    check_restart(restart)
    pts = [(0, "trial")]
    if restart in ("hops", "landings"):
        pts += [(k, "hop") for k in _hop_starts(m)]
    if restart == "landings":
        near = [m.t[k] for k, _ in pts]
        pts += [
            (k, "landing") for k in _landing_starts(m, model) if all(abs(m.t[k] - s) > LANDING_NEAR_HOP_S for s in near)
        ]
    return sorted(pts)


def _fit_at(tt: np.ndarray, y: np.ndarray, degree: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Value and slope at tt = 0 of a least-squares polynomial (quadratic by default) through (tt, y) (N,), (N,k)."""
    V = np.column_stack([tt**j for j in range(degree + 1)])
    coef, *_ = np.linalg.lstsq(V, y, rcond=None)
    return coef[0], coef[1]


def _measured_init(m: Measured, k: int, sel: np.ndarray, psi: float, degree: int = 2) -> InitialCondition:
    """The measured state at sample k from a polynomial fit of the valid pose samples sel (at least 5), else the estimate at k."""
    sel = sel[m.valid[sel]]
    t0 = m.t[k]
    if len(sel) >= 5:
        tt = m.t[sel] - t0
        pos, vel_I = _fit_at(tt, m.pos_I[sel], degree)
        eul, eul_dot = _fit_at(tt, np.unwrap(m.euler[sel], axis=0), degree)
        w = omega_from_euler_rates(eul, eul_dot)
        v_W = paper_to_world(vel_I)
        rotor = float(np.polyval(np.polyfit(tt, m.rotor_speed[sel], 1), 0.0))
    else:
        pos, eul = m.pos_I[k], m.euler[k]
        v_W = paper_to_world(T_IB_of(eul) @ m.vel_B[k])
        w = m.omega_B[k]
        rotor = float(m.rotor_speed[k])
    return InitialCondition(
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
        psi_im=psi,
    )


def start_at(m: Measured, k: int, kind: str = "trial", before: Trajectory | None = None) -> Start:
    """The model's start at sample k: settled at the measured x, y, yaw if resting, else the measured state;
    a 'landing' start takes the state from the flight before it and the actuators from the run ``before``."""
    t, phase = m.t, m.phase
    t0 = float(t[k])
    psi = float(m.psi_cmd[k])
    if kind == "landing":
        sel = np.flatnonzero((t >= t0 - TOUCHDOWN_FIT_S - 1e-9) & (t <= t0 + 1e-9))
        ic = _measured_init(m, k, sel, psi)
        act = None
        if before is not None and len(before.t):
            j = min(int(np.searchsorted(before.t, t0 - 1e-9)), len(before.t) - 1)
            act = before.a[j].copy()
        return Start("measured", t0, ic, kind, act)
    if _resting_at(m, k):
        pos, eul = m.pos_I[k], m.euler[k]
        return Start(
            "settled", t0, InitialCondition(x=float(pos[0]), y=float(pos[1]), yaw=float(eul[2]), psi_im=psi), kind
        )
    sel = np.flatnonzero((t >= t0) & (t <= t0 + FIT_WINDOW_S))
    change = np.flatnonzero(phase[sel] != phase[sel[0]])
    if change.size:
        sel = sel[: change[0]]
    return Start("measured", t0, _measured_init(m, k, sel, psi, FIT_DEGREE), kind)


# ---- the replay --------------------------------------------------------------------------------
@dataclass(eq=False)
class Replay:
    """A model replayed through one trial on the trial's frame times from t0: channel series (CHANNELS units), phases, errors."""

    name: str
    source: str
    restart: str
    t: np.ndarray  # (N,) s, trial time stamps
    measured: dict[str, np.ndarray]  # channel -> (N,), NaN where not measured
    simulated: dict[str, np.ndarray]  # channel -> (N,), NaN after a divergence
    phase: np.ndarray  # (N,) codes into PHASES
    valid: np.ndarray  # (N,) bool: pose measured and model alive
    pose_valid: np.ndarray  # (N,) bool: pose measured
    alive: np.ndarray  # (N,) bool: the model ran to this sample
    rotor_cmd_rpm: np.ndarray  # (N,) commanded rotor speed, rpm
    starts: list[Start]  # every start of the model: the first, then one per restart
    trajectory: Trajectory  # the model's runs, concatenated (trial time), actuators included
    errors: dict[str, dict[str, ErrorStats]] = field(default_factory=dict)  # channel -> {"all" | phase}
    position_error: dict[str, ErrorStats] = field(default_factory=dict)  # 3-D position error length, mm
    attitude_error: dict[str, ErrorStats] = field(default_factory=dict)  # Euler-angle errors pooled, deg
    diverged: str | None = None
    truth: dict[str, np.ndarray] | None = None  # channel -> (N,) from truth.csv (simulated trials), where known
    truth_errors: dict[str, dict[str, float]] = field(default_factory=dict)
    channels_absent: tuple[str, ...] = ()  # what the trial does not measure (trial.yaml), e.g. rotor_speed

    @property
    def start(self) -> Start:
        """The first start."""
        return self.starts[0]

    @property
    def unsettled_hops(self) -> list[float]:
        """Start times (s) of the hops that begin while the vehicle still moves on the ground (rocking from a landing,
        pushed by its internal mass): their runs start from a state estimated in contact, where a hop from a rocking
        start does not repeat (its direction follows the rocking's phase at lift-off)."""
        return [st.t0 for st in self.starts if st.kind == "hop" and st.mode != "settled"]

    def error(self, channel: str) -> np.ndarray:
        """Simulated - measured of one channel, (N,), channel unit (angles wrapped), NaN where invalid."""
        e = self.simulated[channel] - self.measured[channel]
        if channel in ATTITUDE:
            e = wrap_angle(e, 180.0)
        return np.where(self.valid, e, np.nan)

    def error_matrix(self) -> np.ndarray:
        """(N,6) position errors x, y, altitude (mm) and roll, pitch, yaw errors (deg), NaN where invalid."""
        return np.stack([self.error(k) for k in (*POSITION, *ATTITUDE)], axis=1)

    def phase_durations(self) -> dict[str, float]:
        """Time spent in each phase, s (frame intervals attributed to the earlier frame)."""
        dt = np.diff(self.t, append=self.t[-1] + (np.median(np.diff(self.t)) if len(self.t) > 1 else 0.0))
        return {p: float(dt[self.phase == i].sum()) for i, p in enumerate(PHASES)}

    def summary(self) -> str:
        """One line: the trial, its start, restarts and output error, as compare prints it per trial."""
        restarts = f", {len(self.starts) - 1} restart(s)" if len(self.starts) > 1 else ""
        moving = self.unsettled_hops
        return (
            f"trial {self.name}: start {self.start.mode} at t0 = {self.start.t0:.3f} s{restarts}, "
            f"error {error_text(error_summary([self]))}"
            + (f", DIVERGED {self.diverged}" if self.diverged else "")
            + (f", not measured: {', '.join(self.channels_absent)}" if self.channels_absent else "")
            + (f"; {self.unsettled_text()}" if moving else "")
        )

    def unsettled_text(self) -> str:
        """The words for ``unsettled_hops`` (empty without any), as compare's line and diagnose's verdict say them."""
        moving = self.unsettled_hops
        if not moving:
            return ""
        return (
            f"the hop(s) at {', '.join(f'{t:.2f}' for t in moving)} s start while the vehicle still moves on the "
            "ground (not settled): a hop from a rocking start does not repeat, let it settle before it"
        )

    def to_dict(self) -> dict:
        """This trial's entry of compare's --json (to_json: no series)."""
        return self.to_json()

    def to_dataframe(self) -> pd.DataFrame:
        """The series as a pandas DataFrame: time_s, phase, valid, and per channel measured, simulated, error (channel units)."""
        from rotochute_sim.analysis.tables import replay_frame

        return replay_frame(self)

    def plot(self, channels: Sequence[str] | None = None) -> Figure:
        """A matplotlib Figure of measured vs simulated channels (default analysis.plots.DEFAULT_CHANNELS) against time, phases shaded."""
        from rotochute_sim.analysis import plots

        return plots.comparison_figure([self], channels or plots.DEFAULT_CHANNELS)

    def to_json(self) -> dict:
        """Summary of this trial (no series)."""
        d = {
            "name": self.name,
            "source": self.source,
            "restart": self.restart,
            "duration_s": round(float(self.t[-1] - self.t[0]), 6),
            "start": self.start.to_json(),
            "restarts_s": [round(st.t0, 4) for st in self.starts[1:]],
            "restart_kinds": [st.kind for st in self.starts[1:]],
            "hops_started_moving_s": [round(t, 4) for t in self.unsettled_hops],
            "diverged": self.diverged,
            "rms_position_mm": num(self.position_error["all"].rms),
            "rms_attitude_deg": num(self.attitude_error["all"].rms),
            "phase_durations_s": {k: round(v, 4) for k, v in self.phase_durations().items()},
            "channels": {
                k: {"rms": num(v["all"].rms), "peak": num(v["all"].peak if v["all"].n else math.nan)}
                for k, v in self.errors.items()
            },
        }
        if self.truth_errors:
            d["truth"] = self.truth_errors
        if self.channels_absent:
            d["channels_absent"] = list(self.channels_absent)
        return d


def _stats_by_phase(err: np.ndarray, t: np.ndarray, phase: np.ndarray, trial: str) -> dict[str, ErrorStats]:
    out = {"all": ErrorStats.of(err, t, trial)}
    for i, p in enumerate(PHASES):
        sel = phase == i
        out[p] = ErrorStats.of(err[sel], t[sel], trial)
    return out


def position_attitude_errors(
    a: dict[str, np.ndarray], b: dict[str, np.ndarray], valid: np.ndarray, t: np.ndarray, phase: np.ndarray, name: str
) -> tuple[dict[str, ErrorStats], dict[str, ErrorStats]]:
    """Per phase: stats of the 3-D position error length a - b (mm) and of the pooled Euler-angle errors (deg)."""
    ep = np.stack([a[k] - b[k] for k in POSITION], axis=1)
    ea = wrap_angle(np.stack([a[k] - b[k] for k in ATTITUDE], axis=1), 180.0)
    pos_len = np.where(valid, np.linalg.norm(ep, axis=1), np.nan)
    ea = np.where(valid[:, None], ea, np.nan)
    pos = _stats_by_phase(pos_len, t, phase, name)
    att = {}
    for key in ["all", *PHASES]:
        sel = np.ones(len(t), bool) if key == "all" else phase == PHASE_CODES[key]
        att[key] = ErrorStats.of(ea[sel].ravel(), np.repeat(t[sel], 3), name)
    return pos, att


def _channels_at(tr: Trajectory, t: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Simulated channels at times t (s) by linear interpolation (yaw unwrapped); NaN beyond the run's end."""
    eul = tr.euler.copy()
    eul[:, 2] = np.unwrap(eul[:, 2])
    alive = (t >= tr.t[0] - 1e-9) & (t <= tr.t[-1] + 1e-9)

    def ip(v):
        return np.column_stack([np.interp(t, tr.t, v[:, j]) for j in range(v.shape[1])])

    ch = channels_from_states(ip(tr.pos_I), ip(eul), ip(tr.vel_B), ip(tr.omega_B), np.interp(t, tr.t, tr.rotor_speed))
    return {k: np.where(alive, v, np.nan) for k, v in ch.items()}, alive


def _cut(tr: Trajectory, t_end: float) -> Trajectory:
    k = int(np.searchsorted(tr.t, t_end - 1e-9))
    return Trajectory(tr.t[:k], tr.x[:k], tr.a[:k], tr.out[:k], tr.rotor_cmd[:k], tr.psi_cmd[:k], tr.meta)


def _joined(parts: Sequence[Trajectory]) -> Trajectory:
    if len(parts) == 1:
        return parts[0]
    return Trajectory(
        np.concatenate([p.t for p in parts]),
        np.concatenate([p.x for p in parts]),
        np.concatenate([p.a for p in parts]),
        np.concatenate([p.out for p in parts]),
        np.concatenate([p.rotor_cmd for p in parts]),
        np.concatenate([p.psi_cmd for p in parts]),
        dict(parts[-1].meta),
    )


def replay(model: Model, m: Measured | Trial, restart: str = "hops") -> Replay:
    """The model run through a measured trial under a restart policy, and its errors per channel and phase.

    ``m`` may be a Trial (measured here with this model) or a Measured from :func:`measure`
    (e.g. measured once with the base model and replayed with candidate models).
    """
    check_restart(restart)
    if not isinstance(m, Measured):
        m = measure(m, model)
    t, rec = m.t, m.record_dt
    points = restart_points(m, model, restart)
    sim_parts, alive_parts, runs, starts, diverged = [], [], [], [], None
    for i, (k, kind) in enumerate(points):
        k_end = points[i + 1][0] if i + 1 < len(points) else len(t)
        start = start_at(m, k, kind, runs[-1] if runs else None)
        tr = run_from(model, start, m.commands, float(t[k_end - 1]) + rec, record_dt=rec)
        part, alive_k = _channels_at(tr, t[k:k_end])
        sim_parts.append(part)
        alive_parts.append(alive_k)
        starts.append(start)
        runs.append(_cut(tr, float(t[k_end])) if k_end < len(t) else tr)
        diverged = diverged or tr.meta.get("diverged")
    sim = {key: np.concatenate([p[key] for p in sim_parts]) for key in sim_parts[0]}
    alive = np.concatenate(alive_parts)
    match_euler_branch(sim, m.channels)
    valid = m.valid & alive
    r = Replay(
        name=m.name,
        source=m.trial.source,
        restart=restart,
        t=t,
        measured=m.channels,
        simulated=sim,
        phase=m.phase,
        valid=valid,
        pose_valid=m.valid,
        alive=alive,
        rotor_cmd_rpm=m.rotor_cmd / RPM,
        starts=starts,
        trajectory=_joined(runs),
        diverged=diverged,
        channels_absent=tuple(str(c) for c in m.trial.extra.get("channels_absent", ())),
    )
    r.errors = {c.key: _stats_by_phase(r.error(c.key), t, m.phase, m.name) for c in CHANNELS}
    r.position_error, r.attitude_error = position_attitude_errors(sim, m.channels, valid, t, m.phase, m.name)
    return r


def replay_trials(model: Model, measured: Sequence[Measured | Trial], restart: str = "hops") -> list[Replay]:
    """replay of every trial (measured with this model where a Trial is given), one job per trial over the cores
    (here, if the model cannot go to a worker: an effect of a notebook's own class on spawned workers)."""
    from rotochute_sim.analysis.parallel import parallel_map, travels

    if not travels(model, model.effects):
        return [replay(model, m, restart) for m in measured]
    return parallel_map(_replay_job, list(measured), shared=(model, restart), cost=replay_cost)


def replay_cost(m: Measured | Trial) -> float:
    """A trial's replay time, relative: its length in samples (parallel_map's cost, to hand out the longest first)."""
    return float(len(m.t) if isinstance(m, Measured) else len(m.time))


def _replay_job(shared: tuple[Model, str], m: Measured | Trial) -> Replay:
    """replay of one trial, for parallel_map."""
    model, restart = shared
    return replay(model, m, restart)


# ---- pooled errors: what every command prints --------------------------------------------------
def pooled_errors(replays: Sequence[Replay], phase: str = "all") -> tuple[ErrorStats, ErrorStats]:
    """3-D position error length (mm) and Euler-angle errors (deg) pooled over the replays, in one phase (or 'all')."""
    return pool(r.position_error[phase] for r in replays), pool(r.attitude_error[phase] for r in replays)


def phase_stats(run: Replay) -> dict[str, tuple[ErrorStats, ErrorStats]]:
    """A replay's (position mm, attitude deg) error statistics in each phase it has samples in."""
    return {
        ph: (run.position_error[ph], run.attitude_error[ph])
        for ph in PHASES
        if ph in run.position_error and run.position_error[ph].n
    }


def phase_summary(per_trial: Sequence[dict[str, tuple[ErrorStats, ErrorStats]]]) -> dict[str, dict[str, float | None]]:
    """Per phase, the position (mm) and attitude (deg) RMS errors pooled over trials (phase_stats of each)."""
    out = {}
    for ph in PHASES:
        parts = [s[ph] for s in per_trial if ph in s]
        if parts:
            pos, att = pool(p for p, _ in parts), pool(a for _, a in parts)
            out[ph] = {"rms_position_mm": num(pos.rms), "rms_attitude_deg": num(att.rms), "n": pos.n}
    return out


def phase_lines(before: dict, after: dict, judged: bool = True) -> list[str]:
    """The error per phase before -> after (pooled over the trials), and the error as the fit judges it: each sample
    weighed by how well a correct model predicts it (the replicas), so that a landing which tumbles weighs little and
    its error may rise while the judged error falls (said so where it does); ``judged=False``: the table alone. The
    lines calibrate and fit print under their before -> after."""
    b, a = before.get("per_phase") or {}, after.get("per_phase") or {}
    rows = [ph for ph in PHASES if ph in b and ph in a]
    if not rows:
        return []

    def arrow(x: float | None, y: float | None, d: int) -> str:
        return f"{x:.{d}f} -> {y:.{d}f}" if x is not None and y is not None else "-"

    out = ["", f"{'phase':<18}{'position mm':>20}{'attitude deg':>18}   (RMS over the trials, before -> after)"]
    for ph in rows:
        pos = arrow(b[ph]["rms_position_mm"], a[ph]["rms_position_mm"], 1)
        out.append(f"{ph:<18}{pos:>20}{arrow(b[ph]['rms_attitude_deg'], a[ph]['rms_attitude_deg'], 2):>18}")
    if judged and "weighted_position_mm" in before and "weighted_position_mm" in after:
        weighed = (
            f"{before['weighted_position_mm']:.1f} -> {after['weighted_position_mm']:.1f} mm, "
            f"{before['weighted_attitude_deg']:.2f} -> {after['weighted_attitude_deg']:.2f} deg"
        )
        worse = [
            ph
            for ph in rows
            if None not in (b[ph]["rms_attitude_deg"], a[ph]["rms_attitude_deg"])
            and a[ph]["rms_attitude_deg"] > 1.1 * b[ph]["rms_attitude_deg"]
        ]
        why = (
            f"; the attitude error rises in {', '.join(worse)}, where a landing that tumbles weighs little"
            if worse
            else ""
        )
        out.append(
            f"as the fit judges it (each sample against how well a correct model predicts it, from replicas of the "
            f"trials): {weighed}{why}"
        )
    return out


def error_summary(replays: Sequence[Replay]) -> dict:
    """{"restart", "rms_position_mm", "rms_attitude_deg", "n"} of the replays pooled: the before/after error every command reports."""
    pos, att = pooled_errors(replays)
    restarts = sorted({r.restart for r in replays})
    return {
        "restart": restarts[0] if len(restarts) == 1 else ",".join(restarts),
        "rms_position_mm": num(pos.rms),
        "rms_attitude_deg": num(att.rms),
        "n": pos.n,
    }


def less_text(fall: float) -> str:
    """A relative fall of an error in words, the one way every command says it: '56% less', or '16% more' for a rise."""
    return f"{fall:.0%} less" if fall >= 0 else f"{-fall:.0%} more"


def error_text(summary: dict) -> str:
    """'12.3 mm, 0.45 deg RMS (restart: hops)': the one way every command prints an output error (with
    ', rotor speed 58 rpm' before the restart where the summary has the rotor speed's, rms_rotor_rpm)."""
    p, a = summary.get("rms_position_mm"), summary.get("rms_attitude_deg")
    p = math.nan if p is None else p
    a = math.nan if a is None else a
    r = summary.get("rms_rotor_rpm")
    rotor = f", rotor speed {r:.0f} rpm" if r is not None else ""
    return f"{p:.1f} mm, {a:.2f} deg RMS{rotor} (restart: {summary.get('restart')})"
