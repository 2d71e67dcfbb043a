"""`rotochute fit TRIAL ... --effect E [--free PARAM ...]`: add an effect (or free parameters) and fit all trials jointly.

Least squares (scipy.optimize.least_squares, finite-difference Jacobian) on the output
error: simulated minus measured mass-center position (mm) and attitude (deg, counted as
10 mm) on a 100 Hz grid, every trial simulated from its own start under its own
commands. The effect's parameters start from their fit to the residual loads
(rotochute_sim.analysis.residuals), so few iterations are needed. Reports before/after per
channel, fitted values with 95 % confidence intervals (from the Jacobian at the
optimum) and warnings where a parameter is not identifiable from the data.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from rotochute_sim.analysis import residuals as R
from rotochute_sim.effects import library_effects
from rotochute_sim.errors import UserError
from rotochute_sim.model.vehicle import Model, build_model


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
    reduction: float
    reduction_attitude: float
    warnings: list[str]
    history: list[float] = field(default_factory=list)
    seconds: float = 0.0
    effect_values: dict[str, float] = field(default_factory=dict)
    free_values: dict[str, float] = field(default_factory=dict)
    #: per model evaluation: pooled and per-trial output error {"position_mm", "attitude_deg", "trials": {name: [mm, deg]}}
    history_detail: list[dict[str, Any]] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        """The --json document."""
        return {
            "effect": self.effect,
            "params": self.params,
            "ci95": self.ci95,
            "before": self.before,
            "after": self.after,
            "reduction": round(self.reduction, 4),
            "reduction_attitude": round(self.reduction_attitude, 4),
            "warnings": self.warnings,
            "history": [round(h, 3) for h in self.history],
            "seconds": round(self.seconds, 1),
        }


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Options of `rotochute fit`."""
    parser.add_argument("trials", nargs="+", metavar="TRIAL", help="trial directories (rotochute-trial/1) or bags")
    parser.add_argument(
        "--effect",
        metavar="E",
        help="effect to add: library NAME[:k=v], file.py:Class[:k=v], or a parameter name as diagnose prints it",
    )
    parser.add_argument(
        "--free", nargs="+", default=[], metavar="PARAM", help="model parameters to fit (section.key or section.key[i])"
    )
    parser.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    parser.add_argument("--out", metavar="overlay.yaml", help="write the fitted values as a params overlay")
    parser.add_argument(
        "--report",
        metavar="DIR",
        help="write index.html (verdict, error per evaluation), PNG/SVG figures and the fit result (JSON, text) to DIR",
    )
    parser.add_argument(
        "--params", action="append", default=[], metavar="YAML", help="parameter overlay(s) of the model"
    )
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="set a model parameter")
    parser.add_argument("--max-iter", type=int, default=8, help="least-squares iterations (default 8)")


def _is_param(P: Any, key: str) -> bool:
    if ".py:" in key or "." not in key:
        return False
    base = key.split("[")[0]
    try:
        P.entry(base)
        return True
    except UserError:
        return False


def _oe_dict(oe: R.OutputError) -> dict[str, Any]:
    d = {
        "rms_position_mm": round(oe.rms_position_mm, 3),
        "rms_attitude_deg": round(oe.rms_attitude_deg, 3),
        "per_channel": {k: round(v, 3) for k, v in oe.per_channel.items()},
    }
    d.update({f"raw_{k}": round(v, 3) for k, v in oe.raw.items()})
    return d


