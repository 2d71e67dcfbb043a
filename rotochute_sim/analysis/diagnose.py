"""`rotochute diagnose TRIAL ...`: where the model fails, and the explanation - which constants are off and which
physical effect it lacks - found by a stepwise search (rotochute_sim.analysis.discovery).

1. where: the model is replayed through every trial (rotochute_sim.analysis.replay, restart
   policy ``landings`` by default); its output error is reported as compare reports it under
   the same policy, and split by phase and channel (position mm, attitude deg, 1 deg counted
   as 10 mm, weighted by the noise floors of replicas of the trials).
2. residual loads: needed (measured motion differentiated, Eqs. 1-5) minus model (at the
   measured state), per axis, judged per phase x axis block against that block's noise floor
   (replicas of the trials made by the model itself).
3. the explanation (discovery.explain): over the library's effects, the user's candidates
   (``--candidate file.py:Class``) and the model's own constants, the candidate that most
   lowers the output error with everything already selected refitted jointly is added
   (equation error shortlists, output error decides), as long as it pays for its
   parameters and lowers the error on trials held out of the fit; an earlier term that
   became redundant is dropped; candidates that cannot be told apart are named together.
   The held-out trials are whole trials, or with ``folds="hops"`` each hop of them: one
   recording of several hops, cut at its hops' starts (``replay.hop_parts``), gets the check too.
   ``best`` is the first physical effect of the explanation (or None).
4. ``candidates``: the first step's table - every candidate with the share of the residual it
   explains by equation error and, for those decided by output error, the error drop.
5. ``visibility`` (discovery.visibility): each library effect left out, replayed at its typical size on the
   explained model: the smallest size these trials could show; the verdict names those they cannot show at their
   typical size and the `rotochute plan --identify` flight that would.
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rotochute_sim.analysis import residuals as R
from rotochute_sim.analysis.discovery import candidates as C
from rotochute_sim.analysis.discovery import differentiate as DF
from rotochute_sim.analysis.discovery import equation_error as EE
from rotochute_sim.analysis.discovery import explain as X
from rotochute_sim.analysis.discovery import noise as N
from rotochute_sim.analysis.discovery import optimize as O
from rotochute_sim.analysis.discovery import prior as PR
from rotochute_sim.analysis.discovery import verdict as V
from rotochute_sim.analysis.discovery import visibility as VIS
from rotochute_sim.analysis.parallel import one_blas_thread
from rotochute_sim.analysis.replay import (
    DEFAULT_RESTART,
    FOLDS,
    error_summary,
    error_text,
    hop_parts,
    measure,
    replay_trials,
)
from rotochute_sim.errors import UserError
from rotochute_sim.model import dynamics as dyn
from rotochute_sim.model.params import in_unit
from rotochute_sim.model.vehicle import Model

if TYPE_CHECKING:  # pragma: no cover - pandas and matplotlib are imported only when a table or figure is asked for
    import pandas as pd
    from matplotlib.figure import Figure


MIN_DROP = 0.5  # a single candidate "explains" when it cuts the output error by half (old ranking's threshold)
MIN_EXPLAINED = 0.05  # ... and explains a share of the (noisy) residual loads
PARAM_PENALTY = 0.03  # per parameter beyond the first (ranking of the first step's table)

#: the model's own numbers that diagnose re-estimates (SI, ``section.key[i]`` for a component)
PARAM_CANDIDATES = C.PARAMETERS

#: differentiators by name (``--smoothing``)
SMOOTHING = {"savgol": DF.SavitzkyGolay(), "gaussian": DF.Gaussian()}


@dataclass
class Candidate:
    """One candidate explanation: an effect or a model parameter, its fitted values and evidence."""

    name: str
    kind: str
    params: dict[str, float]
    explained: float
    error_drop: float
    after: dict[str, float] = field(default_factory=dict)
    sigma: dict[str, float] = field(default_factory=dict)
    equation: str = ""
    loads: list = field(
        default_factory=list, repr=False
    )  # per trial (N,6) fitted loads along the measured motion (N, N m)
    #: decided by output error at the first step (replayed and fitted); else ranked by its loads alone, its values
    #: the equation-error estimate and its error_drop 0 (not measured, not "none")
    replayed: bool = True
    #: the unit each value is printed in (a constant's file unit, an effect's declared one; params stay SI)
    units: dict[str, str] = field(default_factory=dict)

    @property
    def score(self) -> float:
        """Ranking score of a candidate replayed at the first step: output-error drop less a penalty per extra
        parameter."""
        return self.error_drop - PARAM_PENALTY * max(len(self.params) - 1, 0)


@dataclass
class Diagnosis:
    """The result of diagnose: the explanation, the first step's candidate table, where the error is, the verdict."""

    best: str | None
    candidates: list[Candidate]
    where: list[dict[str, Any]]
    residual_where: list[dict[str, Any]]
    signature: dict[str, Any]
    verdict: str
    before: dict[str, Any]
    residuals: list[R.TrialResidual] = field(repr=False, default_factory=list)
    seconds: float = 0.0
    restart: str = DEFAULT_RESTART["diagnose"]
    explanation: X.Explanation | None = None
    floors: list[R.NoiseFloor] = field(repr=False, default_factory=list)
    floor_rms: np.ndarray | None = field(repr=False, default=None)
    folds: str = "trials"  # what the search held out in turn (FOLDS)
    visibility: list[VIS.Visibility] = field(default_factory=list)  # the effects left out at their typical size
    beyond_calibration: list[dict[str, Any]] = field(default_factory=list)  # constants moved beyond their calibration
    prior: PR.Prior = field(default_factory=PR.Prior)  # the calibration the search's fits were held to

    def to_json(self) -> dict[str, Any]:
        """The --json document."""
        exp = self.explanation.to_dict() if self.explanation is not None else {}
        return {
            "best": self.best,
            "restart": self.restart,
            "verdict": self.verdict,
            "before": self.before,
            "explanation": exp.get("explanation", []),
            "confounded": exp.get("confounded", []),
            "refused": exp.get("refused", {}),  # candidates a step fitted and turned away: why
            "heldout_before": exp.get("heldout_before", {}),
            "held_out": exp.get("held_out", len(self.residuals) != 1),  # one trial: nothing could be held out
            "folds": self.folds,
            "trials": [str(r.trial.name) for r in self.residuals],  # what was held out in turn (parts with folds hops)
            "correlations": exp.get("correlations", []),
            "at_bound": exp.get("at_bound", []),
            "dropped": exp.get("dropped", []),
            "stop_reason": exp.get("stop_reason", ""),
            "evidence": exp.get("evidence", []),
            "visibility": [v.to_dict() for v in self.visibility],
            "beyond_calibration": self.beyond_calibration,
            "prior": self.prior.to_dict(),
            "candidates": [
                {
                    "effect": c.name,
                    "kind": c.kind,
                    "params": c.params,
                    "sigma": c.sigma,
                    "explained": round(c.explained, 4),
                    "error_drop": round(c.error_drop, 4),
                    "replayed": c.replayed,
                    "after": c.after,
                }
                for c in self.candidates
            ],
            "where": self.where,
            "residual_where": self.residual_where,
            "signature": self.signature,
            "seconds": round(self.seconds, 1),
        }

    def summary(self) -> str:
        """The text `rotochute diagnose` prints: the error, where it is, the ranked candidates and the verdict."""
        return format_text(self)

    def to_dict(self) -> dict[str, Any]:
        """What `rotochute diagnose --json` prints (to_json)."""
        return self.to_json()

    def to_dataframe(self, table: str | None = None) -> pd.DataFrame:
        """A pandas DataFrame: 'candidates' (default; the first step's ranking), 'explanation' (the selection, in order),
        'evidence', 'visibility' (the effects left out, at their typical size), 'where', 'residual_where',
        'residuals' (per sample, phase a column)."""
        from rotochute_sim.analysis.tables import diagnosis_frame

        return diagnosis_frame(self, table)

    def plot(self) -> Figure:
        """A matplotlib Figure: the candidates' output-error drop over each trial's residual loads (body axes, N, N m)."""
        from rotochute_sim.analysis.plots import diagnosis_figure

        return diagnosis_figure(self)


