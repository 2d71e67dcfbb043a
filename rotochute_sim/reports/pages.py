"""One page per command (compare, diagnose, fit, calibrate, plan) and the story page that links them.

Each ``*_page(view, directory)`` writes ``directory/index.html`` (self-contained), the paper
figures beside it as PNG and SVG, and ``view.json.gz`` (the view, for the story page);
it returns the page's path. The views come from adapters.py.
"""

from __future__ import annotations

import html
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

from rotochute_sim.reports import figures as F
from rotochute_sim.reports.fmt import html_table, pct, sig
from rotochute_sim.reports.page import Page
from rotochute_sim.reports.views import ComparisonView, DiagnosisView, FitView, PlanView, Step, load_view, save_view

VIEW_FILE = "view.json.gz"
#: the channels the story and the paper figures show (the rest are on the compare page)
MAIN_GROUPS = ("position", "attitude")


def _slug(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in str(name)) or "trial"


def _labels(v: ComparisonView) -> list[str]:
    return list(v.position_mm)


def _overall_table(v: ComparisonView) -> str:
    rows = [
        [
            F.MODEL_TEXT.get(lb, lb),
            v.position_mm[lb],
            v.position_peak_mm.get(lb),
            v.attitude_deg[lb],
            v.attitude_peak_deg.get(lb),
        ]
        for lb in _labels(v)
    ]
    return html_table(
        ["model", "position RMS (mm)", "position peak (mm)", "attitude RMS (deg)", "attitude peak (deg)"], rows
    )


def _phase_table(v: ComparisonView) -> str:
    labels = _labels(v)
    head = ["phase", "duration (s)"]
    head += [f"position RMS, {F.MODEL_TEXT.get(lb, lb)} (mm)" for lb in labels]
    head += [f"attitude RMS, {F.MODEL_TEXT.get(lb, lb)} (deg)" for lb in labels]
    rows = [
        [r.phase, r.duration_s] + [r.position_mm.get(lb) for lb in labels] + [r.attitude_deg.get(lb) for lb in labels]
        for r in v.phases
    ]
    return html_table(head, rows, "Errors by flight phase (simulated minus measured), all trials pooled")


def _trial_table(v: ComparisonView) -> str:
    labels = _labels(v)
    names = [t.name + (" (held out)" if t.held_out else "") for t in v.trials]
    rows = [
        [n]
        + [v.per_trial.get(lb, {}).get(t.name, (math.nan, math.nan))[0] for lb in labels]
        + [v.per_trial.get(lb, {}).get(t.name, (math.nan, math.nan))[1] for lb in labels]
        for n, t in zip(names, v.trials)
    ]
    head = ["trial"] + [f"position RMS, {F.MODEL_TEXT.get(lb, lb)} (mm)" for lb in labels]
    head += [f"attitude RMS, {F.MODEL_TEXT.get(lb, lb)} (deg)" for lb in labels]
    return html_table(head, rows)


def _channel_table(v: ComparisonView) -> str:
    labels = _labels(v)
    rows = [[f"{c.label} ({c.unit})"] + [v.channel_rms.get(lb, {}).get(c.key) for lb in labels] for c in v.channels]
    return html_table(["channel"] + [f"RMS, {F.MODEL_TEXT.get(lb, lb)}" for lb in labels], rows)


def _flight_figures(
    page: Page, v: ComparisonView, d: Path, groups: Sequence[str] = MAIN_GROUPS, more: bool = True
) -> None:
    """Per trial: the main channels (zoomable, phases shaded), the other channels, the ground track and the 3-D flight."""
    main = [c for c in v.channels if c.group in groups]
    rest = [c for c in v.channels if c.group not in groups]
    for ts in v.trials:
        s = _slug(ts.name)
        page.heading(f"Trial {ts.name}" + (" (held out of the fit)" if ts.held_out else ""), 3)
        ex = F.export_channels(ts, main, d / f"{s}_motion")
        page.figure(
            F.channels_figure(ts, main, f"{ts.name}: position and attitude"),
            "Measured (black) and model; drag to zoom, double-click to reset. Attitude drawn continuous "
            "(no 180/360 deg branch jumps); phases shaded.",
            ex,
        )
        if more and rest:
            page.figure(F.channels_figure(ts, rest, f"{ts.name}: body velocities, rates, rotor speed"), "")
        ex = F.export_ground_track(ts, d / f"{s}_ground_track")
        page.figure(
            F.ground_track_figure(ts, f"{ts.name}: ground track"), "Cross range against range, equal scales.", ex
        )
        page.figure(F.flight_3d_figure(ts, f"{ts.name}: the flight in 3-D"), "Drag to turn, scroll to zoom.")


