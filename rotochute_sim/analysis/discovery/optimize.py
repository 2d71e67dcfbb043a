"""Fitting by output error: the model with candidate terms simulated through the trials, least squares on the motion.

The error vector is what ``residuals.output_error`` weighs of the model's replay through each
trial (rotochute_sim.analysis.replay, under the diagnosis' restart policy): simulated minus
measured position in mm and attitude at 10 mm per degree on a 10 ms grid, each sample
down-weighted by its predictability floor. The errors reported beside it are the replay's own
(as compare prints them). ``fit`` minimises it with scipy.optimize.least_squares (trust-region
reflective: the bounds of each constant are kept, solved in units of each parameter's size), with a
forward-difference Jacobian whose columns are independent model runs spread over the cores
(``parallel_map``). Uncertainty comes from the Jacobian at the solution, inflated for the
error's correlation from sample to sample (the samples are not independent: a model error
lasts). Everything a worker needs (trials, measured poses, noise floors) is written once to
a context file that each worker reads once.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from rotochute_sim.analysis import residuals as R
from rotochute_sim.analysis.channels import ErrorStats, num, pool
from rotochute_sim.analysis.discovery.candidates import Candidate, Term, build
from rotochute_sim.analysis.discovery.context import Context, _context, release, share  # noqa: F401 (re-exported)
from rotochute_sim.analysis.parallel import parallel_map, travels
from rotochute_sim.analysis.replay import Replay, phase_stats, replay, replay_cost
from rotochute_sim.errors import ModelDiverged, UserError
from rotochute_sim.model.vehicle import Model

#: forward-difference step, as a share of each parameter's scale
DIFF_STEP = 0.05
#: least_squares stops when a step lowers the cost (half the sum of squares) by less than FTOL of it (0.1 % of the
#: RMS error: far inside what a trial more or less moves it) or moves the values by less than XTOL of their size
FTOL, XTOL = 2e-3, 1e-3
#: a fit held to a calibration is refitted at the noise level of its end while that differs from the level its prior
#: rows were weighed at by more than this share, at most PRIOR_LEVEL_ROUNDS times
PRIOR_LEVEL_RTOL, PRIOR_LEVEL_ROUNDS = 0.1, 3
#: judged replays a search keeps (Context.memo; a few hundred kB each): about a whole search's
MEMO_SIZE = 4000
#: a screen's further steps on its first Jacobian while its error falls but stays above the error without the new
#: term: on the demo's two recordings (2026-12-25) every candidate of the second step started at 73-190 mm above
#: the 61.9 mm the thrust constant had left, its one step fell short (climb inflow 98.2 -> 73.2 mm), and the search
#: stopped there
CHORD_STEPS = 2


@dataclass
class TrialError:
    """One trial's replay judged: the weighted output error (what decides) and the replay's own error statistics."""

    oe: R.OutputError
    position: ErrorStats
    attitude: ErrorStats
    rotor: ErrorStats | None = None  # the replay's rotor speed error (rpm) where the trial measures it
    #: per phase (analysis.phases names) the replay's position (mm) and attitude (deg) error statistics
    phases: dict[str, tuple[ErrorStats, ErrorStats]] = field(default_factory=dict)

    @classmethod
    def of(cls, run: Replay, floor: R.NoiseFloor | None, grid_dt: float = 0.01) -> TrialError:
        """From a replay and the trial's noise floor."""
        oe = R.trial_output_error(run, grid_dt, floor)
        rotor = run.errors[R.ROTOR_CHANNEL]["all"] if oe.rms_rotor_rpm is not None else None
        return cls(oe, run.position_error["all"], run.attitude_error["all"], rotor, phase_stats(run))


def trial_error(model: Model, ctx: Context, i: int) -> TrialError | None:
    """Trial i replayed with the model, judged (None if the model cannot run it)."""
    try:
        return TrialError.of(replay(model, ctx.measured[i], ctx.restart), ctx.floors[i], ctx.grid_dt)
    except (UserError, ModelDiverged):  # values the model cannot run with: charged as a diverged run
        return None


def _task(job: tuple[str, Model, tuple[int, ...]]) -> list[TrialError | None]:
    path, model, idx = job
    ctx = _context(path)
    return [trial_error(model, ctx, i) for i in idx]


