"""One adapter per result type: the analysis' objects -> the views the pages draw (views.py).

Only these functions know the analysis' data structures; when a result is reshaped, the
adapter changes and the pages do not.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from rotochute_sim.reports.views import (
    Channel,
    ComparisonView,
    DiagnosisView,
    FitView,
    PhaseRow,
    PlanView,
    ResidualSeries,
    Step,
    TrialSeries,
)


def _f(v: Any) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


# ---- compare ---------------------------------------------------------------------------------
def comparison_view(comp: Any, label: str = "model", held_out: Sequence[str] = ()) -> ComparisonView:
    """A compare.Comparison as a view whose model series carry ``label`` ("before", "after", ...)."""
    from rotochute_sim.analysis.compare import CHANNELS, PHASE_TEXT, PHASES

    trials = [
        TrialSeries(
            tc.name,
            np.asarray(tc.t, float),
            {k: np.asarray(v, float) for k, v in tc.measured.items()},
            {label: {k: np.asarray(v, float) for k, v in tc.simulated.items()}},
            np.asarray(tc.phase),
            list(PHASES),
            tc.name in held_out,
            {label: [float(st.t0) for st in (getattr(tc, "starts", None) or [])[1:]]},
        )
        for tc in comp.trials
    ]
    phases = []
    for p in PHASES:
        dur = sum(tc.phase_durations()[p] for tc in comp.trials)
        phases.append(
            PhaseRow(PHASE_TEXT[p], dur, {label: comp.position_stats(p).rms}, {label: comp.attitude_stats(p).rms})
        )
    notes = [f"{tc.name}: the model diverged ({tc.diverged})" for tc in comp.trials if tc.diverged]
    pos, att = comp.position_stats(), comp.attitude_stats()
    return ComparisonView(
        model=comp.model_description + (f" (restart: {comp.restart})" if hasattr(comp, "restart") else ""),
        channels=[Channel(c.key, c.label, c.unit, c.group) for c in CHANNELS],
        trials=trials,
        position_mm={label: pos.rms},
        attitude_deg={label: att.rms},
        position_peak_mm={label: pos.peak if pos.n else math.nan},
        attitude_peak_deg={label: att.peak if att.n else math.nan},
        phases=phases,
        channel_rms={label: {c.key: comp.channel_stats(c.key).rms for c in CHANNELS}},
        per_trial={
            label: {tc.name: (tc.position_error["all"].rms, tc.attitude_error["all"].rms) for tc in comp.trials}
        },
        notes=notes,
    )


def merge_comparisons(views: Sequence[ComparisonView]) -> ComparisonView:
    """Several comparisons of the same trials (one model each) as one view with every model's series."""
    base = views[0]
    trials = []
    for tv in base.trials:
        models, restarts = dict(tv.models), dict(tv.restarts)
        for v in views[1:]:
            other = next((o for o in v.trials if o.name == tv.name and len(o.t) == len(tv.t)), None)
            if other is not None:
                models.update(other.models)
                restarts.update(other.restarts)
        trials.append(TrialSeries(tv.name, tv.t, tv.measured, models, tv.phase, tv.phase_names, tv.held_out, restarts))

    def merged(attr: str) -> dict:
        out: dict = {}
        for v in views:
            out.update(getattr(v, attr))
        return out

    phases = []
    for i, row in enumerate(base.phases):
        pos, att = dict(row.position_mm), dict(row.attitude_deg)
        for v in views[1:]:
            if i < len(v.phases):
                pos.update(v.phases[i].position_mm)
                att.update(v.phases[i].attitude_deg)
        phases.append(PhaseRow(row.phase, row.duration_s, pos, att))
    return ComparisonView(
        model=" / ".join(v.model for v in views),
        channels=base.channels,
        trials=trials,
        position_mm=merged("position_mm"),
        attitude_deg=merged("attitude_deg"),
        position_peak_mm=merged("position_peak_mm"),
        attitude_peak_deg=merged("attitude_peak_deg"),
        phases=phases,
        channel_rms=merged("channel_rms"),
        per_trial=merged("per_trial"),
        notes=[n for v in views for n in v.notes],
    )


# ---- diagnose --------------------------------------------------------------------------------
def _err(d: Mapping | None) -> tuple[float, float]:
    d = d or {}
    return _f(d.get("rms_position_mm")), _f(d.get("rms_attitude_deg"))