def load_trials(paths: Sequence[str]) -> list[Any]:
    """Trials from directories (or bags), one-line TrialError if one is bad."""
    from rotochute_sim.trials.load import load_trial

    if not paths:
        raise UserError("give at least one trial")
    return [load_trial(p) for p in paths]


def _where(oe: R.OutputError) -> list[dict[str, Any]]:
    tot = sum(oe.sq.values()) or 1.0
    rows = [{"phase": p, "channel": c, "share": round(v / tot, 4)} for (p, c), v in oe.sq.items() if v > 0]
    return sorted(rows, key=lambda r: -r["share"])


def _excess(rs: Sequence[R.TrialResidual], floors: Sequence[R.NoiseFloor] | None) -> np.ndarray:
    """Weighted residual power above its noise floor per (phase, axis)."""
    E, F = R.block_power(rs, floors)
    return np.clip(E - F, 0.0, None)


def _residual_where(
    rs: Sequence[R.TrialResidual], floors: Sequence[R.NoiseFloor] | None = None
) -> list[dict[str, Any]]:
    """Share of the residual load above the noise floor by phase and axis, largest first."""
    X = _excess(rs, floors)
    tot = float(X.sum()) or 1.0
    rows = [
        {"phase": p, "axis": a, "share": round(float(X[pi, ai]) / tot, 4)}
        for pi, p in enumerate(R.PHASES)
        for ai, a in enumerate(R.LOAD_AXES)
        if X[pi, ai] > 0
    ]
    return sorted(rows, key=lambda r: -r["share"])


