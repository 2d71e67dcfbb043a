"""Fit (``rotochute fit TRIAL ... --effect E [--effect E2 ...] [--free PARAM ...]``): add effects (or free parameters) and fit all trials jointly.

Least squares (scipy.optimize.least_squares, finite-difference Jacobian) on the output
error of the model's replay through the trials (rotochute_sim.analysis.replay, restart policy
``landings`` by default): simulated minus measured mass-center position (mm) and attitude
(deg, counted as 10 mm) on a 100 Hz grid, weighted by the noise floors of replicas of the
trials. Before and after are reported as compare reports them under the same policy. The
effect's parameters start from their fit to the residual loads (rotochute_sim.analysis.residuals),
so few iterations are needed. Every fitted value stays within its plausible range (a constant's
``range`` in params/, else the bounds discovery gives it; an effect's declared ``bounds``): a start
outside is moved to the nearest edge with a warning; a fit that leaves the ranges is fitted again
within them, and an end at an edge is warned of (the data want more than the range allows: the
range or the model is wrong). Reports before/after (and the weighted error per channel), fitted values with 95 % confidence intervals (from the Jacobian at the
optimum) and warnings where a parameter is not identifiable from the data.
"""

from __future__ import annotations

import time
from collections.abc import Collection, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.optimize import least_squares

from rotochute_sim.analysis import residuals as R
from rotochute_sim.analysis.channels import CHANNEL
from rotochute_sim.analysis.discovery.candidates import effect_candidate, parameter_candidate
from rotochute_sim.analysis.discovery.optimize import FTOL, XTOL
from rotochute_sim.analysis.parallel import one_blas_thread, parallel_map, travels
from rotochute_sim.analysis.replay import (
    DEFAULT_RESTART,
    Replay,
    error_summary,
    error_text,
    less_text,
    measure,
    phase_lines,
    phase_stats,
    phase_summary,
    replay,
    replay_cost,
    replay_trials,
)
from rotochute_sim.effects import moves_motor
from rotochute_sim.errors import UserError
from rotochute_sim.model.params import get_param, in_file_unit, set_param, write_overlay
from rotochute_sim.model.vehicle import Model

if TYPE_CHECKING:  # pragma: no cover - pandas and matplotlib are imported only when a table or figure is asked for
    import pandas as pd
    from matplotlib.figure import Figure


class FitError(UserError):
    """A fit cannot be set up (unknown effect or parameter, nothing to fit)."""


@dataclass
class FitResult:
    """Fitted values (SI), intervals, before/after output errors and warnings."""

    effect: str | None
    params: dict[str, float]
    ci95: dict[str, float]
    before: dict[str, Any]
    after: dict[str, Any]
    reduction: float  # relative fall of the noise-floor weighted position error (what the fit minimises)
    reduction_attitude: float  # ... of the weighted attitude error
    warnings: list[str]
    history: list[float] = field(default_factory=list)
    seconds: float = 0.0
    effect_values: dict[str, float] = field(default_factory=dict)
    free_values: dict[str, float] = field(default_factory=dict)
    restart: str = DEFAULT_RESTART["fit"]
    #: {"params": names (free ``section.key``, effect ``effects.NAME.param``), "matrix": SI covariance}
    covariance: dict[str, Any] | None = None
    #: per model evaluation: the replay's RMS error pooled and per trial {"position_mm", "attitude_deg", "trials": {name: [mm, deg]}}
    history_detail: list[dict[str, Any]] = field(default_factory=list)
    #: the fitted model (effect with its fitted values, free parameters set): ready for compare, simulate, a node
    model: Model | None = field(default=None, repr=False)
    #: each fitted effect's values by its own parameter names (SI), in fit order: what an overlay's effects: holds
    effects_fitted: dict[str, dict[str, float]] = field(default_factory=dict)
    #: the fitted effects that are library effects (an overlay can name them; a user file's effect cannot be)
    library_fitted: tuple[str, ...] = ()

    @property
    def effect_in_library(self) -> bool:
        """Whether an effect was fitted and every fitted effect is a library effect (the overlay names them all)."""
        return bool(self.effects_fitted) and set(self.effects_fitted) <= set(self.library_fitted)

    def summary(self) -> str:
        """The text `rotochute fit` prints: before/after error, the weighted error per channel, fitted values, warnings."""
        return format_text(self)

    def to_dict(self) -> dict[str, Any]:
        """What `rotochute fit --json` prints (to_json)."""
        return self.to_json()

    def to_dataframe(self, table: str | None = None) -> pd.DataFrame:
        """A pandas DataFrame: 'params' (default; fitted SI values and 95 % half-widths), 'channels' or 'history'."""
        from rotochute_sim.analysis.tables import fit_frame

        return fit_frame(self, table)

    def plot(self) -> Figure:
        """A matplotlib Figure: the error per model evaluation and the weighted error per channel before and after."""
        from rotochute_sim.analysis.plots import fit_figure

        return fit_figure(self)

    def write_overlay(self, path: str | Path) -> Path:
        """Write the fitted values as a params overlay (each in its file's unit; a library effect under ``effects:``), as ``fit --out``."""
        if self.model is None:
            raise FitError("this fit result carries no model: nothing to write")
        effects = {n: v for n, v in self.effects_fitted.items() if n in self.library_fitted}
        write_overlay(
            path,
            self.free_values,
            effects=effects or None,
            P=self.model.params,
            comment=f"rotochute fit: {self.reduction:.0%} less weighted position error (restart: {self.restart})",
            covariance=overlay_covariance(self.covariance, written_effects=set(effects)),
        )
        return Path(path)

    def to_json(self) -> dict[str, Any]:
        """The --json document."""
        return {
            "effect": self.effect,
            "restart": self.restart,
            "params": self.params,
            "ci95": self.ci95,
            "before": self.before,
            "after": self.after,
            "reduction": round(self.reduction, 4),
            "reduction_attitude": round(self.reduction_attitude, 4),
            "reduction_unweighted": round(
                _reduction(self.before.get("rms_position_mm"), self.after.get("rms_position_mm")), 4
            ),
            "warnings": self.warnings,
            "history": [round(h, 3) for h in self.history],
            "seconds": round(self.seconds, 1),
            "covariance": self.covariance,
        }