def _noise_band(r: Any, floor: Any) -> np.ndarray | None:
    """One-sigma noise band (phases, 6) of a trial's residual loads (N, N m) per phase and axis, from its noise floor (weighted mean squares)."""
    from rotochute_sim.analysis import residuals as R

    if floor is None or getattr(floor, "load_ms", None) is None:
        return None
    wt = float(np.mean(r.mass)) * 9.81  # N: weights are 1/W for forces, 1/(W L_REF) for moments (residuals.weights)
    # (impact samples weigh 0.3 in the floor's mean square, so the contact band understates their noise)
    unit = np.r_[np.full(3, 1.0 / wt), np.full(3, 1.0 / (wt * R.L_REF))][None, :]
    return np.sqrt(np.clip(np.asarray(floor.load_ms, float), 0.0, None)) / unit


def _values(params: Mapping[str, float], units: Mapping[str, str]) -> str:
    """Fitted values (SI) as a person reads them: each in the unit its file gives it (``k = 91.5 g``), 3 figures."""
    from rotochute_sim.model.params import in_unit

    return ", ".join(f"{k} = {in_unit(units.get(k, ''), v, digits=3)}" for k, v in params.items())


def diagnosis_view(d: Any) -> DiagnosisView:
    """A diagnose.Diagnosis (with its explanation, where it has one) as a view."""
    from rotochute_sim.analysis import residuals as R

    p0, a0 = _err(d.before)
    steps = [Step("model as given", p0, a0)]
    exp = getattr(d, "explanation", None)
    doc = exp.to_dict() if hasattr(exp, "to_dict") else {"explanation": exp or []}
    explanation = doc.get("explanation") or []
    if explanation:
        for e in explanation:
            e = e if isinstance(e, Mapping) else getattr(e, "__dict__", {})
            p, a = _err(e.get("error_after"))
            held = e.get("heldout_after") if doc.get("held_out", True) else None  # one trial: nothing held out
            hp, ha = _err(held)
            held_out = {"every term refitted": (hp, ha)} if held else {}
            if held and e.get("heldout_alone"):  # taken as it holds by itself (its own values refitted alone)
                held_out["it alone refitted"] = _err(e["heldout_alone"])
            steps.append(
                Step(
                    f"+ {e.get('name')}",
                    p,
                    a,
                    held_out=held_out,
                    detail=_values(e.get("params") or {}, e.get("units") or {})
                    + (" (heard by the motion)" if e.get("found_by") == "motion" else ""),
                )
            )
    else:
        top = next((c for c in d.candidates if c.name == d.best), None)
        if top is not None and top.after:
            p, a = _err(top.after)
            steps.append(Step(f"+ {top.name}", p, a, detail=_values(top.params, getattr(top, "units", {}))))
    cands = [
        {
            "name": c.name,
            "kind": c.kind,
            "explained": c.explained,
            "error_drop": c.error_drop,
            "replayed": getattr(c, "replayed", True),
            "params": dict(c.params),
            "shown": _values(c.params, getattr(c, "units", {})),
        }
        for c in d.candidates
    ]
    floors = list(getattr(d, "floors", None) or [])
    predicted = getattr(exp, "predicted", None) or {}  # the explanation's loads: term -> per trial (N,6)
    if predicted:
        terms = list(predicted.values())
        loads = [sum(np.asarray(t[i], float) for t in terms) for i in range(len(terms[0]))]
        loads_label = " + ".join(predicted) + " (fitted)"
    else:  # a single best candidate
        top = next((c for c in d.candidates if c.name == d.best), None)
        loads = list(getattr(top, "loads", None) or []) if top is not None else []
        loads_label = f"{d.best} (fitted)" if d.best else ""
    res = []
    for i, r in enumerate(getattr(d, "residuals", None) or []):
        res.append(
            ResidualSeries(
                name=str(r.trial.name),
                t=np.asarray(r.t, float),
                residual=np.asarray(r.residual, float),
                band=_noise_band(r, floors[i] if i < len(floors) else None),
                explained=np.asarray(loads[i], float) if i < len(loads) else None,
                phase=np.asarray(r.phase),
                phase_names=list(R.PHASES),
                axes=[
                    "F_x (inertial)",
                    "F_y (inertial)",
                    "F_z (inertial, down)",
                    "M_x (body)",
                    "M_y (body)",
                    "M_z (body)",
                ],
                units=["N", "N", "N", "N m", "N m", "N m"],
                explained_label=loads_label,
            )
        )
    return DiagnosisView(
        verdict=d.verdict,
        best=d.best,
        steps=steps,
        candidates=cands,
        residuals=res,
        where=list(d.where),
        confounded=[list(c) for c in doc.get("confounded") or getattr(d, "confounded", None) or []],
        visibility=[v.to_dict() if hasattr(v, "to_dict") else dict(v) for v in getattr(d, "visibility", None) or []],
    )