FEATURES = ("altitude", "climb rate", "rotor speed", "speed", "penetration", "time")


def signature(
    rs: Sequence[R.TrialResidual],
    floors: Sequence[R.NoiseFloor] | None = None,
    floor_rms: np.ndarray | None = None,
    before: Sequence[R.TrialResidual] | None = None,
) -> dict[str, Any]:
    """Where the residual load above its noise floor lives (phase, axis) and the state it moves with most (|correlation|).

    ``before``: the residual before the explanation's loads were taken off (``rs`` after). A block is then judged
    by the lower of its two levels: what an explanation's constants add where the measurement has nothing (a centre
    of pressure at the edge of its range, moving the pitch moment in powered flight to make up for a roll moment it
    cannot produce) is the explanation's compensation, not the missing physics, which was in the residual before."""
    rw = _residual_where(rs, floors)
    if not rw:
        return {}
    pi, ai = _signature_block(rs, floors, before)
    top = next(
        (w for w in rw if w["phase"] == R.PHASES[pi] and w["axis"] == R.LOAD_AXES[ai]),
        {"phase": R.PHASES[pi], "axis": R.LOAD_AXES[ai], "share": 0.0},
    )
    ys, feats = [], {f: [] for f in FEATURES}
    for r in rs:
        m = (r.phase == pi) & (R.weights(r)[:, ai] > 0)
        if not m.any():
            continue
        ys.append(r.residual[m, ai])  # in the axes its block and noise floor were judged in (forces inertial)
        vel_I = np.einsum("nij,nj->ni", r.T, r.kin.vel_B)
        feats["altitude"].append(-r.kin.pos_I[m, 2])
        feats["climb rate"].append(-vel_I[m, 2])
        feats["rotor speed"].append(r.act[m, 0])
        feats["speed"].append(np.linalg.norm(r.kin.vel_B[m], axis=1))
        feats["penetration"].append(np.clip(-r.out[m, dyn.O_MIN_DEPTH], 0, None))
        feats["time"].append(r.t[m] - r.t[0])
    if not ys:
        return {"phase": top["phase"], "axis": top["axis"]}
    y = np.concatenate(ys)
    corr = {}
    for f, v in feats.items():
        x = np.concatenate(v)
        if np.std(x) > 0 and np.std(y) > 0:
            corr[f] = float(np.corrcoef(x, y)[0, 1])
    grows = max(corr, key=lambda f: abs(corr[f])) if corr else None
    axis_name = V.AXIS_WORDS[top["axis"]]
    fl = float(floor_rms[pi, ai]) if floor_rms is not None and np.isfinite(floor_rms[pi, ai]) else None
    return {
        "phase": top["phase"],
        "axis": top["axis"],
        "axis_words": axis_name,
        "unit": "N" if ai < 3 else "N m",
        "floor_rms": fl,
        "share": top["share"],
        "grows_with": grows,
        "correlation": round(corr.get(grows, 0.0), 3) if grows else None,
        "mean": float(np.mean(y)),
        "rms": float(np.sqrt(np.mean(y**2))),
        "correlations": {k: round(v, 3) for k, v in corr.items()},
    }