def _is_param(P: Any, key: str) -> bool:
    if ".py:" in key or "." not in key:
        return False
    base = key.split("[")[0]
    try:
        P.entry(base)
        return True
    except UserError:
        return False


def _oe_dict(oe: R.OutputError, summary: dict[str, Any], runs: Sequence[Replay] = ()) -> dict[str, Any]:
    """residuals.judged_summary plus the weighted error per channel."""
    d = R.judged_summary(oe, summary, runs)
    d["per_channel"] = {k: round(v, 3) for k, v in oe.per_channel.items()}
    if runs:
        d["per_phase"] = phase_summary([phase_stats(r) for r in runs])
    return d


@one_blas_thread
def fit(
    trials: Sequence[Any],
    model: Model,
    effect: str | Sequence[str] | None = None,
    free: Sequence[str] = (),
    max_iter: int = 8,
    start: dict[str, float] | None = None,
    quiet: bool = False,
    restart: str = DEFAULT_RESTART["fit"],
) -> FitResult:
    """Fit effects' parameters and/or free model parameters to the trials by least squares on the output error.

    ``effect``: one effect (library name[:k=v], file.py:Class[:k=v], or a parameter name) or several; with several,
    an effect's parameters are named ``NAME.param`` in the result (one effect: ``param``)."""
    from rotochute_sim.effects import library_effects, load_effect

    t0 = time.time()
    say = (lambda m: None) if quiet else R.progress
    free, start = list(free), start or {}
    effs = []
    for spec in [effect] if isinstance(effect, str) else list(effect or ()):
        if _is_param(model.params, spec):
            free.append(spec)
        else:
            effs.append(load_effect(spec))
    seen = [e.name for e in effs]
    if len(set(seen)) < len(seen):
        raise FitError(f"effect {next(n for n in seen if seen.count(n) > 1)!r} given twice: name each effect once")
    if not effs and not free:
        raise FitError("nothing to fit: give --effect E and/or --free PARAM ...")
    for k in free:
        get_param(model.params, k)
    measured = [measure(tr, model) for tr in trials]
    runs0 = replay_trials(model, measured, restart)
    poses = [R.marker_pose(m) for m in measured]
    floors = R.noise_floors(model, measured, runs0, poses)
    oe0 = R.output_error(runs0, floors=floors)
    before = error_summary(runs0)
    say(f"fit: before: {error_text(before)}")
    names: list[str] = []
    x0: list[float] = []
    scale: list[float] = []
    loads = None  # the residual loads and the model's snapshots along the trials, once, if an effect starts there
    for eff in effs:
        cls = type(eff)
        prefix = f"{cls.name}." if len(effs) > 1 else ""  # several effects: their parameters by NAME.param
        given = {k: v for k, v in eff.p.items() if v != cls.params[k]}
        given.update({k: float(start[prefix + k]) for k in cls.params if prefix + k in start})
        if not given and moves_motor(cls):  # an effect on the motor has no load of its own: from its typical size
            given = {k: float(v) for k, v in (getattr(cls, "typical", {}) or {}).items()}
            say(f"fit: start from the typical size: {', '.join(f'{k}={v:.4g}' for k, v in given.items())}")
        if not given:  # start from the fit to the residual loads
            if loads is None:
                rs = R.prepare(measured, model, runs0, poses=poses)
                loads = (rs, [r.snapshots(model) for r in rs])
            reg = R.regress_effect(cls, *loads)
            given = reg.params
            say(f"fit: start from the residual loads: {', '.join(f'{k}={v:.4g}' for k, v in given.items())}")
        for k in cls.params:
            names.append(prefix + k)
            v = float(given.get(k, eff.p[k]))
            x0.append(v)
            scale.append(max(abs(v), 0.1 * R.param_scale(cls, k)))
    for k in free:
        v = get_param(model.params, k)
        names.append(k)
        x0.append(v)
        scale.append(abs(v) if v else 0.01)
    x0a, sc = np.array(x0), np.array(scale)
    lower, upper, reasons = _plausible(model, [type(e) for e in effs], free)
    warnings: list[str] = []
    outside = (x0a < lower) | (x0a > upper)
    for i in np.flatnonzero(outside):
        warnings.append(
            f"{names[i]} starts at {in_file_unit(model.params, names[i], x0a[i])}, outside its plausible range "
            f"{in_file_unit(model.params, names[i], lower[i], upper[i])} "
            f"({reasons[i]}): started at the nearest edge"
        )
        say(f"fit: warning: {warnings[-1]}")
    x0a = np.clip(x0a, lower, upper)
    n_eff = sum(len(type(e).params) for e in effs)
    history: list[float] = []
    detail: list[dict[str, Any]] = []
    job = _Evaluation(model, effs, names, n_eff, sc, measured, floors, restart, oe0.vector.size)
    build = job.build

    def record(z: np.ndarray, out: tuple[np.ndarray, dict[str, Any] | None]) -> np.ndarray:
        v, det = out
        if det is not None:
            detail.append(det)
        cost = float(np.sqrt(np.mean(v**2)))
        history.append(cost)
        say(
            f"fit: eval {len(history):3d}: error {cost:8.3f} (mm-equivalent RMS)  "
            + ", ".join(f"{n}={val:.4g}" for n, val in zip(names, z * sc))
        )
        return v

    best: dict[str, Any] = {}  # the replays of the lowest-cost point fun was asked for: where scipy ends

    def fun(z: np.ndarray) -> np.ndarray:
        # the point scipy steps from: its trials are independent replays, so they run over the cores too
        parts = [(z, i) for i in range(len(measured))]
        runs = (
            parallel_map(_replay_trial, parts, shared=job, cost=lambda p: replay_cost(measured[p[1]]))
            if travels
            else job.replays(z, range(len(measured)))
        )
        v = record(z, job.judged(runs))
        if runs is not None and all(r is not None for r in runs) and history[-1] < best.get("cost", np.inf):
            best.update(cost=history[-1], z=z.copy(), runs=runs)
        return v

    def jacobian_map(_f: Any, points: Iterable[np.ndarray]) -> list[np.ndarray]:
        # scipy's map for the forward differences (least_squares(workers=...)): each stepped
        # point is one replay of the trials, independent of the others, so they run over the
        # cores (parallel_map; the trials go to each worker once, not with every point);
        # job(z) is what fun computes, recorded here in scipy's order
        pts = list(points)
        outs = parallel_map(_evaluate, pts, shared=job) if travels else [job(z) for z in pts]
        return [record(z, out) for z, out in zip(pts, outs)]

    travels = _travels(job)

    def solve(z0: np.ndarray, bounded: bool) -> Any:
        return least_squares(
            fun,
            z0,
            method="trf",
            diff_step=0.03,
            max_nfev=max_iter * (len(names) + 1),
            x_scale=1.0,
            bounds=(lower / sc, upper / sc) if bounded else (-np.inf, np.inf),
            ftol=FTOL,
            xtol=XTOL,
            workers=jacobian_map,
        )

    def solve_within(z0: np.ndarray) -> Any:
        # the ranges bound the fit without steering it: scipy's bounded trust region scales each step by the
        # distance to the bounds even far inside them (another path, another end within FTOL), so the fit runs
        # free and is fitted again within the ranges, from the nearest point inside, only if it leaves them
        r = solve(z0, bounded=False)
        if np.any(r.x * sc < lower) or np.any(r.x * sc > upper):
            say("fit: the values left their plausible ranges: fitted again within them")
            r = solve(np.clip(r.x * sc, lower, upper) / sc, bounded=True)
        return r

    res = solve_within(x0a / sc)
    # the error of landing-dominated trials is rugged: a start from the residual loads (a foam's softening, say) can
    # lie in another valley than the effects' defaults. Where the fit ends worse than the model as given (the
    # effects at their defaults, the constants at their values), it is fitted again from there; the lower end is kept
    plain = np.clip(np.array([type(e).params[k] for e in effs for k in type(e).params] + x0[n_eff:]), lower, upper)
    cost0 = float(np.sqrt(np.mean(oe0.vector**2)))  # the model as given, judged as every evaluation (job.judged)
    if _cost(res) > cost0 and not np.allclose(plain, x0a):
        say(f"fit: ended at {_cost(res):.3f}, above the model as given ({cost0:.3f}): fitted again from there")
        again = solve_within(plain / sc)
        res = again if _cost(again) < _cost(res) else res
    if _cost(res) > cost0:
        warnings.append(
            f"the fit ended above the model as given ({_cost(res):.1f} against {cost0:.1f} mm-equivalent RMS, "
            "weighted): these changes do not explain these trials from where it started; fit what diagnose names "
            "together (its constants as well: --params of a calibration) or start from diagnose's values"
        )
    z = res.x
    vals = z * sc
    fitted = build(z)
    # scipy's trust region ends at the lowest-cost point it evaluated: its replays are those of the fitted model
    # (the same model from the same values), not replayed again
    runs1 = best["runs"] if np.array_equal(best.get("z"), z) else replay_trials(fitted, measured, restart)
    oe1 = R.output_error(runs1, floors=floors)
    after = error_summary(runs1)
    # confidence intervals from the Jacobian at the optimum
    J = res.jac
    dof = max(int(np.count_nonzero(oe0.counted())) - len(z), 1)  # measured elements (no unmeasured rotor speed)
    s2 = float(res.fun @ res.fun) / dof
    # "at an edge": within 1e-3 of the range's span (of the value's scale where one edge is open); an open edge never
    tol = 1e-3 * np.where(np.isfinite(upper - lower), upper - lower, sc)
    at_edge = (np.isfinite(lower) & (vals - lower <= tol)) | (np.isfinite(upper) & (upper - vals <= tol))
    for i in np.flatnonzero(at_edge):
        warnings.append(
            f"{names[i]} ended at the edge of its plausible range "
            f"({in_file_unit(model.params, names[i], lower[i], upper[i])}: {reasons[i]}): "
            "the data want more; check the range or the model"
        )
    ci = {}
    covariance = None
    try:
        JTJ = J.T @ J
        cov = np.linalg.pinv(JTJ) * s2
        sd = np.sqrt(np.clip(np.diag(cov), 0, None)) * sc
        cov_names = [f"effects.{type(e).name}.{k}" for e in effs for k in type(e).params]
        covariance = {
            "params": cov_names + names[n_eff:],
            "matrix": (cov * np.outer(sc, sc)).tolist(),  # z = value / scale, so cov(value) = cov(z) sc sc^T
            "source": "rotochute fit: s^2 (J^T J)^-1 at the optimum (Jacobian of the output error)",
            "trials": [tr.fingerprint() for tr in trials],
        }
        ci = {n: float(1.96 * s) for n, s in zip(names, sd)}
        d = np.sqrt(np.clip(np.diag(cov), 1e-300, None))
        corr = cov / np.outer(d, d)
        for i, n in enumerate(names):
            if np.linalg.norm(J[:, i]) < 1e-6 * max(np.linalg.norm(J), 1e-30):
                warnings.append(f"{n}: the trials do not depend on it (not identifiable from these data)")
            elif ci[n] > 0.5 * abs(vals[i]):
                warnings.append(f"{n}: poorly identified (95% interval +-{ci[n]:.3g} vs value {vals[i]:.3g})")
            for j in range(i + 1, len(names)):
                if abs(corr[i, j]) > 0.95:
                    warnings.append(
                        f"{n} and {names[j]} are correlated ({corr[i, j]:+.2f}): only a combination is identified"
                    )
    except np.linalg.LinAlgError:
        warnings.append("the Jacobian is singular: the parameters are not identifiable from these data")
    # the fall of what the fit minimises: the weighted error discounts what the model cannot predict even when
    # it is right (a bounce amplifying the start's uncertainty); the unweighted errors are reported beside it
    red = _reduction(oe0.rms_position_mm, oe1.rms_position_mm)
    red_a = _reduction(oe0.rms_attitude_deg, oe1.rms_attitude_deg)
    say(f"fit: after: {error_text(after)} (weighted position error {less_text(red)})")
    params = {n: float(v) for n, v in zip(names, vals)}
    names_fitted = {e.name for e in effs}
    fitted_effects = {
        e.name: {k: float(e.p[k]) for k in type(e).params} for e in fitted.effects if e.name in names_fitted
    }
    library = tuple(e.name for e in effs if library_effects().get(e.name) is type(e))
    return FitResult(
        "+".join(e.name for e in effs) or None,
        params,
        ci,
        _oe_dict(oe0, before, runs0),
        _oe_dict(oe1, after, runs1),
        red,
        red_a,
        warnings,
        history,
        time.time() - t0,
        {n: params[n] for n in names[:n_eff]},
        {n: params[n] for n in names[n_eff:]},
        restart,
        covariance,
        detail,
        model=fitted,
        effects_fitted=fitted_effects,
        library_fitted=library,
    )