def evaluate(ctx: Context, jobs: Sequence[tuple[Model, Sequence[int]]], workers: int | None = None) -> list[list]:
    """Per-trial errors of several (model, trial indices) jobs, spread over the cores (in this process where a model
    cannot go to the workers: parallel.travels, e.g. an effect holding a lambda or defined in a notebook)."""
    n = [replay_cost(m) for m in ctx.measured]
    # a model's parameters always travel: its effects are what may not (checked alone: a model pickles in 0.4 ms)
    if any(not travels(m.effects, m.effects) for m in {id(m): m for m, _ in jobs}.values() if m.effects):
        workers = 1
    jobs = [(ctx.path, m, tuple(idx)) for m, idx in jobs]
    return parallel_map(_task, jobs, workers=workers, cost=lambda j: sum(n[i] for i in j[2]))


#: a block (phase x channel) whose error is this small (mm; 1 deg = 10 mm) is at the predictability floor: its
#: weight in a balanced error stops growing there (residuals.SIGMA_PREDICT_MM)
BALANCE_FLOOR_MM = R.SIGMA_PREDICT_MM


@dataclass(frozen=True)
class BlockBalance:
    """Weights per (phase, output channel) block making each block's error count against its own level.

    The output-error method with an estimated noise covariance (Klein & Morelli 2006, sec. 6.2, the
    relaxation algorithm): each block's residual is estimated from the current model's errors and the
    error is weighted by its inverse, so a fall from 10 to 3 deg of yaw in flight counts as much as a
    fall from 100 to 30 mm of range, and one chaotic block (a landing that tips one way instead of the
    other) does not drown the rest. Each block is one unit whatever its length: weighed by its summed
    squares, not its mean square, so the half second of a hop's climb counts as much as three seconds
    at rest (a block's samples are not independent evidence: its error is one smooth curve). Measured
    2026-12-24 on the mismatch world's short trials: with the mean square, a yaw torque at half its
    typical size (c_q 1e-9) cut the balanced error by 0.6 % and was left out; weighed per block it is
    found (c_q 5.1e-10). Scaled so the balanced error of the reference equals its own weighted error in
    mm.
    """

    w: np.ndarray  # (len(PHASES), R.n_output()) weight per block (1/mm, times the scale)

    @classmethod
    def of(cls, ref: Errors) -> BlockBalance:
        """The balance estimated from a reference's errors (blocks pooled over trials)."""
        ss, n = ref.block_squares()
        # each block one unit at the reference: 1 / sqrt(its summed squares), its mean square floored at the
        # predictability floor (a block at noise weighs as one at the floor); a block without samples weighs nothing
        den = np.sqrt(np.maximum(ss, n * BALANCE_FLOOR_MM**2))
        w = np.divide(1.0, den, out=np.zeros_like(den), where=n > 0)
        tot, bal = float(ss.sum()), float((ss * w**2).sum())
        return cls(w * (math.sqrt(tot / bal) if bal > 0 else 1.0))