# ---- fit / calibrate --------------------------------------------------------------------------
def fit_view(r: Any, title: str = "") -> FitView:
    """A fit.FitResult (or a calibration with the same fields) as a view."""
    evals = []
    detail = list(getattr(r, "history_detail", None) or [])
    if detail:
        for i, h in enumerate(detail):
            evals.append(
                Step(
                    f"{i + 1}",
                    _f(h.get("position_mm")),
                    _f(h.get("attitude_deg")),
                    trials={k: (float(v[0]), float(v[1])) for k, v in (h.get("trials") or {}).items()},
                    held_out={k: (float(v[0]), float(v[1])) for k, v in (h.get("held_out") or {}).items()},
                )
            )
    name = title or ("fit " + " ".join([r.effect or "", *getattr(r, "free_values", {})])).strip()
    bp, ba = _err(r.before)
    ap, aa = _err(r.after)
    return FitView(
        title=name,
        params=dict(r.params),
        ci95=dict(r.ci95),
        before={"rms_position_mm": bp, "rms_attitude_deg": ba},
        after={"rms_position_mm": ap, "rms_attitude_deg": aa},
        per_channel={
            "before": dict(r.before.get("per_channel", {})),
            "after": dict(r.after.get("per_channel", {})),
        },
        evaluations=evals,
        warnings=list(r.warnings),
        held_out=list(getattr(r, "held_out", None) or []),
        per_phase=_per_phase(r),
    )


def _per_phase(r: Any) -> dict[str, dict[str, Any]]:
    """The error per phase of a fit's or a calibration's before and after summaries (empty where it has none)."""
    return {"before": dict(r.before.get("per_phase") or {}), "after": dict(r.after.get("per_phase") or {})}


def calibration_view(r: Any) -> FitView:
    """A calibration (the model's constants fitted jointly) as a fit view: analysis.calibrate.Calibration, or a fit-shaped result."""
    if not hasattr(r, "values"):  # a fit.FitResult of free parameters
        return fit_view(r, title="calibrate " + " ".join(r.params))
    ci = r.ci95() if callable(getattr(r, "ci95", None)) else {k: 1.96 * v for k, v in r.sigma.items()}
    warnings = [f"{k}: at the bound of its range {list(r.ranges.get(k, ()))}" for k in getattr(r, "at_bound", [])]
    for c in getattr(r, "correlated", None) or []:
        warnings.append("correlated: " + ", ".join(f"{k} {v}" for k, v in c.items()))
    bp, ba = _err(r.before)
    ap, aa = _err(r.after)
    return FitView(
        title="calibrate " + " ".join(r.names),
        params=dict(r.values),
        ci95=dict(ci),
        before={"rms_position_mm": bp, "rms_attitude_deg": ba},
        after={"rms_position_mm": ap, "rms_attitude_deg": aa},
        per_channel={"before": {}, "after": {}},
        evaluations=[],
        warnings=warnings,
        per_phase=_per_phase(r),
    )


# ---- plan --------------------------------------------------------------------------------------
def _command_columns(c: Any) -> dict[str, list]:
    """Commands as columns {"time_s", "rotor_speed_cmd_rpm", "servo_cmd_deg"}, from columns or from a list of rows."""
    keys = ("time_s", "rotor_speed_cmd_rpm", "servo_cmd_deg")
    if isinstance(c, Mapping):
        return {k: list(c.get(k) or []) for k in keys}
    rows = list(c or [])
    return {k: [row.get(k) for row in rows] for k in keys}


def plan_view(doc: Mapping[str, Any]) -> PlanView:
    """The plan's JSON document ({"between" | "identify", "trials": [{"commands", "score", "why",
    "predicted_separation_mm", "kind"}...]}) as a view."""
    trials = [dict(t, commands=_command_columns(t.get("commands"))) for t in doc.get("trials") or []]
    names = doc.get("between") or doc.get("identify") or []
    return PlanView(between=list(names), trials=trials, mode=str(doc.get("mode") or "discriminate"))