def fit(
    trials: Sequence[Any],
    model: Model,
    effect: str | None = None,
    free: Sequence[str] = (),
    max_iter: int = 8,
    start: dict[str, float] | None = None,
    quiet: bool = False,
    record_dt: float = 0.01,
) -> FitResult:
    """Fit an effect's parameters and/or free model parameters to the trials by least squares on the output error."""
    from rotochute_sim.effects import load_effect

    t0 = time.time()
    say = (lambda m: None) if quiet else R.progress
    free = list(free)
    eff = None
    if effect:
        if _is_param(model.params, effect):
            free.append(effect)
        else:
            library_effects()
            eff = load_effect(effect)
    if eff is None and not free:
        raise FitError("nothing to fit: give --effect E and/or --free PARAM ...")
    for k in free:
        R.get_param(model.params, k)
    poses = [R.marker_pose(tr) for tr in trials]
    rs = R.prepare(trials, model, poses, keep_snapshots=eff is not None)
    floors = R.noise_floors(model, trials, poses)
    sims0 = R.simulate_all(model, trials, poses, record_dt=record_dt)
    oe0 = R.output_error(sims0, rs, floors=floors)
    say(f"fit: before: {oe0.rms_position_mm:.2f} mm, {oe0.rms_attitude_deg:.3f} deg")
    names: list[str] = []
    x0: list[float] = []
    scale: list[float] = []
    cls = type(eff) if eff is not None else None
    if cls is not None:
        given = {k: v for k, v in eff.p.items() if v != cls.params[k]}
        if start:
            given.update(start)
        if not given:  # start from the fit to the residual loads
            snaps = [r.snapshots(model) for r in rs]
            reg = R.regress_effect(cls, rs, snaps)
            given = reg.params
            say(f"fit: start from the residual loads: {', '.join(f'{k}={v:.4g}' for k, v in given.items())}")
        for k in cls.params:
            names.append(k)
            v = float(given.get(k, eff.p[k]))
            x0.append(v)
            scale.append(max(abs(v), 0.1 * R.param_scale(cls, k)))
    for k in free:
        v = R.get_param(model.params, k)
        names.append(k)
        x0.append(v)
        scale.append(abs(v) if v else 0.01)
    x0a, sc = np.array(x0), np.array(scale)
    n_eff = len(cls.params) if cls is not None else 0
    history: list[float] = []
    detail: list[dict[str, Any]] = []

    def build(z: np.ndarray) -> Model:
        vals = z * sc
        P = model.params.copy()
        for k, v in zip(names[n_eff:], vals[n_eff:]):
            R.set_param(P, k, float(v))
        effs = [type(e)(**e.p) for e in model.effects if cls is None or e.name != cls.name]
        if cls is not None:
            effs.append(cls(**dict(zip(names[:n_eff], vals[:n_eff].tolist()))))
        P.effects = {}
        return Model(P, effs)

    def fun(z: np.ndarray) -> np.ndarray:
        try:
            sims = R.simulate_all(build(z), trials, poses, record_dt=record_dt)
            oe = R.output_error(sims, rs, floors=floors)
            v = oe.vector
            detail.append(_detail(oe, sims, rs, floors, trials))
        except UserError:
            v = np.full_like(oe0.vector, 1e3)
            oe = None
        cost = float(np.sqrt(np.mean(v**2)))
        history.append(cost)
        say(
            f"fit: eval {len(history):3d}: error {cost:8.3f} (mm-equivalent RMS)  "
            + ", ".join(f"{n}={val:.4g}" for n, val in zip(names, z * sc))
        )
        return v

    res = least_squares(fun, x0a / sc, method="trf", diff_step=0.03, max_nfev=max_iter * (len(names) + 1), x_scale=1.0)
    z = res.x
    vals = z * sc
    oe1 = R.output_error(R.simulate_all(build(z), trials, poses), rs, floors=floors)
    # confidence intervals from the Jacobian at the optimum
    J = res.jac
    dof = max(len(res.fun) - len(z), 1)
    s2 = float(res.fun @ res.fun) / dof
    warnings: list[str] = []
    ci = {}
    try:
        JTJ = J.T @ J
        cov = np.linalg.pinv(JTJ) * s2
        sd = np.sqrt(np.clip(np.diag(cov), 0, None)) * sc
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
    red = 1.0 - oe1.rms_position_mm / oe0.rms_position_mm if oe0.rms_position_mm > 0 else 0.0
    red_a = 1.0 - oe1.rms_attitude_deg / oe0.rms_attitude_deg if oe0.rms_attitude_deg > 0 else 0.0
    say(f"fit: after: {oe1.rms_position_mm:.2f} mm, {oe1.rms_attitude_deg:.3f} deg ({red:.0%} less position error)")
    params = {n: float(v) for n, v in zip(names, vals)}
    return FitResult(
        cls.name if cls is not None else None,
        params,
        ci,
        _oe_dict(oe0),
        _oe_dict(oe1),
        red,
        red_a,
        warnings,
        history,
        time.time() - t0,
        {n: params[n] for n in names[:n_eff]},
        {n: params[n] for n in names[n_eff:]},
        detail,
    )


def _detail(oe: R.OutputError, sims, rs, floors, trials) -> dict[str, Any]:
    """One evaluation's output error, pooled and per trial (position mm, attitude deg), for the report."""
    per = {}
    for tr, sim, r, fl in zip(trials, sims, rs, floors):
        e = R.output_error([sim], [r], floors=[fl])
        per[str(tr.name)] = [e.rms_position_mm, e.rms_attitude_deg]
    return {"position_mm": oe.rms_position_mm, "attitude_deg": oe.rms_attitude_deg, "trials": per}


def format_text(r: FitResult) -> str:
    """The human-readable result."""
    lines = [
        f"fit {r.effect or ''} {' '.join(r.free_values)}".rstrip(),
        "",
        f"{'channel':<8}{'before':>10}{'after':>10}",
    ]
    for c in R.CHANNELS:
        unit = "mm" if c in ("x", "y", "z") else "deg"
        lines.append(f"{c:<8}{r.before['per_channel'][c]:>10.3f}{r.after['per_channel'][c]:>10.3f} {unit}")
    lines.append(
        f"{'position':<8}{r.before['rms_position_mm']:>10.3f}{r.after['rms_position_mm']:>10.3f} mm "
        f"({r.reduction:.0%} less)"
    )
    lines.append(
        f"{'attitude':<8}{r.before['rms_attitude_deg']:>10.3f}{r.after['rms_attitude_deg']:>10.3f} deg "
        f"({r.reduction_attitude:.0%} less)"
    )
    lines += ["", "fitted (SI):"]
    for n, v in r.params.items():
        lines.append(f"  {n:<28} {v:.5g}  +- {r.ci95.get(n, float('nan')):.2g} (95%)")
    for w in r.warnings:
        lines.append(f"warning: {w}")
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    """Run `rotochute fit`."""
    from rotochute_sim.analysis.diagnose import load_trials
    from rotochute_sim.model.params import write_overlay

    trials = load_trials(args.trials)
    model = build_model(overlays=args.params, sets=args.set)
    r = fit(trials, model, args.effect, args.free, max_iter=args.max_iter)
    if args.out:
        effects = {r.effect: r.effect_values} if r.effect and ".py" not in (args.effect or "") else None
        write_overlay(
            args.out,
            r.free_values,
            effects=effects,
            P=model.params,
            comment=f"rotochute fit: {r.reduction:.0%} less position error",
        )
    if args.report:
        out = Path(args.report)
        out.mkdir(parents=True, exist_ok=True)
        (out / "fit.json").write_text(json.dumps(r.to_json(), indent=2))
        (out / "fit.txt").write_text(format_text(r))
        from rotochute_sim.reports import write_fit_report

        R.progress(f"fit: report in {write_fit_report(r, out)}")
    print(json.dumps(r.to_json(), indent=2) if args.json else format_text(r), end="" if not args.json else "\n")
    return 0