def _signature_block(
    rs: Sequence[R.TrialResidual],
    floors: Sequence[R.NoiseFloor] | None,
    before: Sequence[R.TrialResidual] | None = None,
) -> tuple[int, int]:
    """(phase, axis) of the residual's signature: the block that stands highest above its own noise floor (with
    ``before``: the lower of its power before and after the explanation, see ``signature``).

    Evidence per axis against its own noise: a small steady moment in flight whose floor is tiny
    outranks an impact's large force, most of which is floor (pose noise through the contact
    stiffness). Without floors: the phase with the largest residual power, and in it the axis with
    the largest, moments made comparable to forces over the reference diameter.
    """
    E, F = R.block_power(rs, floors)
    if before is not None:
        E = np.minimum(E, R.block_power(before, floors)[0])
    if floors is not None and np.any(F > 0):
        ratio = np.where((F > 0) & (E > F), E / np.maximum(F, 1e-300), 0.0)
        if np.any(ratio > 0):
            pi, ai = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
            return int(pi), int(ai)
    pi = int(np.argmax(E.sum(axis=1)))
    scale = np.r_[np.ones(3), np.full(3, (R.L_REF / R.D_REF) ** 2)]  # weights carry 1/(W L_REF); power: squared
    return pi, int(np.argmax(E[pi] * scale))