@dataclass
class Errors:
    """Errors pooled over some trials: the weighted vector that decides, and the replays' RMS (mm, deg)."""

    per_trial: list[TrialError | None]
    sizes: list[int]
    balance: BlockBalance | None = None  # block weights of the vector that decides (None: all blocks alike)

    @classmethod
    def of_replays(cls, runs: Sequence[Replay], floors: Sequence[R.NoiseFloor | None]) -> Errors:
        """The errors of the trials' replays (the model as given), each judged against its noise floor."""
        per = [TrialError.of(r, f) for r, f in zip(runs, floors)]
        return cls(per, [len(e.oe.vector) for e in per])

    def weights(self) -> np.ndarray:
        """The balance's weight of each element of ``vector`` (ones without a balance or for a diverged trial)."""
        parts = []
        for e, n in zip(self.per_trial, self.sizes):
            if self.balance is None or e is None or e.oe.phase is None:
                parts.append(np.ones(n))
            else:
                parts.append(self.balance.w[e.oe.phase].ravel())
        return np.concatenate(parts) if parts else np.zeros(0)

    def weighted(self) -> np.ndarray:
        """Predictability-weighted error samples of all trials (mm, 10 mm per deg, R.MM_PER_RPM mm per rpm); a
        diverged trial counts 1 m on every pose element (its rotor speed nothing more)."""
        return np.concatenate(
            [e.oe.vector if e is not None else R.diverged_vector(n) for e, n in zip(self.per_trial, self.sizes)]
        )

    def counted(self) -> np.ndarray:
        """Like ``vector``: True where an element is a measurement (a rotor speed the trial does not measure: not)."""
        return np.concatenate(
            [
                e.oe.counted() if e is not None else R.diverged_vector(n) != 0.0
                for e, n in zip(self.per_trial, self.sizes)
            ]
        )

    @property
    def vector(self) -> np.ndarray:
        """The error vector that decides: the weighted samples times the block balance (if any)."""
        v = self.weighted()
        return v * self.weights() if self.balance is not None else v

    def block_squares(self) -> tuple[np.ndarray, np.ndarray]:
        """Summed squares of the predictability-weighted error per (phase, channel) block, pooled over the trials
        that ran (mm^2, (10 mm per deg)^2, (R.MM_PER_RPM mm per rpm)^2), and the count of measured samples of
        each: two (len(PHASES), R.n_output()) arrays."""
        k = R.n_output()
        ss = np.zeros((len(R.PHASES), k))
        n = np.zeros((len(R.PHASES), k))
        for e in self.per_trial:
            if e is None or e.oe.phase is None:
                continue
            np.add.at(ss, e.oe.phase, e.oe.vector.reshape(-1, k) ** 2)
            np.add.at(n, e.oe.phase, e.oe.counted().reshape(-1, k).astype(float))
        return ss, n

    def block_rms(self) -> np.ndarray:
        """RMS of the predictability-weighted error per (phase, channel) block, pooled over trials:
        (len(PHASES), R.n_output()), position in mm, attitude in deg, rotor speed in rpm (NaN where a block has no
        measured sample)."""
        ss, n = self.block_squares()
        return np.sqrt(ss / np.where(n > 0, n, np.nan)) / R.CHANNEL_MM[: ss.shape[1]]

    def pooled(self) -> R.OutputError:
        """The trials' output errors pooled (residuals.pooled_output_error) over those that ran."""
        return R.pooled_output_error([e.oe for e in self.per_trial if e is not None])

    def with_balance(self, balance: BlockBalance | None) -> Errors:
        """The same errors judged under another block balance."""
        return Errors(self.per_trial, self.sizes, balance)

    def summary(self) -> dict[str, Any]:
        """rms_position_mm, rms_attitude_deg as the replays give them (compare's numbers), and the weighted ones;
        where the trials measure the rotor speed, rms_rotor_rpm and weighted_rotor_rpm too."""
        ok = [e for e in self.per_trial if e is not None]
        pos, att = pool(e.position for e in ok), pool(e.attitude for e in ok)
        v = self.weighted().reshape(-1, R.n_output())
        out = {
            "rms_position_mm": num(pos.rms),
            "rms_attitude_deg": num(att.rms),
            "n": pos.n,
            "weighted_position_mm": round(float(np.sqrt(np.mean(np.sum(v[:, :3] ** 2, axis=1)))), 3),
            "weighted_attitude_deg": round(float(np.sqrt(np.mean(np.sum((v[:, 3:6] / 10.0) ** 2, axis=1)))), 3),
        }
        rot = [e for e in ok if e.rotor is not None and e.rotor.n]
        if rot:
            mr = self.counted().reshape(-1, v.shape[1])[:, 6]
            out["rms_rotor_rpm"] = num(pool(e.rotor for e in rot).rms)
            out["weighted_rotor_rpm"] = round(float(np.sqrt(np.mean(v[mr, 6] ** 2))) / R.MM_PER_RPM, 3)
        if len(ok) < len(self.per_trial):
            out["diverged_trials"] = len(self.per_trial) - len(ok)
        return out

    @property
    def cost(self) -> float:
        """Combined error that decides, mm: sqrt(position^2 + (10 mm/deg x attitude)^2 + (R.MM_PER_RPM x rotor
        speed)^2) per sample (the rotor where measured), block-balanced if set."""
        return combined_rms(self.vector)


def combined_rms(v: np.ndarray) -> float:
    """RMS over samples of an error vector's combined error (mm): every output channel of a sample together
    (R.n_output() per sample), as Errors.cost judges it."""
    if v.size == 0:  # no sample compared: an RMS of nothing is no error of zero (and NaN must not leave here)
        raise ValueError("combined_rms: an empty error vector (no trial samples to judge)")
    e = v.reshape(-1, R.n_output())
    return float(math.sqrt(np.mean(np.sum(e**2, axis=1))))