def _finish(page: Page, view, d: Path) -> Path:
    save_view(view, d / VIEW_FILE)
    return page.write(d)


# ---- compare -----------------------------------------------------------------------------------
def compare_verdict(v: ComparisonView) -> str:
    """The compare finding in one sentence: the error and the phase that carries most of it."""
    lb = _labels(v)[0]

    def share(r):  # squared error carried by a phase: RMS^2 x duration
        e = r.position_mm.get(lb)
        return (e * e * r.duration_s) if e is not None and math.isfinite(e) and r.duration_s else 0.0

    worst = max(v.phases, key=share)
    n = len(v.trials)
    return (
        f"Over {n} trial{'s' if n != 1 else ''} the {F.MODEL_TEXT.get(lb, lb)} is off by {sig(v.position_mm[lb])} mm RMS "
        f"in position and {sig(v.attitude_deg[lb])} deg RMS in attitude; most of the position error is in "
        f"{worst.phase} ({sig(worst.position_mm.get(lb))} mm RMS over {sig(worst.duration_s)} s)."
    )


def compare_page(v: ComparisonView, directory: str | Path) -> Path:
    """The compare report: verdict, overall/phase/channel tables, every trial's figures."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    page = Page("rotochute compare")
    page.verdict(compare_verdict(v), _overall_table(v))
    page.text(f"Model: {v.model}. Error = simulated minus measured.")
    for n in v.notes:
        page.text(n, "note")
    page.heading("By phase")
    page.raw(_phase_table(v))
    page.heading("By trial")
    page.raw(_trial_table(v))
    page.heading("By channel")
    page.raw(_channel_table(v))
    page.heading("The flights")
    _flight_figures(page, v, d)
    return _finish(page, v, d)


# ---- diagnose ----------------------------------------------------------------------------------
def _steps_table(steps: Sequence[Step]) -> str:
    rows = [[s.label, s.detail, s.position_mm, s.attitude_deg] for s in steps]
    return html_table(["step", "fitted", "position error (mm RMS)", "attitude error (deg RMS)"], rows)


def diagnose_page(v: DiagnosisView, directory: str | Path) -> Path:
    """The diagnose report: verdict, the error after each step of the explanation, candidates, residual loads."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    page = Page("rotochute diagnose")
    page.verdict(v.verdict, _steps_table(v.steps))
    if v.confounded:
        page.text("Confounded (explain the same thing): " + "; ".join(" and ".join(c) for c in v.confounded), "note")
    page.heading("The error falling, step by step")
    ex = F.export_steps(v.steps, d / "error_steps")
    page.figure(
        F.steps_figure(v.steps, "output error after each step of the explanation"),
        "RMS error of the model's replay (diagnose's restart policy) with everything up to each step; "
        "held-out trials dashed.",
        ex,
    )
    page.heading("Candidates")
    rows = [
        [
            i + 1,
            c["name"],
            c["kind"],
            pct(c["explained"]),
            pct(c["error_drop"]) if c.get("replayed", True) else "- (by loads)",
            c["shown"],
        ]
        for i, c in enumerate(v.candidates[:15])
    ]
    page.raw(html_table(["rank", "candidate", "kind", "explained", "error drop", "fitted"], rows))
    page.heading("Where the error is")
    page.raw(
        html_table(["phase", "channel", "share"], [[w["phase"], w["channel"], pct(w["share"])] for w in v.where[:8]])
    )
    if any(r.get("smallest_share") for r in v.visibility):
        page.heading("What these trials could have shown")
        ex = F.export_visibility(v.visibility, d / "visibility")
        page.figure(
            F.visibility_figure(v.visibility, "the smallest size of each effect left out that these trials show"),
            "Each library effect the explanation lacks, replayed at its typical size on the explained model: below "
            "its bar the search could not take it (a bound: a landing's chaos and other terms hide more). Red: "
            "not even at its typical size; a flight planned with rotochute plan --identify can show it.",
            ex,
        )
    page.heading("Residual loads")
    page.text(
        "Needed (from the measured motion) minus model loads, per axis; the grey band is the noise floor of each "
        "phase and axis (the residual the pipeline gives when the model is right); orange, the loads of the fitted explanation."
    )
    for rs in v.residuals:
        ex = F.export_residuals(rs, d / f"{_slug(rs.name)}_residual_loads")
        page.figure(F.residual_figure(rs, f"{rs.name}: residual loads"), "", ex)
    return _finish(page, v, d)


