"""Fit (``rotochute fit TRIAL ... --effect E [--effect E2 ...] [--free PARAM ...]``): add effects (or free parameters) and fit all trials jointly.

Least squares on the output error of the model's replay through the trials (rotochute_sim.analysis.replay,
restart policy ``landings`` by default): simulated minus measured mass-center position (mm), attitude (deg, counted
as 10 mm) and rotor speed where measured on a 100 Hz grid, weighted by the noise floors of replicas of the trials.
The least squares are discovery.optimize's, the same as calibrate's and diagnose's (scipy's bounded trust region in
units of each value's scale, the Jacobian's columns and the trials over the cores), and so is the 1-sigma (from the
Jacobian at the optimum, the noise inflated for the samples' correlation) and the prior: a freed constant that a
calibration on other trials knows (``--params cal.yaml``, ``--prior``) is held to it as diagnose's fits hold it.
Before and after are reported as compare reports them under the same policy. An effect's parameters start from their
fit to the residual loads (rotochute_sim.analysis.residuals), so few iterations are needed. Every fitted value stays
within its plausible range (a constant's ``range`` in params/, else the bounds discovery gives it; an effect's
declared ``bounds``): a start outside is moved to the nearest edge with a warning, and an end at an edge is warned
of (the data want more than the range allows: the range or the model is wrong). Reports before/after (and the
weighted error per channel and per phase), fitted values with 95 % confidence intervals and warnings where a value
is not identifiable from the data.
"""

from __future__ import annotations

import time
from collections.abc import Collection, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rotochute_sim.analysis import residuals as R
from rotochute_sim.analysis.channels import CHANNEL, num
from rotochute_sim.analysis.discovery import optimize as O
from rotochute_sim.analysis.discovery.candidates import effect_candidate, parameter_candidate
from rotochute_sim.analysis.discovery.prior import Prior
from rotochute_sim.analysis.parallel import one_blas_thread
from rotochute_sim.analysis.replay import (
    DEFAULT_RESTART,
    error_text,
    less_text,
    measure,
    phase_lines,
    phase_summary,
    replay_trials,
)
from rotochute_sim.effects import moves_motor
from rotochute_sim.errors import UserError
from rotochute_sim.model.params import get_param, in_file_unit, write_overlay
from rotochute_sim.model.vehicle import Model, effect_key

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
    #: the combined weighted error (mm, 10 mm per deg; O.Errors.cost) at each point evaluated: the start, then each
    #: step the trust region tried (not the Jacobian's points)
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
    #: the calibration the freed constants were held to (discovery.prior; empty: none)
    prior: Prior = field(default_factory=Prior)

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
        """Write the fitted values as a params overlay, as ``fit --out``: each constant in its file's unit, each fitted
        effect under ``effects:`` by its library name or, loaded from a user's file, as ``file.py:Class`` (the path
        relative to the overlay's folder). An effect whose class no file holds (defined in a notebook) cannot be
        named there: a UserWarning says so and gives its values."""
        if self.model is None:
            raise FitError("this fit result carries no model: nothing to write")
        from rotochute_sim.effects import effect_spec

        folder = Path(path).resolve().parent
        effects, written = {}, set()
        for e in self.model.effects:
            if e.name not in self.effects_fitted:
                continue
            spec = effect_spec(e, relative_to=folder)
            if spec is None:
                import warnings

                vals = ", ".join(f"{k}={v:.6g}" for k, v in self.effects_fitted[e.name].items())
                warnings.warn(
                    f"{path}: effect '{e.name}' is a class of this process, not of a file: the overlay cannot name "
                    f"it; give it again with its fitted values ({vals})",
                    stacklevel=2,
                )
                continue
            effects[spec] = self.effects_fitted[e.name]
            written.add(e.name)
        write_overlay(
            path,
            self.free_values,
            effects=effects or None,
            P=self.model.params,
            comment=f"rotochute fit: {self.reduction:.0%} less weighted position error (restart: {self.restart})",
            covariance=overlay_covariance(self.covariance, written_effects=written),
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
            "prior": self.prior.to_dict(),
        }


def ended_above(end_mm: float, given_mm: float) -> bool:
    """Whether a fit's combined error (mm) ended above the model's as given by more than the trust region's own stop
    (two of its FTOL steps): a fit that starts where its terms fit best (the values diagnose gave, as its "Try:" line
    passes them) ends there, give or take that stop, and that is no sign of a wrong valley."""
    return end_mm > given_mm * (1.0 + 2.0 * O.FTOL)