@one_blas_thread
def diagnose(
    trials: Sequence[Any],
    model: Model,
    user_candidates: Sequence[str] = (),
    with_params: bool = True,
    quiet: bool = False,
    restart: str = DEFAULT_RESTART["diagnose"],
    diff: DF.Differentiator | None = None,
    floors_of: Any = None,
    folds: str = "trials",
    calibrated: Mapping[str, float] | None = None,
    prior: PR.Prior | None = None,
) -> Diagnosis:
    """Explain the trials' residual by a stepwise search over effects and constants (see the module docstring).
    ``calibrated``: the 1-sigma (SI) a calibration gave the model's constants (``params.covariance_sigmas`` of the
    overlays): the verdict and ``beyond_calibration`` name the constants the explanation moves beyond it.
    ``prior``: the calibration the search's fits are held to (discovery.prior.calibration_prior: from other trials).

    ``diff`` is the differentiator of the measured motion (discovery.differentiate), ``floors_of(model, measured,
    runs, poses)`` the source of the noise floors (default: replicas, discovery.noise.replica_floors). ``folds``:
    what the search holds out, whole trials ("trials") or each hop ("hops": every trial cut at its hops' starts,
    replay.hop_parts, each part a trial of its own; one recording of several hops gets its held-out check).
    """
    t0 = time.time()
    say = (lambda m: None) if quiet else R.progress
    diff = diff or DF.DEFAULT
    prior = prior or PR.Prior()
    if folds not in FOLDS:
        raise R.DiagnoseError(f"folds must be one of {', '.join(FOLDS)}, got {folds!r}")
    if folds == "hops" and restart == "none":
        raise R.DiagnoseError(
            "folds by hop need a replay that restarts at the hops (restart hops or landings, not none)"
        )
    say(f"diagnose: {len(trials)} trial(s): measured states and the model's replay (restart: {restart}) ...")
    measured = [measure(tr, model) for tr in trials]

    def floors_for(ms: Sequence[Any], rr: Sequence[Any], pp: Sequence[R.MarkerPose]) -> list[R.NoiseFloor]:
        if floors_of is not None:
            return floors_of(model, ms, rr, pp)
        return N.replica_floors(model, ms, rr, pp, diff)

    floors = None
    whole_runs = None  # the whole trials' replays, where the folds cut them at their hops
    if folds == "hops":
        whole, parts = measured, [hop_parts(m) for m in measured]
        measured = [p for ps in parts for p in ps]
        say(f"diagnose: folds by hop: {len(whole)} trial(s) cut at their hops' starts into {len(measured)} part(s)")
        if len(measured) == len(whole):
            say("diagnose: warning: no trial has a second hop to cut at: the folds are the trials")
        else:
            # each part's floors are its trial's over the part's span: a replica of a part alone would start
            # exactly at rest where the recording may still rock from the landing before, and promise too much
            say("diagnose: noise floors from replicas of the whole trials ...")
            whole_runs = replay_trials(model, whole, restart)
            wfloors = floors_for(whole, whole_runs, [R.marker_pose(m) for m in whole])
            floors = [
                f.window(float(p.t[0] - m.t[0]), float(p.t[-1] - m.t[0]))
                for m, f, ps in zip(whole, wfloors, parts)
                for p in ps
            ]
    runs = replay_trials(model, measured, restart)
    poses = [R.marker_pose(m) for m in measured]
    rs = R.prepare(measured, model, runs, poses=poses, diff=diff)
    if floors is None:
        say("diagnose: noise floors from replicas of the trials ...")
        floors = floors_for(measured, runs, poses)
    before_e = O.Errors.of_replays(runs, floors)
    oe0 = before_e.pooled()  # the trials' output error (residuals.output_error of the replays, to the bit)
    before = _after(oe0, error_summary(runs), runs)
    say(
        f"diagnose: model output error {error_text(before)} "
        f"(noise-floor weighted {oe0.rms_position_mm:.1f} mm, {oe0.rms_attitude_deg:.2f} deg)"
    )
    ctx = O.share(measured, poses, rs, floors, restart, runs=runs)
    try:
        sizes = before_e.sizes
        pool = C.library(model, user_candidates, with_params)
        say(f"diagnose: loads of {len(pool)} candidates along the measured motion ...")
        snaps = [r.snapshots(model) for r in rs]
        cols = C.load_columns(pool, model, ctx, snaps)
        ee = EE.EquationError(rs, floors, cols)
        frms = N.floor_rms(rs, floors)
        exp = X.explain(ctx, model, pool, ee, sizes, before_e, frms, say=say, prior=prior.sigmas or None)
        say("diagnose: the effects left out, each at its typical size: would these trials show them? ...")
        final = exp.final
        vis = VIS.visibility(
            ctx, model, final.terms if final else [], final.errors if final else before_e, pool, X.noise_cost(floors)
        )
    finally:
        O.release(ctx)
    cands = _table(exp)
    best = next((s.candidate.name for s in exp.steps if s.candidate.kind == "effect"), None)
    sig = signature(_left_after(rs, exp), floors, frms, before=rs)
    beyond = V.beyond_calibration(exp, calibrated)
    # a hop that started while the vehicle still rocked: what its run misses is no missing physics
    rocking = [f"trial {r.name}: {r.unsettled_text()}" for r in (whole_runs or runs) if r.unsettled_hops]
    verdict = V.finding(exp, sig, model.params, vis, beyond, prior.notes, rocking)
    return Diagnosis(
        best,
        cands,
        _where(oe0),
        _residual_where(rs, floors),
        sig,
        verdict,
        before,
        rs,
        time.time() - t0,
        restart,
        exp,
        floors,
        frms,
        folds,
        vis,
        beyond,
        prior,
    )


def _left_after(rs: Sequence[R.TrialResidual], exp: X.Explanation) -> list[R.TrialResidual]:
    """The residuals less the explanation's loads (what remains to be explained)."""
    out = []
    for i, r in enumerate(rs):
        res = r.residual.copy()
        for series in exp.predicted.values():
            res -= series[i]
        out.append(replace(r, residual=res))
    return out


def _table(exp: X.Explanation) -> list[Candidate]:
    """The first step's candidates as the ranked table (effects: "effect", constants: "param")."""
    out = []
    for row in exp.screened:
        c: C.Candidate = row["candidate"]
        fo = row["fit"]
        if fo is not None:
            term = next(t for t in fo.terms if t.candidate.name == c.name)
            vals = term.as_dict()
            sig = {p: float(fo.sigma[fo.names.index(lab)]) for p, lab in zip(c.params, c.labels())}
            after = fo.errors.summary()
        else:
            vals, sig, after = dict(zip(c.params, map(float, row["start"]))), {}, {}
        out.append(
            Candidate(
                c.name,
                "effect" if c.kind == "effect" else "param",
                vals,
                float(row["explained"]),
                float(row["error_drop"]),
                after,
                sig,
                c.equation,
                replayed=fo is not None,
                units=dict(c.units),
            )
        )
    # those replayed (the shortlist) by their score, then the rest by the share of the residual loads they explain
    out.sort(key=lambda c: (not c.replayed, -c.score if c.replayed else -c.explained))
    return out