# ---- fit / calibrate ---------------------------------------------------------------------------
def fit_verdict(v: FitView) -> str:
    """The fit finding in one sentence: what was fitted to what, and how far the error fell."""
    b, a = v.before, v.after
    vals = ", ".join(f"{k} = {sig(x)}" for k, x in v.params.items())
    drop = 1.0 - a["rms_position_mm"] / b["rms_position_mm"] if b["rms_position_mm"] else math.nan
    return (
        f"{v.title[0].upper() + v.title[1:]} gives {vals}: the position error falls from {sig(b['rms_position_mm'])} "
        f"to {sig(a['rms_position_mm'])} mm RMS ({pct(drop)} less), the attitude error from "
        f"{sig(b['rms_attitude_deg'])} to {sig(a['rms_attitude_deg'])} deg."
    )


def _fit_steps(v: FitView) -> list[Step]:
    """The error as given, then the best so far after each evaluation of the least squares (one point per evaluation)."""
    out = [Step("as given", v.before["rms_position_mm"], v.before["rms_attitude_deg"])]
    best = None
    for s in v.evaluations:
        cost = math.hypot(s.position_mm, 10.0 * s.attitude_deg)
        if best is None or cost < best[0]:
            best = (cost, s)
        out.append(Step(s.label, best[1].position_mm, best[1].attitude_deg, best[1].trials, best[1].held_out))
    return out