@dataclass
class FitOutcome:
    """A least-squares fit of some terms by output error: values (SI), 1-sigma, correlations, errors, Jacobian."""

    terms: list[Term]
    names: list[str]
    x: np.ndarray
    sigma: np.ndarray
    corr: np.ndarray
    at_bound: list[str]
    errors: Errors
    jac: np.ndarray
    nfev: int
    rows: list[slice] = field(default_factory=list)  # the rows of each trial in the error vector / Jacobian
    prior_level: float = 0.0  # the noise level (mm) a calibration's rows were weighed at (0: no prior)

    @property
    def cost(self) -> float:
        """Combined output error after the fit, mm."""
        return self.errors.cost

    @property
    def covariance(self) -> np.ndarray:
        """The values' covariance (SI): the correlations scaled by the 1-sigmas."""
        return self.corr * np.outer(self.sigma, self.sigma)

    def values(self) -> list[tuple[Candidate, dict[str, float]]]:
        """Fitted values per candidate: (candidate, {parameter: SI value})."""
        return [(t.candidate, t.as_dict()) for t in self.terms]


class Problem:
    """The output error of a base model plus candidate terms with free values x (SI, concatenated); with a prior, a
    calibration's 1-sigma of some of the model's constants (``prior_rows``)."""

    prior_mu = prior_sd = np.zeros(0)  # calibrated value and 1-sigma per value (SI; inf: no prior)

    def __init__(
        self,
        ctx: Context,
        base: Model,
        cands: Sequence[Candidate],
        sizes: Sequence[int],
        balance: BlockBalance | None = None,
        prior: Mapping[str, float] | None = None,
    ):
        self.ctx, self.base, self.cands, self.balance = ctx, base, list(cands), balance
        self.sizes = list(sizes)
        self.splits = np.cumsum([len(c.params) for c in self.cands])[:-1]
        self.lower = np.concatenate([c.lower for c in self.cands]) if self.cands else np.zeros(0)
        self.upper = np.concatenate([c.upper for c in self.cands]) if self.cands else np.zeros(0)
        self.scale = np.concatenate([c.scale for c in self.cands]) if self.cands else np.zeros(0)
        self.names = [n for c in self.cands for n in c.labels()]
        # a constant a calibration gave a 1-sigma to (prior): its calibrated value (the base model's) and that sigma
        neutral = np.concatenate([c.neutral for c in self.cands]) if self.cands else np.zeros(0)
        known = [c.kind == "parameter" for c in self.cands for _ in c.params]
        sd = [float(prior.get(n, 0.0)) if (prior and k) else 0.0 for n, k in zip(self.names, known)]
        self.prior_sd = np.array([s if math.isfinite(s) and s > 0 else np.inf for s in sd])
        self.prior_mu = neutral

    @property
    def has_prior(self) -> bool:
        """Some of the values have a calibration's 1-sigma around the base model's value."""
        return bool(np.any(np.isfinite(self.prior_sd)))

    def prior_rows(self, x: np.ndarray, level: float) -> np.ndarray:
        """The calibration as measurements: (x - calibrated) / sigma times the error's noise level (mm), one row per
        value with a prior (the posterior of the calibration's trials, Gaussian, each constant on its own)."""
        m = np.isfinite(self.prior_sd)
        return level * (np.asarray(x, float)[m] - self.prior_mu[m]) / self.prior_sd[m]

    def prior_jac(self, level: float) -> np.ndarray:
        """d prior_rows / dx: (rows with a prior, values)."""
        m = np.isfinite(self.prior_sd)
        return (level * np.eye(len(self.prior_sd)) / np.where(m, self.prior_sd, 1.0)[:, None])[m]

    def terms(self, x: np.ndarray) -> list[Term]:
        """The candidates with the values x."""
        return [Term(c, v) for c, v in zip(self.cands, np.split(np.asarray(x, float), self.splits))]

    def model(self, x: np.ndarray) -> Model:
        """The base model with every term applied at x."""
        return build(self.base, self.terms(x))

    def errors(self, xs: Sequence[np.ndarray], idx: Sequence[Sequence[int]] | None = None) -> list[Errors]:
        """Output errors at several x (each on all trials, or on idx[k]), in parallel (``judge``)."""
        n = len(self.ctx.measured)
        return judge([(self, x, ii) for x, ii in zip(xs, idx or [range(n)] * len(xs))])