def _effect_parameter(key: str, model: Model, effs: Sequence[Any]) -> bool:
    """Whether ``key`` (``NAME.param`` or ``effects.NAME.param``, vehicle.effect_key) names a parameter of one of the
    effects given; one of an effect not given is refused, saying how to fit it (its parameters are fitted with it)."""
    try:
        ek = effect_key(model, key.removeprefix("effects."), given=effs)
    except UserError as exc:  # the effect lacks that parameter
        raise FitError(f"--free {key}: {exc}") from None
    if ek is None:
        return False
    if ek[0] not in {e.name for e in effs}:
        raise FitError(
            f"--free {key}: a parameter of the effect '{ek[0]}', which is fitted with the effect: give --effect {ek[0]}"
        )
    return True


def _is_param(P: Any, key: str) -> bool:
    if ".py:" in key or "." not in key:
        return False
    base = key.split("[")[0]
    try:
        P.entry(base)
        return True
    except UserError:
        return False


def _judged(e: O.Errors, pooled: R.OutputError, restart: str) -> dict[str, Any]:
    """The errors of the trials that ran (``pooled``: e.pooled()), as fit reports them before and after: the replays'
    RMS (compare's numbers), the noise-floor weighted ones, per channel (weighted) and per phase."""
    d = {"restart": restart, **e.summary()}
    d["per_channel"] = {k: round(v, 3) for k, v in pooled.per_channel.items()}
    d["per_phase"] = phase_summary([t.phases for t in e.per_trial if t is not None])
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
    prior: Prior | None = None,
) -> FitResult:
    """Fit effects' parameters and/or free model parameters to the trials by least squares on the output error.

    ``effect``: one effect (library name[:k=v], file.py:Class[:k=v], or a parameter name) or several; with several,
    an effect's parameters are named ``NAME.param`` in the result (one effect: ``param``). ``prior``: a calibration
    on other trials (discovery.prior.calibration_prior): each freed constant it holds weighs its move against its
    calibrated 1-sigma, as diagnose's fits weigh it. The least squares are discovery.optimize's (bounded by each
    value's plausible range, the Jacobian's columns and the trials over the cores), as calibrate's and diagnose's."""
    from rotochute_sim.effects import library_effects, load_effect

    t0 = time.time()
    say = (lambda m: None) if quiet else R.progress
    free, start, prior = list(free), start or {}, prior or Prior()
    effs = []
    for spec in [effect] if isinstance(effect, str) else list(effect or ()):
        if _is_param(model.params, spec):
            free.append(spec)
        else:
            effs.append(load_effect(spec))
    seen = [e.name for e in effs]
    if len(set(seen)) < len(seen):
        raise FitError(f"effect {next(n for n in seen if seen.count(n) > 1)!r} given twice: name each effect once")
    free = [k for k in free if not _effect_parameter(k, model, effs)]  # NAME.param of an effect given: fitted with it
    if not effs and not free:
        raise FitError(
            "nothing to fit: give an effect (--effect E; effect= in Python) and/or constants (--free PARAM; free=)"
        )
    for k in free:
        get_param(model.params, k)
    for note in prior.notes:
        say(f"fit: calibration as prior: {note}")
    measured = [measure(tr, model) for tr in trials]
    runs0 = replay_trials(model, measured, restart)
    poses = [R.marker_pose(m) for m in measured]
    floors = R.noise_floors(model, measured, runs0, poses)
    e0 = O.Errors.of_replays(runs0, floors)
    say(f"fit: before: {error_text(e0.summary() | {'restart': restart})}")
    names: list[str] = []
    x0: list[float] = []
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
            x0.append(float(given.get(k, eff.p[k])))
    for k in free:
        names.append(k)
        x0.append(get_param(model.params, k))
    # the values' bounds (an effect's declared ``bounds``, a constant's ``range`` in params/) and scales, as
    # discovery bounds them (discovery.candidates)
    cands = [effect_candidate(type(e)) for e in effs] + [parameter_candidate(k, model) for k in free]
    reasons = [c.range_reason or f"{c.name}'s declared bounds" for c in cands for _ in c.params]
    x0a = np.array(x0)
    lower = np.concatenate([c.lower for c in cands])
    upper = np.concatenate([c.upper for c in cands])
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
    trial_names = [str(m.trial.name) for m in measured]

    def record(x: np.ndarray, e: O.Errors) -> None:
        history.append(e.cost)
        detail.append(_detail(e, trial_names))
        say(
            f"fit: eval {len(history):3d}: error {e.cost:8.3f} mm  "
            + ", ".join(f"{n}={v:.4g}" for n, v in zip(names, x))
        )

    ctx = O.share(measured, poses, [], floors, restart, runs=runs0)
    try:
        prob = O.Problem(ctx, model, cands, e0.sizes, prior=prior.sigmas)
        budget = max_iter * (len(names) + 1)

        def solve(x: np.ndarray) -> O.FitOutcome:
            return O.fit(prob, x, max_nfev=budget, on_eval=record)

        fo = solve(x0a)
        # the error of landing-dominated trials is rugged: a start from the residual loads (a foam's softening, say)
        # can lie in another valley than the effects' defaults. Where the fit ends worse than the model as given (the
        # effects at their defaults, the constants at their values), it is fitted again from there; the lower end is
        # kept
        plain = np.clip(np.concatenate([c.neutral for c in cands]), lower, upper)
        if fo.cost > e0.cost and not np.allclose(plain, x0a):
            say(f"fit: ended at {fo.cost:.3f} mm, above the model as given ({e0.cost:.3f} mm): fitted again from there")
            again = solve(plain)
            fo = again if again.cost < fo.cost else fo
    finally:
        O.release(ctx)
    if ended_above(fo.cost, e0.cost):
        warnings.append(
            f"the fit ended above the model as given ({fo.cost:.1f} against {e0.cost:.1f} mm combined, weighted): "
            "these changes do not explain these trials from where it started; fit what diagnose names together (its "
            "constants as well: --params of a calibration) or start from diagnose's values"
        )
    vals = fo.x
    fitted = prob.model(vals)
    oe0, oe1 = e0.pooled(), fo.errors.pooled()
    before, after = _judged(e0, oe0, restart), _judged(fo.errors, oe1, restart)
    # "at an edge": within 1e-3 of the range's span (of the value's scale where one edge is open); an open edge never
    tol = 1e-3 * np.where(np.isfinite(upper - lower), upper - lower, prob.scale)
    at_edge = (np.isfinite(lower) & (vals - lower <= tol)) | (np.isfinite(upper) & (upper - vals <= tol))
    for i in np.flatnonzero(at_edge):
        warnings.append(
            f"{names[i]} ended at the edge of its plausible range "
            f"({in_file_unit(model.params, names[i], lower[i], upper[i])}: {reasons[i]}): "
            "the data want more; check the range or the model"
        )
    # the 1-sigma from the Jacobian at the optimum, the noise inflated for the samples' correlation (optimize.fit),
    # with a calibration's information beside the data's where it holds a freed constant
    cov = fo.covariance
    cov_names = [f"effects.{type(e).name}.{k}" for e in effs for k in type(e).params]
    covariance = {
        "params": cov_names + names[n_eff:],
        "matrix": cov.tolist(),
        "source": "rotochute fit: s^2 (J^T J)^-1 at the optimum (Jacobian of the output error"
        + (", a calibration as prior)" if prob.has_prior else ")"),
        "trials": [tr.fingerprint() for tr in trials],
    }
    ci = {n: float(1.96 * s) for n, s in zip(names, fo.sigma)}
    J = fo.jac * prob.scale  # in units of each value's scale: columns comparable
    for i, n in enumerate(names):
        if np.linalg.norm(J[:, i]) < 1e-6 * max(np.linalg.norm(J), 1e-30):
            warnings.append(f"{n}: the trials do not depend on it (not identifiable from these data)")
        elif ci[n] > 0.5 * abs(vals[i]):
            warnings.append(f"{n}: poorly identified (95% interval +-{ci[n]:.3g} vs value {vals[i]:.3g})")
        for j in range(i + 1, len(names)):
            if abs(fo.corr[i, j]) > 0.95:
                warnings.append(
                    f"{n} and {names[j]} are correlated ({fo.corr[i, j]:+.2f}): only a combination is identified"
                )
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
        before,
        after,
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
        prior=prior,
    )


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


def _detail(e: O.Errors, names: Sequence[str]) -> dict[str, Any]:
    """One evaluation's replay error (RMS position mm, attitude deg), pooled and per trial, for the report."""
    pooled = e.summary()
    per = {n: [num(t.position.rms), num(t.attitude.rms)] for n, t in zip(names, e.per_trial) if t is not None}
    return {"position_mm": pooled["rms_position_mm"], "attitude_deg": pooled["rms_attitude_deg"], "trials": per}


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
        *[f"calibration as prior (--prior): {n}" for n in r.prior.notes],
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
    # a constant in its file's unit (as calibrate prints it and the overlay holds it), an effect's value in SI
    lines += ["", "fitted (constants in their files' units, effects' values in SI):"]
    P = r.model.params if r.model is not None else None
    for n, v in r.params.items():
        ci = r.ci95.get(n, float("nan"))
        if P is not None and n in r.free_values:
            value, half = in_file_unit(P, n, v), in_file_unit(P, n, ci)
        else:
            value, half = f"{v:.5g}", f"{ci:.2g}"
        lines.append(f"  {n:<28} {value}  +- {half} (95%)")
    for w in r.warnings:
        lines.append(f"warning: {w}")
    return "\n".join(lines) + "\n"