def fit_page(v: FitView, directory: str | Path, command: str = "fit") -> Path:
    """The fit (or calibrate) report: verdict, values with intervals, the error per evaluation, before/after by channel
    and by phase (a table and a figure)."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    page = Page(f"rotochute {command}")
    rows = [[k, x, v.ci95.get(k)] for k, x in v.params.items()]
    page.verdict(fit_verdict(v), html_table(["parameter", "fitted (SI)", "95 % interval +-"], rows))
    for w in v.warnings:
        page.text(f"warning: {w}", "note")
    if v.evaluations:
        page.heading("The error falling, evaluation by evaluation")
        steps = _fit_steps(v)
        ex = F.export_steps(steps, d / "error_per_evaluation", "model evaluation")
        page.figure(
            F.steps_figure(steps, "best output error so far", "model evaluation"),
            "Least-squares evaluations (Jacobian columns included); the best point so far, pooled and per trial"
            + (", held-out trials dashed." if v.held_out else "."),
            ex,
        )
    page.heading("Before and after")
    b, a = v.before, v.after
    rows = [
        ["position (mm RMS)", b["rms_position_mm"], a["rms_position_mm"]],
        ["attitude (deg RMS)", b["rms_attitude_deg"], a["rms_attitude_deg"]],
    ]
    pc = v.per_channel
    unit = {"x": "mm", "y": "mm", "z": "mm", "rotor_speed_rpm": "rpm"}
    rows += [
        [f"{c}, noise-floor weighted ({unit.get(c, 'deg')})", pc["before"].get(c), pc["after"].get(c)]
        for c in pc.get("before", {})
    ]
    pp = v.per_phase or {}
    for ph, pos, att in F.phase_rows(pp):
        rows += [[f"{ph}: position (mm RMS)", *pos], [f"{ph}: attitude (deg RMS)", *att]]
    page.raw(html_table(["error", "before", "after"], rows))
    if pp.get("before") and pp.get("after"):
        page.heading("Where the error went, phase by phase")
        page.figure(
            F.phase_error_figure(pp),
            "The error in each phase of the trials, the model as given beside the fitted one (a pooled error can "
            "fall while one phase's rises).",
            F.export_phase_error(pp, d / "error_per_phase"),
        )
    return _finish(page, v, d)


def calibrate_page(v: FitView, directory: str | Path) -> Path:
    """The calibrate report (the model's constants fitted jointly): as the fit page."""
    return fit_page(v, directory, "calibrate")


# ---- plan --------------------------------------------------------------------------------------
def plan_page(v: PlanView, directory: str | Path) -> Path:
    """The plan report: the trial to fly next in a sentence, the ranked menu, the commands."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    page = Page("rotochute plan")
    identify = v.mode == "parameters"  # D-optimal: the flights shrink the joint interval of v.between
    if v.trials:
        top = v.trials[0]
        sentence = f"Fly trial #1 next: {top.get('why', '')}".strip()
        if not identify and top.get("predicted_separation_mm") is not None:
            sentence += f" (predicted separation {sig(top['predicted_separation_mm'])} mm)."
    else:
        sentence = "No feasible trial " + ("informs the parameters." if identify else "separates the explanations.")
    col = "interval_shrink" if identify else "predicted_separation_mm"
    rows = [
        [i + 1, t.get("kind", ""), t.get("score"), t.get(col), t.get("why", "")] for i, t in enumerate(v.trials[:20])
    ]
    head = "joint interval after (x)" if identify else "separation (mm)"
    page.verdict(sentence, html_table(["rank", "flight", "score", head, "why"], rows))
    if v.between:
        page.text(("Identifying: " if identify else "Between: ") + (", " if identify else " and ").join(v.between))
    if v.trials:
        page.heading("Commands of the best trials")
        page.figure(F.plan_figure(v.trials), "The planned commands (rotor speed, internal-mass angle).")
    return _finish(page, v, d)


# ---- story -------------------------------------------------------------------------------------
def story_verdict(
    before: ComparisonView, after: ComparisonView, fit: FitView | None, diag: DiagnosisView | None
) -> str:
    """The story in one sentence: what the model lacked, the fitted value, how far the error fell."""
    b, a = next(iter(before.position_mm.values())), next(iter(after.position_mm.values()))
    ba, aa = next(iter(before.attitude_deg.values())), next(iter(after.attitude_deg.values()))
    drop = 1.0 - a / b if b else math.nan
    what = ""
    if diag is not None and diag.best:
        what = f"The model lacked {diag.best}"
        if fit is not None:
            what += " (fitted: " + ", ".join(f"{k} = {sig(x)}" for k, x in fit.params.items()) + ")"
        what += "; with it"
    elif fit is not None:
        what = f"After {fit.title}"
    else:
        what = "After the change"
    return (
        f"{what} the position error falls from {sig(b)} to {sig(a)} mm RMS ({pct(drop)} less) and the attitude "
        f"error from {sig(ba)} to {sig(aa)} deg RMS."
    )


def _load(directory: Path | None):
    if directory is None or not (Path(directory) / VIEW_FILE).exists():
        return None
    return load_view(Path(directory) / VIEW_FILE)


def story_page(
    directory: str | Path,
    compare_before: str | Path,
    compare_after: str | Path,
    diagnose: str | Path | None = None,
    fit: str | Path | None = None,
    calibrate: str | Path | None = None,
    plan: str | Path | None = None,
    intro: str = "",
) -> Path:
    """The story page in directory: the verdict and its numbers, the flights before/after, the error falling, residual loads, phases; links the command pages in order."""
    from rotochute_sim.reports.adapters import merge_comparisons

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    vb, va = _load(Path(compare_before)), _load(Path(compare_after))
    if vb is None or va is None:
        raise FileNotFoundError(f"story: no {VIEW_FILE} in {compare_before} or {compare_after}")
    vd = _load(Path(diagnose)) if diagnose else None
    vf = _load(Path(fit)) if fit else None
    vc = _load(Path(calibrate)) if calibrate else None
    both = merge_comparisons([_relabel(vb, "before"), _relabel(va, "after")])
    page = Page("rotochute: the error falling")
    page.verdict(story_verdict(both, _relabel(va, "after"), vf, vd), _overall_table(both))
    if intro:
        page.text(intro)
    links = [("compare: the model as given", compare_before)]
    links += [("calibrate: the model's constants", calibrate)] if calibrate else []
    links += [("diagnose: what the model lacks", diagnose)] if diagnose else []
    links += [("fit: the effect's parameters", fit)] if fit else []
    links += [("compare: the fitted model", compare_after)]
    links += [("plan: what to fly next", plan)] if plan else []
    items = "".join(
        f"<li><a href='{html.escape(os.path.relpath(Path(p) / 'index.html', d))}'>{html.escape(t)}</a></li>"
        for t, p in links
    )
    page.raw(f"<nav><h2>The steps, in order</h2><ol>{items}</ol></nav>")
    page.heading("By phase")
    page.raw(_phase_table(both))
    page.raw(_trial_table(both))
    page.heading("The measurement and the model, before and after")
    _flight_figures(page, both, d, more=False)
    page.heading("The error falling")
    steps = [Step("model as given", *_first(both, "before"))]
    if vc is not None:
        steps.append(Step("calibrated", vc.after["rms_position_mm"], vc.after["rms_attitude_deg"]))
    steps.append(Step("fitted", *_first(both, "after")))
    for s, lb in ((steps[0], "before"), (steps[-1], "after")):
        for t in both.trials:
            val = both.per_trial.get(lb, {}).get(t.name)
            if val is not None:
                (s.held_out if t.held_out else s.trials)[t.name] = val
    ex = F.export_steps(steps, d / "error_before_after")
    page.figure(F.steps_figure(steps, "compare: before and after"), "Compare's RMS errors, each trial and pooled.", ex)
    if vd is not None and len(vd.steps) > 1:
        ex = F.export_steps(vd.steps, d / "error_steps")
        page.figure(F.steps_figure(vd.steps, "diagnose: the error after each step of the explanation"), "", ex)
    if vf is not None and vf.evaluations:
        fs = _fit_steps(vf)
        ex = F.export_steps(fs, d / "error_per_evaluation", "model evaluation")
        page.figure(F.steps_figure(fs, "fit: best error so far per evaluation", "model evaluation"), "", ex)
    if vd is not None and vd.residuals:
        page.heading("The residual loads and the fitted effect's loads")
        for rs in vd.residuals:
            ex = F.export_residuals(rs, d / f"{_slug(rs.name)}_residual_loads")
            page.figure(F.residual_figure(rs, f"{rs.name}: residual loads"), "Grey band: each block's noise floor.", ex)
    return page.write(d)


def _first(v: ComparisonView, label: str) -> tuple[float, float]:
    return v.position_mm.get(label, math.nan), v.attitude_deg.get(label, math.nan)


def _relabel(v: ComparisonView, label: str) -> ComparisonView:
    """The view with its (single) model series renamed to label."""

    def one(dct: Mapping) -> dict:
        return {label: next(iter(dct.values()))} if dct else {}

    for t in v.trials:
        t.models, t.restarts = one(t.models), one(t.restarts)
    for r in v.phases:
        r.position_mm, r.attitude_deg = one(r.position_mm), one(r.attitude_deg)
    v.position_mm, v.attitude_deg = one(v.position_mm), one(v.attitude_deg)
    v.position_peak_mm, v.attitude_peak_deg = one(v.position_peak_mm), one(v.attitude_peak_deg)
    v.channel_rms, v.per_trial = one(v.channel_rms), one(v.per_trial)
    return v