def _plausible(model: Model, classes: Sequence[type], free: Sequence[str]) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Bounds of the fitted values (SI), in fit's order (each effect's parameters, then the free constants), and
    why: an effect's declared ``bounds`` (else none), a constant's ``range`` in params/ (as discovery bounds it,
    discovery.candidates)."""
    parts = [effect_candidate(c) for c in classes] + [parameter_candidate(k, model) for k in free]
    reasons = [c.range_reason or f"{c.name}'s declared bounds" for c in parts for _ in c.params]
    lower = np.concatenate([c.lower for c in parts]) if parts else np.zeros(0)
    upper = np.concatenate([c.upper for c in parts]) if parts else np.zeros(0)
    return lower, upper, reasons


@dataclass
class _Evaluation:
    """One evaluation of the fit: the model at scaled values z replayed through the measured trials.

    Picklable (parallel_map hands it to each worker once per Jacobian): the effects travel as
    instances (a user's file-defined effect pickles with its file's text) and are rebuilt from
    their types.
    """

    model: Model
    effects: list[Any]  # the fitted effects, their parameters first in z, in this order
    names: list[str]
    n_eff: int
    scale: np.ndarray
    measured: list[Any]
    floors: list[Any]
    restart: str
    n_vector: int

    def build(self, z: np.ndarray) -> Model:
        """The model with the fitted values z * scale (the effects' first, then the free parameters)."""
        vals = z * self.scale
        P = self.model.params.copy()
        for k, v in zip(self.names[self.n_eff :], vals[self.n_eff :]):
            set_param(P, k, float(v))
        fitted = {e.name for e in self.effects}
        effs = [type(e)(**e.p) for e in self.model.effects if e.name not in fitted]
        i = 0
        for e in self.effects:
            keys = list(type(e).params)
            effs.append(type(e)(**dict(zip(keys, vals[i : i + len(keys)].tolist()))))
            i += len(keys)
        P.effects = {}
        return Model(P, effs)

    def __call__(self, z: np.ndarray) -> tuple[np.ndarray, dict[str, Any] | None]:
        """The weighted output error vector at z and the replay's error detail (1 m everywhere, no detail, if it cannot run)."""
        return self.judged(self.replays(z, range(len(self.measured))))

    def replays(self, z: np.ndarray, which: Iterable[int]) -> list[Replay] | None:
        """The model at z replayed through the trials ``which`` (None if it cannot run)."""
        try:
            m_z = self.build(z)
            return [replay(m_z, self.measured[i], self.restart) for i in which]
        except UserError:
            return None

    def judged(self, runs: Sequence[Replay | None] | None) -> tuple[np.ndarray, dict[str, Any] | None]:
        """The weighted output error vector of all the trials' replays and their error detail (1 m on every pose element if one failed)."""
        if runs is None or any(r is None for r in runs):
            return R.diverged_vector(self.n_vector), None
        return R.output_error(runs, floors=self.floors).vector, _detail(runs)


def _travels(job: _Evaluation) -> bool:
    """Whether the evaluation can run in worker processes (parallel.travels: it pickles, its effects importable there)."""
    return travels(job, [*job.model.effects, *job.effects])


def _evaluate(job: _Evaluation, z: np.ndarray) -> tuple[np.ndarray, dict[str, Any] | None]:
    """job(z), for parallel_map's shared object."""
    return job(z)


def _replay_trial(job: _Evaluation, part: tuple[np.ndarray, int]) -> Replay | None:
    """The model at z replayed through trial i, for parallel_map's shared object (None if it cannot run)."""
    z, i = part
    runs = job.replays(z, [i])
    return runs[0] if runs else None


def overlay_covariance(cov: dict[str, Any] | None, written_effects: Collection[str]) -> dict[str, Any] | None:
    """The covariance block for an overlay: without the rows of the effects whose values are not in it."""
    if not cov:
        return None
    keep = [
        i for i, n in enumerate(cov["params"]) if not n.startswith("effects.") or n.split(".")[1] in written_effects
    ]
    if not keep:
        return None
    mat = np.asarray(cov["matrix"], dtype=float)[np.ix_(keep, keep)]
    return {
        "params": [cov["params"][i] for i in keep],
        "matrix": mat.tolist(),
        "source": cov.get("source", ""),
        "trials": cov.get("trials", []),
    }


def _detail(runs) -> dict[str, Any]:
    """One evaluation's replay error (RMS position mm, attitude deg), pooled and per trial, for the report."""
    pooled = error_summary(runs)
    per = {str(r.name): [error_summary([r])["rms_position_mm"], error_summary([r])["rms_attitude_deg"]] for r in runs}
    return {"position_mm": pooled["rms_position_mm"], "attitude_deg": pooled["rms_attitude_deg"], "trials": per}


def _cost(res: Any) -> float:
    """The combined weighted error (mm-equivalent RMS) at a least-squares result, as each evaluation is recorded."""
    return float(np.sqrt(np.mean(res.fun**2)))


def _reduction(before: float | None, after: float | None) -> float:
    """Relative fall from before to after (0 when there is nothing to reduce or a number is missing)."""
    if before is None or after is None or before <= 0:
        return 0.0
    return 1.0 - after / before


def write_report(r: FitResult, out_dir: str | Path) -> Path:
    """The fit result as fit.json (the --json document) and fit.txt (the printed text) in out_dir; returns out_dir."""
    import json

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "fit.json").write_text(json.dumps(r.to_json(), indent=2))
    (out / "fit.txt").write_text(format_text(r))
    return out