def _after(oe: R.OutputError | None, summary: dict | None = None, runs: Sequence[Any] = ()) -> dict[str, Any]:
    """residuals.judged_summary of the replays (nothing without an output error)."""
    return {} if oe is None else R.judged_summary(oe, summary or {}, runs)


def write_report(d: Diagnosis, out_dir: str | Path) -> None:
    """Residual-load series (CSV), a figure per trial (phases, noise bands, the explanation's loads) and the result."""
    from rotochute_sim.analysis.discovery import figures

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    pred = d.explanation.predicted if d.explanation is not None else {}
    for i, r in enumerate(d.residuals):
        name = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in str(r.trial.name)) or "trial"
        rb = r.residual_body()
        cols = ["time_s", "phase"] + [f"res_{a}_{'N' if a.startswith('F') else 'Nm'}_body" for a in R.LOAD_AXES]
        cols += [f"expl_{a}_{'N' if a.startswith('F') else 'Nm'}_body" for a in R.LOAD_AXES]
        ex = figures.explained_body(r, [p[i] for p in pred.values()])
        rows = [",".join(cols)]
        for k in range(len(r.t)):
            rows.append(
                ",".join(
                    [f"{r.t[k]:.4f}", R.PHASES[r.phase[k]].replace(" ", "_")]
                    + [f"{v:.6g}" for v in rb[k]]
                    + [f"{v:.6g}" for v in ex[k]]
                )
            )
        (out / f"residual_{name}.csv").write_text("\n".join(rows) + "\n")
        floor = d.floors[i] if i < len(d.floors) else None
        figures.residual_figure(r, floor, {n: p[i] for n, p in pred.items()}, out / f"residual_{name}.png")
    (out / "diagnose.json").write_text(json.dumps(d.to_json(), indent=2))
    (out / "diagnose.txt").write_text(format_text(d))


def format_text(d: Diagnosis) -> str:
    """The human-readable result: the finding first, then where, the residual blocks and the first step's table."""
    lines = [d.verdict, ""]
    lines += ["Where (share of the output error):"]
    for w in d.where[:6]:
        lines.append(f"  {w['phase']:<17} {w['channel']:<12} {w['share']:6.1%}")
    if d.explanation is not None and d.explanation.evidence:
        lines += ["", "Residual loads per block against their noise floors (RMS over floor; before -> after):"]
        for b in d.explanation.evidence[:8]:
            fl = f"floor {b['floor_rms']:.3g} {b['unit']}" if b.get("floor_rms") is not None else ""
            lines.append(
                f"  {b['phase']:<17} {b['axis']:<4} {b['residual_over_floor']:7.2f}x -> {b['after_over_floor']:5.2f}x  {fl}"
            )
    lines += ["", f"{'rank':<5}{'candidate (first step)':<28}{'explained':>10}{'error drop':>12}  fitted"]
    for i, c in enumerate(d.candidates, 1):
        vals = ", ".join(f"{k}={in_unit(c.units.get(k, ''), v)}" for k, v in c.params.items())
        drop = f"{c.error_drop:>12.1%}" if c.replayed else f"{'-':>12}"
        lines.append(f"{i:<5}{c.name:<28}{c.explained:>10.1%}{drop}  {vals}" + ("" if c.replayed else " (by loads)"))
    if d.candidates:
        lines.append(
            "(error drop: the combined output error, each sample weighed by how well a correct model predicts it, "
            "replayed with the candidate after one short fit (a screen), for those on the first step's shortlist; a "
            "term taken is fitted in full and its cut is the explanation's above; '-': ranked by the residual loads "
            "it explains, not replayed, its values their estimate)"
        )
    if d.explanation is not None:
        lines += ["", f"search stopped: {d.explanation.stop_reason}"]
    return "\n".join(lines) + "\n"