def judge(points: Sequence[tuple[Problem, np.ndarray, Sequence[int]]]) -> list[Errors]:
    """Output errors of several problems (of one context), each at its x on its trials, in one parallel batch; a
    (model, x, trial) already judged in this search is taken from the context's memo, not replayed."""
    if not points:
        return []
    memo = points[0][0].ctx.memo
    if len(memo) > MEMO_SIZE:
        memo.clear()
    keys = []
    # one job per (x, trial) not yet judged: a single x (the point a fit steps from) spreads over the cores too
    todo: dict[tuple, tuple[Model | None, int]] = {}
    for prob, x, ii in points:
        memo.setdefault(("base", id(prob.base)), prob.base)  # holds the base: its id stays its own in the keys
        names = tuple(c.name for c in prob.cands)
        kk = [(id(prob.base), names, np.asarray(x, float).tobytes(), i) for i in ii]
        keys.append(kk)
        new = [(k, i) for k, i in zip(kk, ii) if k not in memo and k not in todo]
        if not new:
            continue
        try:
            m = prob.model(x)
        except UserError:  # a value the parameters refuse (e.g. a non-physical inertia): charged as diverged
            m = None
        for k, i in new:
            todo[k] = (m, i)
    ok = [(k, m, i) for k, (m, i) in todo.items() if m is not None]
    for (k, _m, _i), res in zip(ok, evaluate(points[0][0].ctx, [(m, (i,)) for _k, m, i in ok])):
        memo[k] = res[0]
    for k, (m, _i) in todo.items():
        if m is None:
            memo[k] = None
    return [
        Errors([memo[k] for k in kk], [prob.sizes[i] for i in ii], prob.balance)
        for (prob, _x, ii), kk in zip(points, keys)
    ]