def format_text(r: FitResult) -> str:
    """The human-readable result."""
    lines = [
        f"fit {r.effect or ''} {' '.join(r.free_values)}".rstrip(),
        "",
        f"output error before: {error_text(r.before)}",
        f"output error after:  {error_text(r.after)}",
        f"noise-floor weighted: {r.before['weighted_position_mm']:.1f} -> {r.after['weighted_position_mm']:.1f} mm "
        f"({less_text(r.reduction)}), {r.before['weighted_attitude_deg']:.2f} -> {r.after['weighted_attitude_deg']:.2f} deg "
        f"({less_text(r.reduction_attitude)})"
        + (
            f", rotor speed {r.before['weighted_rotor_rpm']:.1f} -> {r.after['weighted_rotor_rpm']:.1f} rpm"
            if "weighted_rotor_rpm" in r.before and "weighted_rotor_rpm" in r.after
            else ""
        ),
        *phase_lines(r.before, r.after, judged=False),
        "",
        f"{'channel':<12}{'before':>10}{'after':>10}   (noise-floor weighted)",
    ]
    for c in [c for c in R.OUTPUT_CHANNELS if c in r.before["per_channel"] and c in r.after["per_channel"]]:
        lines.append(f"{c:<12}{r.before['per_channel'][c]:>10.3f}{r.after['per_channel'][c]:>10.3f} {CHANNEL[c].unit}")
    lines += ["", "fitted (SI):"]
    for n, v in r.params.items():
        lines.append(f"  {n:<28} {v:.5g}  +- {r.ci95.get(n, float('nan')):.2g} (95%)")
    for w in r.warnings:
        lines.append(f"warning: {w}")
    return "\n".join(lines) + "\n"