def _bounded(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """x inside the open box (least_squares needs a start strictly inside finite bounds)."""
    span = np.where(np.isfinite(hi - lo), hi - lo, np.abs(x) + 1.0)
    eps = 1e-6 * span
    return np.clip(x, lo + eps, hi - eps)


def noise_level(e: Errors, sizes: Sequence[int], p: int) -> float:
    """The error's noise per element (mm) as a fit of p values leaves it: RMS over the measured elements (less p
    degrees of freedom), inflated for the samples' correlation (``_inflation``)."""
    dof = max(int(np.count_nonzero(e.counted())) - p, 1)  # the measured elements (no unmeasured rotor speed)
    return math.sqrt(float(e.vector @ e.vector) / dof) * _inflation(e.vector, sizes)


def _inflation(v: np.ndarray, sizes: Sequence[int]) -> float:
    """sqrt((1 + rho) / (1 - rho)), rho the lag-one correlation of the residual samples (R.n_output() channels
    each; a correlated error carries fewer independent samples than it has)."""
    k = R.n_output()
    e = v.reshape(-1, k) if v.size % k == 0 else v[:, None]
    num = float(np.sum(e[1:] * e[:-1]))
    den = float(np.sum(e * e)) or 1.0
    rho = float(np.clip(num / den, 0.0, 0.98))
    return math.sqrt((1.0 + rho) / (1.0 - rho))


def fit(
    problem: Problem,
    x0: np.ndarray,
    max_nfev: int = 8,
    say: Callable[[str], None] | None = None,
    on_eval: Callable[[np.ndarray, Errors], None] | None = None,
) -> FitOutcome:
    """Least squares of the output error over the terms' values from x0 (SI), bounded; sigma from the Jacobian.
    ``on_eval(x, errors)`` is told of every point the trust region evaluates (not the Jacobian's)."""
    lo, hi, sc = problem.lower, problem.upper, problem.scale

    def at(x: np.ndarray) -> Errors:
        return problem.errors([x])[0]  # a point seen before comes from the search's memo

    level = 0.0  # the calibration's rows (Problem.prior_rows) weigh at the error's noise level at the start

    def fun(x: np.ndarray) -> np.ndarray:
        e = at(x)
        if say:
            say(f"  error {e.cost:8.2f} mm  " + ", ".join(f"{n}={v:.4g}" for n, v in zip(problem.names, x)))
        if on_eval:
            on_eval(x, e)
        return np.concatenate([e.vector, problem.prior_rows(x, level)]) if level else e.vector

    def data_jac(x: np.ndarray) -> np.ndarray:
        f0 = at(x).vector
        steps = DIFF_STEP * sc
        steps = np.where(x + steps > hi, -steps, steps)  # stay inside the bounds
        cols = [x + np.eye(len(x))[j] * steps[j] for j in range(len(x))]
        errs = problem.errors(cols)
        return np.stack([(e.vector - f0) / s for e, s in zip(errs, steps)], axis=1)

    def jac(x: np.ndarray) -> np.ndarray:
        J = data_jac(x)
        return np.concatenate([J, problem.prior_jac(level)]) if level else J

    x0 = _bounded(np.asarray(x0, float), lo, hi)
    if len(x0) == 0:
        e = at(x0)
        return FitOutcome([], [], x0, x0, np.zeros((0, 0)), [], e, np.zeros((len(e.vector), 0)), 1, _rows(e))
    if problem.has_prior:
        level = noise_level(at(x0), problem.sizes, len(x0))

    # solved in units of each value's scale (z = x / scale), not with x_scale: scipy's xtol test compares the step
    # with the values' norm, both in SI, which the largest SI value sets (contact.k1n ~ 450 N/m: any step that moved
    # it by under 0.45 N/m counted as converged, however far the others moved; calibrate ended at 6 evaluations)
    def solve(z0: np.ndarray) -> Any:
        return least_squares(
            lambda z: fun(z * sc),
            z0,
            jac=lambda z: jac(z * sc) * sc,
            bounds=(lo / sc, hi / sc),
            method="trf",
            max_nfev=max_nfev,
            ftol=FTOL,
            xtol=XTOL,
        )

    res = solve(x0 / sc)
    x = res.x * sc
    e = at(x)
    # the calibration weighs at the noise the data leave at the solution, as the folds weigh it (the posterior's): the
    # start's error still holds the misfit the fit removes, and a prior weighed at it counts (start / end)^2 times
    # too much. Refitted from the end at the end's level while the two differ by more than PRIOR_LEVEL_RTOL
    nfev = int(res.nfev)
    for _ in range(PRIOR_LEVEL_ROUNDS if level else 0):
        now = noise_level(e, problem.sizes, len(x0))
        if abs(now / level - 1.0) <= PRIOR_LEVEL_RTOL:
            break
        level = now
        res = solve(_bounded(x, lo, hi) / sc)
        x, nfev = res.x * sc, nfev + int(res.nfev)
        e = at(x)
    J = res.jac[: len(e.vector)] / sc if res.jac is not None else data_jac(x)
    p = J.shape[1]
    s2 = noise_level(e, problem.sizes, p) ** 2
    # in units of each value's scale: unscaled, pinv's cut-off drops the directions of large-valued constants
    # (contact.k1n ~ 200 N/m next to a thrust coefficient ~ 4e-4 N/rpm) and reports them known to 0 %; with a
    # calibration, its information joins the data's (the posterior's covariance)
    Js = np.concatenate([J, problem.prior_jac(math.sqrt(s2))]) * sc if problem.has_prior else J * sc
    cov = np.linalg.pinv(Js.T @ Js) * np.outer(sc, sc) * s2
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    d = np.where(sd > 0, sd, 1.0)
    corr = cov / np.outer(d, d)
    span = hi - lo
    at_b = [
        n
        for n, xi, a, b, s in zip(problem.names, x, lo, hi, span)
        if np.isfinite(s) and (xi - a < 1e-3 * s or b - xi < 1e-3 * s)
    ]
    return FitOutcome(problem.terms(x), problem.names, x, sd, corr, at_b, e, J, nfev, _rows(e), level)


def screen(problem: Problem, x0: np.ndarray, known: FitOutcome | None, current: Errors | None = None) -> FitOutcome:
    """A cheap joint fit for ranking: one bounded Gauss-Newton step on all values from x0, the Jacobian columns of
    the values already fitted taken from ``known`` (their last full fit), the new ones by forward differences;
    a step that does not lower the error is halved once; if nothing beats ``current`` (the error without the new
    candidate), the new candidate stays at its neutral values."""
    lo, hi, sc = problem.lower, problem.upper, problem.scale
    x0 = _bounded(np.asarray(x0, float), lo, hi)
    p_known = len(known.x) if known is not None else 0
    steps = DIFF_STEP * sc[p_known:]
    steps = np.where(x0[p_known:] + steps > hi[p_known:], -steps, steps)
    cols = [x0 + np.eye(len(x0))[p_known + j] * steps[j] for j in range(len(steps))]
    errs = problem.errors([x0] + cols)
    e0 = errs[0]
    f0 = e0.vector
    J_new = np.stack([(e.vector - f0) / s for e, s in zip(errs[1:], steps)], axis=1)
    J = np.concatenate([_rebalanced_jac(known, e0), J_new], axis=1) if p_known else J_new
    # the Gauss-Newton step in units of each value's scale (J * sc), back to SI by sc; a calibration's rows with it
    A, b = J, f0
    if problem.has_prior:
        level = noise_level(e0, problem.sizes, len(x0))
        A, b = np.concatenate([J, problem.prior_jac(level)]), np.concatenate([f0, problem.prior_rows(x0, level)])
    best_x, best_e, nfev = x0, e0, 1 + len(cols)
    # the step, halved once where it does not lower the error; while the error falls but stays above ``current``
    # (a start that counts the new term on top of what the known ones already took of it), up to CHORD_STEPS more
    # steps from where it got, on the same Jacobian (the chord method: no new columns)
    for k in range(1 + CHORD_STEPS):
        if k:
            b = best_e.vector
            if problem.has_prior:
                b = np.concatenate([b, problem.prior_rows(best_x, level)])
        d, *_ = np.linalg.lstsq(A * sc, -b, rcond=None)
        moved = False
        for frac in (1.0, 0.5):
            x1 = np.clip(best_x + frac * d * sc, lo, hi)
            e1 = problem.errors([x1])[0]
            nfev += 1
            if e1.cost < best_e.cost:
                best_x, best_e, moved = x1, e1, True
                break
        if not moved or current is None or best_e.cost < current.cost:
            break
    if current is not None and current.cost <= best_e.cost and problem.cands:
        p_new = len(problem.cands[-1].params)
        best_x = np.concatenate([x0[: len(x0) - p_new], problem.cands[-1].neutral])
        best_e = current
    n = len(x0)
    return FitOutcome(
        problem.terms(best_x),
        problem.names,
        best_x,
        np.full(n, np.nan),
        np.eye(n),
        [],
        best_e,
        J,
        nfev,
        _rows(best_e),
    )


def _rebalanced_jac(known: FitOutcome, now: Errors) -> np.ndarray:
    """The known fit's Jacobian with its rows re-weighted from the balance it was computed under to now's."""
    w_old, w_new = known.errors.weights(), now.weights()
    if known.errors.balance is now.balance or len(w_old) != len(w_new):
        return known.jac
    return known.jac * (w_new / w_old)[:, None]


def _rows(e: Errors) -> list[slice]:
    out, i = [], 0
    for n in e.sizes:
        out.append(slice(i, i + n))
        i += n
    return out


def leave_one_out(problem: Problem, fo: FitOutcome, free: slice | None = None) -> Errors:
    """Each trial's error with the values fitted to the other trials (one Gauss-Newton step from the joint fit on
    the others' rows of the Jacobian, kept in the bounds), the held-out trials simulated; pooled.

    ``free``: only these values are refitted in each fold (the others stay at the joint fit): does a new term,
    fitted without a trial, predict it, given the terms already accepted."""
    n = len(problem.ctx.measured)
    if len(fo.x) == 0 or n < 2:
        return fo.errors
    f = fo.errors.vector
    cols = np.arange(len(fo.x))[free] if free is not None else np.arange(len(fo.x))
    # a calibration's rows join each fold's step (its trials are none of these)
    level = noise_level(fo.errors, problem.sizes, len(fo.x)) if problem.has_prior else 0.0
    P, r = problem.prior_jac(level)[:, cols], problem.prior_rows(fo.x, level)
    xs = []
    for i in range(n):
        keep = np.ones(len(f), bool)
        keep[fo.rows[i]] = False
        d = np.zeros(len(fo.x))
        A, b = np.concatenate([fo.jac[keep][:, cols], P]), np.concatenate([f[keep], r])
        d[cols], *_ = np.linalg.lstsq(A, -b, rcond=None)
        xs.append(np.clip(fo.x + d, problem.lower, problem.upper))
    errs = problem.errors(xs, [[i] for i in range(n)])
    return Errors([e.per_trial[0] for e in errs], [problem.sizes[i] for i in range(n)], problem.balance)
