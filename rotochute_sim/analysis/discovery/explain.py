"""The stepwise search for an explanation (Klein & Morelli 2006, ch. 5; docs: DISCOVERY background).

At each step:

1. **shortlist by equation error**: the residual loads left by what is already selected
   (linearised: the selected terms' load columns at their fitted values) are regressed,
   whitened by each block's noise floor, on the selected columns plus each remaining
   candidate's. Each (phase, axis) block that stands out of its noise counts as one unit of
   evidence (its rows scaled by the root of its excess), so the impacts' large residual does
   not drown a small steady moment in flight; the candidates that explain most are shortlisted
   (at least one effect and one constant, when there are any);
2. **decide by output error**: each shortlisted candidate is fitted jointly with everything
   already selected (one Gauss-Newton step on the simulated motion, optimize.screen, from the
   equation-error estimate or, for an effect, its typical size either way, whichever starts
   lower; up to two more on the same Jacobian while the error falls but not yet below the error
   without it), the best are refitted in full (scipy least_squares). The output error is judged by
   size first (mm, and degrees at 10 mm each) and, when nothing pays that way, block-balanced
   (optimize.BlockBalance: every phase x channel block against its own level, one unit each);
   when nothing on the shortlist holds, the effects off it that, unfitted at their typical size
   (either way) on what is selected, already cut the error as much as a step asks (``_heard_by_the_motion``:
   one replay each; a cushion's hardening acts in contact, where its loads at the measured pose
   rank low) are screened and judged the same way;
3. **pay for it**: it must lower the output error by at least MIN_GAIN per parameter it adds,
   the error on trials held out of the fit (leave one trial out) must fall too (or, once terms
   are accepted, the new term alone refitted without each trial must predict it), an effect
   must remove MIN_BLOCK_SHARE of the residual above noise in its best block and its loads must
   not add more than CONTRADICT_RATIO times the residual they remove, each block against its
   noise floor (a wind fitted to a roll moment through its lever arm puts a side force where the
   measured motion has none: ``BlockChange.contradicted``), and a step judged balanced must not
   raise the error by size; of the shortlist the best TRIES are tried in turn; a constant
   accepted at the edge of its plausible range stands in for physics of another form: the
   effects off the shortlist whose loads lie mostly in a phase where it acts (its own largest
   loads, or where it removes most residual) are screened, and the best, fitted in full, takes
   its place if it is ``nearly_as_good`` and passes these checks (``_of_another_form``: an
   effect acting in contact alone ranks low by its loads);
4. **re-check**: an earlier term whose removal leaves the error within REDUNDANT_TOL (by size and
   balanced) is dropped;
5. **confounding**: a runner-up that removes at least half as much and leaves nearly as little
   (``nearly_as_good``: its extra error is within what the winner leaves unexplained above
   noise) and whose fitted load signature
   correlates above CONFOUND_CORR with the winner's, or that wins on some fold of the trials,
   is named beside it if, at the end, it holds for the whole explanation: the runner-up swapped
   in for the winner (everything refitted one Gauss-Newton step) is still nearly as good, its
   extra error within CONFIRM_SLACK of what the explanation leaves above noise.

The search stops when no candidate pays for itself, the error is down to what the model
scores on replicas of the trials made by itself (NOISE_STOP; nothing is left to explain),
or MAX_TERMS are in.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rotochute_sim.analysis import residuals as R
from rotochute_sim.analysis.discovery.candidates import Candidate
from rotochute_sim.analysis.discovery.equation_error import (
    LOAD_JUDGED_PHASES,
    BlockChange,
    EquationError,
    edge_phases,
    evidence,
    judged_elsewhere,
    same_phase_effects,
)
from rotochute_sim.analysis.discovery.optimize import (
    BlockBalance,
    Errors,
    FitOutcome,
    Problem,
    fit,
    judge,
    leave_one_out,
    screen,
)
from rotochute_sim.model.vehicle import Model

SHORTLIST = 8  # candidates decided by output error at each step
MAX_TERMS = 6
MIN_GAIN = 0.015  # a term must cut the combined output error (by size, or balanced) by 1.5 % per parameter ...
MIN_HELDOUT_GAIN = 0.01  # ... and the held-out error by 1 %
REDUNDANT_TOL = 0.01  # an earlier term is dropped if the error without it is within 1 %
CONFOUND_CORR = 0.9  # fitted load signatures correlating above this cannot be told apart (if nearly_as_good)
CONFOUND_NEAR = 0.5  # a runner-up removing less than half of what the winner removes is no alternative
CONFIRM_SLACK = 0.5  # swapped into the whole explanation, a rival may add at most half of what that leaves
NOISE_STOP = 1.5  # the search stops once the error is within 1.5x of what a correct model scores (replicas) ...
NOISE_GAIN = 0.25  # ... and a term must cut at least a quarter of that level
MIN_BLOCK_SHARE = 1.0 / 3.0  # an effect must remove this share of the residual above noise in its best block
EDGE_SLACK = 0.1  # an effect screened within 10 % of a constant that ended at its range edge is fitted in full
TRIES = 3  # shortlisted candidates fitted in full at a step, best first, until one holds on held-out trials
#: a term may raise the (predictability-weighted) error of a measured rotor speed by at most this share (and 1 rpm):
#: the rotor speed is measured on its own (the rotor's markers), so a term that lowers the motion's error by moving
#: the rotor away from it stands in for a thrust law or a load it does not model. Measured 2026-12-25 on the demo's
#: two recordings (a world hiding a climb inflow): the motor's spin-up constants took 71 % off the weighted position
#: error by slowing the climb's rotor, its weighted error 78.6 -> 104.9 rpm, and were taken first
ROTOR_CONTRADICT = 0.1
SCREEN_NFEV = 3  # output-error evaluations of a shortlisted candidate's fit
FULL_NFEV = 10  # ... of the accepted one


@dataclass
class Step:
    """One term of the explanation: the candidate, its fitted values, the errors with everything up to it."""

    candidate: Candidate
    params: dict[str, float]
    sigma: dict[str, float]
    error_after: dict[str, float]
    heldout_after: dict[str, float]
    gain: float  # fall of the combined output error this step brought (share of the error before it)
    folds_won: int = 0  # leave-one-out folds in which this candidate was the best choice
    folds: int = 0
    confounded_with: list[str] = field(default_factory=list)
    blocks: list[dict[str, Any]] = field(default_factory=list)  # where its loads explain the residual
    motion: list[dict[str, Any]] = field(default_factory=list)  # output blocks whose error it lowers most
    judged: str = "size"  # how its output error was judged: "size" (mm as they are) or "balanced" (per block)
    instead_of: dict[str, Any] = field(default_factory=dict)  # the constant at its range edge it took the place of
    #: taken because it holds by itself: the held-out errors with only its own values refitted without each trial
    #: (the earlier terms as fitted), where refitting every term (``heldout_after``) did not fall; else None
    heldout_alone: dict[str, float] | None = None
    #: its values as fitted at its own step (``params``, ``sigma``: those of the whole explanation's joint fit)
    params_at_step: dict[str, float] = field(default_factory=dict)
    #: what put it before the output-error fits: "loads" (the equation error's shortlist) or "motion" (off the
    #: shortlist, unfitted at its typical size it cut the error as a step asks: ``_heard_by_the_motion``)
    found_by: str = "loads"


@dataclass
class Explanation:
    """The explanation: steps in selection order, the errors before, the final joint fit and the evidence."""

    steps: list[Step]
    before: dict[str, float]
    heldout_before: dict[str, float]
    final: FitOutcome | None
    confounded: list[list[str]]
    dropped: list[str]
    stop_reason: str
    screened: list[dict[str, Any]]  # first step: every candidate with its equation-error and output-error figures
    evidence: list[dict[str, Any]]  # per (phase, axis) block: residual before/after in noise units
    predicted: dict[str, list[np.ndarray]] = field(default_factory=dict, repr=False)  # loads of each term per trial
    trials: int = 0  # trials searched (one: nothing could be held out; 0: not said)
    #: candidates fitted in full and refused by a step's check (not in the explanation): name -> why (the last time)
    refused: dict[str, str] = field(default_factory=dict)

    @property
    def held_out(self) -> bool:
        """Whether trials were held out of the fits (not with one trial: its held-out errors are the fitted ones)."""
        return self.trials != 1

    def to_dict(self) -> dict[str, Any]:
        """The explanation as JSON-ready data (selection order)."""
        return {
            "explanation": [
                {
                    "name": s.candidate.name,
                    "kind": s.candidate.kind,
                    "params": s.params,
                    "sigma": s.sigma,
                    "units": s.candidate.units,  # the unit each constant's file gives it (params and sigma: SI)
                    "error_after": s.error_after,
                    "heldout_after": s.heldout_after,
                    "gain": round(s.gain, 4),
                    "folds_won": s.folds_won,
                    "folds": s.folds,
                    "confounded_with": s.confounded_with,
                    "blocks": s.blocks,
                    "motion": s.motion,
                    "judged": s.judged,
                    "instead_of": s.instead_of,
                    "heldout_alone": s.heldout_alone,
                    "params_at_step": s.params_at_step,
                    "found_by": s.found_by,
                }
                for s in self.steps
            ],
            "before": self.before,
            "heldout_before": self.heldout_before,
            "confounded": self.confounded,
            "dropped": self.dropped,
            "stop_reason": self.stop_reason,
            "correlations": self.correlations(),
            "at_bound": self.final.at_bound if self.final is not None else [],
            "evidence": self.evidence,
            "trials": self.trials,
            "held_out": self.held_out,
            "refused": self.refused,
        }

    def correlations(self, above: float = 0.9) -> list[dict[str, Any]]:
        """Pairs of fitted values whose estimates correlate above ``above``: only a combination is identified."""
        f = self.final
        if f is None or len(f.x) < 2:
            return []
        out = []
        for i in range(len(f.names)):
            for j in range(i + 1, len(f.names)):
                if abs(f.corr[i, j]) > above:
                    out.append({"a": f.names[i], "b": f.names[j], "correlation": round(float(f.corr[i, j]), 3)})
        return out


# ---- equation error -----------------------------------------------------------------------------


def _block_champions(ee: EquationError, y: np.ndarray, scored: Sequence[tuple], n_blocks: int) -> list[str]:
    """For each of the n_blocks blocks standing furthest out of their noise, the candidate whose loads, at the
    values fitted over all blocks, remove most of that block (so a steady load in one block finds its candidate
    even when others dominate the total; a candidate fitted to other blocks does not win one by a free
    coefficient there)."""
    S = np.bincount(ee.block_id, weights=y * y, minlength=len(R.PHASES) * 6)
    n = np.bincount(ee.block_id, weights=(ee.y != 0).astype(float), minlength=len(R.PHASES) * 6)
    snr = np.where(n > 0, S / np.maximum(n, 1.0), 0.0)
    fitted = [(c.name, ee.cols[c.name] @ d) for _g, c, d in scored if c.name in ee.cols]
    out: list[str] = []
    for b in np.argsort(-snr)[:n_blocks]:
        if snr[b] <= 2.0:
            break
        rows = ee.block_id == b
        yb = y[rows]
        best, gain = None, 0.0
        for name, sig in fitted:
            r = yb - sig[rows]
            g = float(yb @ yb - r @ r)
            if g > gain:
                best, gain = name, g
        if best is not None and best not in out and gain > 0.25 * float(yb @ yb - n[b]):
            out.append(best)
    return out


def _shortlist(ee: EquationError, y: np.ndarray, sel: Sequence[Candidate], pool: Sequence[Candidate], k: int):
    """Up to k candidates: the best by the blocks of residual they explain jointly with the selected ones (every
    block out of its noise one unit), and the champion of each block standing furthest out of its noise."""
    base_names = [c.name for c in sel]
    _, base_gain = ee.regress(y, base_names, balanced=True)
    scored = []
    for c in pool:
        if c.name not in ee.cols:
            continue
        d, g = ee.regress(y, base_names + [c.name], balanced=True)
        scored.append((g - base_gain, c, d[-len(c.params) :]))
    scored.sort(key=lambda s: -s[0])
    champions = _block_champions(ee, y, scored, len(R.PHASES) * 6)
    top = scored[:2]
    for name in champions:
        if len(top) >= k:
            break
        if all(t[1].name != name for t in top):
            top.append(next(s for s in scored if s[1].name == name))
    for s in scored:  # the rest of the places by the blocks explained
        if len(top) >= k:
            break
        if all(t[1].name != s[1].name for t in top):
            top.append(s)
    for kind in ("effect", "parameter"):  # both kinds get a hearing
        if not any(s[1].kind == kind for s in top):
            more = next((s for s in scored if s[1].kind == kind), None)
            if more is not None:
                top = top[: k - 1] + [more] if len(top) >= k else top + [more]
    return top, scored


def _start(c: Candidate, delta: np.ndarray) -> np.ndarray:
    """A start for the output-error fit: the equation-error estimate, kept inside the bounds."""
    v = c.neutral + delta
    return np.clip(v, c.lower, c.upper)


def _nested(a: Candidate, b: Candidate) -> bool:
    """Two constants' candidates sharing a constant (a group and its member): not rival explanations."""
    return a.kind == b.kind == "parameter" and bool(set(a.params) & set(b.params))


def _best_start(prob: Problem, x_sel: np.ndarray, c: Candidate, delta: np.ndarray) -> np.ndarray:
    """The screen's start: the equation-error estimate or, for an effect, its typical size either way (the
    output error of a landing-dominated trial is rugged; a linear estimate can start on the wrong slope)."""
    starts = [np.concatenate([x_sel, _start(c, delta)])]
    if c.kind == "effect" and np.all(c.scale > 0):
        starts += [np.concatenate([x_sel, np.clip(c.neutral + sg * c.scale, c.lower, c.upper)]) for sg in (1.0, -1.0)]
    if len(starts) == 1:
        return starts[0]
    errs = prob.errors(starts)
    return starts[int(np.argmin([e.cost for e in errs]))]


def nearly_as_good(before_mm: float, winner_mm: float, runner_mm: float, floor_mm: float, slack: float = 1.0) -> bool:
    """Whether a runner-up is an alternative to the winner the trials cannot rank (output errors in mm).

    It must remove at least CONFOUND_NEAR of what the winner removes from ``before_mm`` (else it
    is no alternative), and its extra error must not exceed what the winner itself leaves
    unexplained above the noise floor (at least one floor): a difference smaller than the
    winner's own misfit can come from that misfit, a larger one is the data ranking them. What
    both remove tells nothing, however large, so the second test is on what they leave.
    ``slack``: the share of that misfit allowed (CONFIRM_SLACK for two whole explanations).
    """
    removes = runner_mm - before_mm <= CONFOUND_NEAR * (winner_mm - before_mm)
    return removes and runner_mm - winner_mm <= max(slack * (winner_mm - floor_mm), floor_mm)


def _fold_wins(fo_a: FitOutcome, fo_b: FitOutcome) -> int:
    """In how many leave-one-out folds (training trials) a's fit has the lower error than b's."""
    n = len(fo_a.errors.per_trial)
    if n < 2:
        return 1 if fo_a.cost <= fo_b.cost else 0
    va, vb = fo_a.errors.vector, fo_b.errors.vector
    wins = 0
    for i in range(n):
        keep = np.ones(len(va), bool)
        keep[fo_a.rows[i]] = False
        wins += int(va[keep] @ va[keep] <= vb[keep] @ vb[keep])
    return wins


def _motion_rows(before: Errors, after: Errors, top: int = 3) -> list[dict[str, Any]]:
    """The output blocks (phase x channel) whose error a step lowers most, relative to their level before."""
    b0, b1 = before.block_rms(), after.block_rms()
    rows = []
    for pi, ph in enumerate(R.PHASES):
        for ci, ch in enumerate(R.OUTPUT_CHANNELS[: b0.shape[1]]):
            e0, e1 = b0[pi, ci], b1[pi, ci]
            floor = R.SIGMA_PREDICT_MM / R.CHANNEL_MM[ci]
            if np.isfinite(e0) and np.isfinite(e1) and e0 > 2.0 * floor and e1 < e0:
                rows.append({"phase": ph, "channel": ch, "before": round(float(e0), 3), "after": round(float(e1), 3)})
    rows.sort(key=lambda r: r["after"] / r["before"])
    return rows[:top]


def noise_cost(floors: Sequence[Any]) -> float:
    """The weighted output error (mm, combined as Errors.cost) a correct model scores: its replicas' predictability
    floors through the same weights (residuals.output_error)."""
    num = cnt = 0.0
    for f in floors:
        if f is None or f.err_ms is None:
            continue
        e2 = f.err_ms / (1.0 + f.err_ms / R.SIGMA_PREDICT_MM**2)
        num += float(np.sum(e2))
        cnt += e2.shape[0]
    return math.sqrt(num / cnt) if cnt else 0.0


@dataclass(frozen=True)
class _Search:
    """What stays fixed through one search: the trials' context, the model the terms are added to, each trial's
    length in the error vector, the equation error, the level a correct model scores (mm), the gain a term must
    bring per parameter, the output-error fitter and the progress printer."""

    ctx: Any
    base: Model
    sizes: Sequence[int]
    ee: EquationError | None
    floor_cost: float
    min_gain: float
    fitter: Callable[..., FitOutcome]
    say: Callable[[str], None]
    prior: Mapping[str, float] | None = None  # a calibration's 1-sigma (SI) of the base model's constants

    def problem(self, cands: Sequence[Candidate], balance: BlockBalance | None) -> Problem:
        """The output-error problem of the base model with these candidates, judged under a block balance (and the
        calibration's prior on its constants)."""
        return Problem(self.ctx, self.base, list(cands), self.sizes, balance, self.prior)


def explain(
    ctx: Any,
    base: Model,
    pool: Sequence[Candidate],
    ee: EquationError,
    sizes: Sequence[int],
    before: Errors,
    floor_rms: np.ndarray,
    say: Callable[[str], None] = lambda m: None,
    shortlist: int = SHORTLIST,
    max_terms: int = MAX_TERMS,
    min_gain: float = MIN_GAIN,
    fitter: Callable[..., FitOutcome] = fit,
    balanced: bool = True,
    prior: Mapping[str, float] | None = None,
) -> Explanation:
    """Stepwise search over the pool: add, refit jointly, pay for it on held-out trials, drop what became redundant.

    ``balanced``: a step that finds nothing by size judges the output error block-balanced (optimize.BlockBalance,
    re-estimated from the errors of what is selected so far), each phase x channel block against its own level."""
    sel: list[Candidate] = []
    x_sel = np.zeros(0)
    ref, held_ref = before, before  # errors of what is selected so far, fitted and held out
    cur = before.cost
    steps: list[Step] = []
    confounded: list[list[str]] = []
    rivals: dict[tuple[str, str], tuple[Candidate, np.ndarray]] = {}  # (winner, runner-up): its screened values
    dropped: list[str] = []
    screened: list[dict[str, Any]] = []
    refused: dict[str, str] = {}  # fitted in full and refused by a step's check: why
    stop = f"the limit of {max_terms} terms"
    final: FitOutcome | None = None
    n_trials = len(ctx.trials)
    floor_cost = noise_cost(ctx.floors)
    search = _Search(ctx, base, sizes, ee, floor_cost, min_gain, fitter, say, prior)
    say(f"explain: a correct model would score about {floor_cost:.1f} mm (replicas); the shipped one {cur:.1f} mm")

    for step_no in range(max_terms):
        ref, held_ref = ref.with_balance(None), held_ref.with_balance(None)
        cur = ref.cost
        if cur < NOISE_STOP * floor_cost:
            stop = f"the error ({cur:.1f} mm) is at the level a correct model scores on replicas ({floor_cost:.1f} mm)"
            break
        terms_now = list(zip(sel, np.split(x_sel, np.cumsum([len(c.params) for c in sel])[:-1]) if sel else []))
        y = ee.residual(terms_now)
        left = [c for c in pool if all(c.name != s.name and not _nested(c, s) for s in sel)]
        top, scored = _shortlist(ee, y, sel, left, shortlist)
        if not top:
            stop = "no candidate left"
            break
        say(f"explain: step {step_no + 1}: shortlist " + ", ".join(f"{c.name} ({g:.2f})" for g, c, _ in top))
        # by size first (the largest errors), then each phase x channel block against its own level (a small
        # systematic error in flight, under the large ones of the landings)
        step_bal = BlockBalance.of(ref)  # each block one unit at this step's reference
        metrics = [None, step_bal] if balanced else [None]
        reasons: list[str] = []
        accepted, heard, tried = None, False, top
        for look in ("loads", "motion"):
            if look == "motion":  # nothing on the shortlist holds: the effects off it that the motion hears
                tried = _heard_by_the_motion(search, sel, x_sel, left, top, ref.with_balance(None), step_bal)
                if not tried:
                    break
                heard = True
                say("explain:   heard by the motion (off the shortlist): " + ", ".join(c.name for _g, c, _d in tried))
            for bal in metrics:
                ref, held_ref = ref.with_balance(bal), held_ref.with_balance(bal)
                cur = ref.cost
                label = "balanced" if bal is not None else "by size"
                fits: list[tuple[Candidate, FitOutcome, np.ndarray]] = []
                for _g, c, d in tried:
                    prob = search.problem(sel + [c], bal)
                    fo = screen(prob, _best_start(prob, x_sel, c, d), final, ref)
                    fits.append((c, fo, d))
                    say(f"explain:   {c.name}: {fo.cost:.1f} mm (from {cur:.1f}, {label})")
                if step_no == 0 and bal is None and not heard:
                    screened = _screen_table(scored, fits, cur, ee)
                fits.sort(key=lambda f: f[1].cost)
                accepted, rejected, why = _accept(search, sel, bal, fits, ref, held_ref)
                refused.update(rejected)
                reasons.append(f"{label}{' (heard by the motion)' * heard}: {why}" if why else "")
                if accepted is not None:
                    break
            if accepted is not None:
                break
        if accepted is None:
            stop = "; ".join(r for r in reasons if r) or "no candidate left"
            break
        c, fo, d, held, alone = accepted
        instead: dict[str, Any] = {}
        if c.kind == "parameter" and set(c.labels()) & set(fo.at_bound):
            # a constant the data push to the edge of its plausible range stands in for physics of another form
            other = _of_another_form(search, sel, x_sel, bal, left, top + tried, c, fo, y, final, ref, held_ref)
            if other is not None:
                (c, fo, d, held, alone), screened_other, instead = other
                fits = fits + [screened_other]
        ref_before = ref
        gain = 1.0 - fo.cost / cur if cur > 0 else 0.0
        others = [
            f
            for f in fits
            if f[0].name != c.name and f[0].name not in rejected and not _nested(f[0], c)  # a group and its member
        ]
        # confounding: a runner-up that explains nearly as much the same way
        sig_w = ee.signature(c.name, ee.regress(y, [c.name])[0]) if c.name in ee.cols else None
        conf = []
        wins = _fold_wins(fo, others[0][1]) if others else n_trials
        screened_cost = next((f[1].cost for f in fits if f[0].name == c.name), fo.cost)  # as the runner-ups: screened
        for c2, fo2, _d2 in others:
            if not nearly_as_good(cur, screened_cost, fo2.cost, floor_cost):
                continue
            corr = 0.0
            if sig_w is not None and c2.name in ee.cols:
                s2 = ee.signature(c2.name, ee.regress(y, [c2.name])[0])
                den = float(np.linalg.norm(sig_w) * np.linalg.norm(s2))
                corr = abs(float(sig_w @ s2) / den) if den > 0 else 0.0
            flips = _fold_wins(fo, fo2) < n_trials
            if corr > CONFOUND_CORR or flips:
                conf.append(c2.name)
                confounded.append([c.name, c2.name])
                rivals[(c.name, c2.name)] = (c2, fo2.x[len(fo2.x) - len(c2.params) :])
                say(f"explain:   {c.name} and {c2.name} are confounded (signature corr {corr:.2f}, flips {flips})")
        sel.append(c)
        x_sel = fo.x
        final = fo
        ref, held_ref = fo.errors, _held_reference(held_ref, held, alone)
        cur = fo.cost
        terms = fo.terms
        y_after = ee.residual([(t.candidate, t.values) for t in terms])
        y_without = ee.residual([(t.candidate, t.values) for t in terms if t.candidate.name != c.name])
        steps.append(
            Step(
                c,
                terms[-1].as_dict(),
                _sigma(fo, c),
                fo.errors.summary(),
                held.summary(),
                gain,
                wins,
                n_trials,
                conf,
                BlockChange.of(ee, y_without, y_after).rows(),
                _motion_rows(ref_before, fo.errors),
                "balanced" if bal is not None else "size",
                instead,
                alone.summary() if alone is not None else None,
                terms[-1].as_dict(),
                "motion" if heard else "loads",
            )
        )
        by_itself = f" ({alone.cost:.1f} mm by itself)" if alone is not None else ""
        say(f"explain: + {c.name}: {cur:.1f} mm, held out {held.cost:.1f} mm{by_itself}")
        # re-check earlier terms: one that no longer pays is dropped
        if len(sel) >= 2:
            sel, x_sel, final, cur, dropped_now = _drop_redundant(search, sel, x_sel, fo, bal, balanced)
            ref = final.errors
            if dropped_now:
                dropped += dropped_now
                steps = [s for s in steps if s.candidate.name not in dropped_now]
                say(f"explain: - {', '.join(dropped_now)} (redundant now)")
    # each term's values are those of the whole explanation fitted jointly: what the model needs all together (a term
    # fitted early takes up part of what a later one explains; its values then are kept as params_at_step)
    for st in steps if final is not None else []:
        st.params = next(t.as_dict() for t in final.terms if t.candidate.name == st.candidate.name)
        st.sigma = _sigma(final, st.candidate)
    # a pair both of which the explanation needed is not a choice between them; one whose runner-up, swapped into
    # the whole explanation, does clearly worse is not one either (judged at its step, the winner's misfit was
    # that of a partial explanation)
    chosen = {st.candidate.name for st in steps}
    confounded = [p for p in confounded if not (p[0] in chosen and p[1] in chosen)]
    if final is not None and confounded:
        confounded = _confirmed(search, sel, final, confounded, rivals)
    kept = {tuple(p) for p in confounded}
    for st in steps:
        st.confounded_with = [n for n in st.confounded_with if (st.candidate.name, n) in kept]
    ev_after = ee.residual([(t.candidate, t.values) for t in final.terms]) if final is not None else ee.y
    pred = {t.candidate.name: ee.predicted(t.candidate, t.values) for t in (final.terms if final else [])}
    pred = {k: v for k, v in pred.items() if v is not None}
    return Explanation(
        steps,
        before.summary(),
        before.summary(),
        final,
        confounded,
        dropped,
        stop,
        screened,
        evidence(ee, ee.y, ev_after, floor_rms),
        pred,
        n_trials,
        {k: v for k, v in refused.items() if k not in chosen},
    )


def _accept(s: _Search, sel, bal, fits, ref, held_ref):
    """The best screened candidate (of the first TRIES) that pays for itself and lowers the held-out error (and,
    judged balanced, does not raise the error by size): ((candidate, full fit, start delta, held-out errors,
    held-out errors of it alone where it was taken for holding by itself, else None) or None, the candidates
    refused with why, why none). ``ref``, ``held_ref``: the errors before the step, fitted and held out."""
    cur, held_cost = ref.cost, held_ref.cost
    rejected: dict[str, str] = {}  # candidate -> why it was refused
    reasons: list[str] = []

    def refuse(c: Candidate, why: str) -> None:
        reasons.append(why)
        s.say(f"explain:   {why}")
        rejected[c.name] = why

    for c, fo, d in fits[:TRIES]:
        gain = 1.0 - fo.cost / cur if cur > 0 else 0.0
        if not pays_for_itself(cur, fo.cost, len(c.params), s.floor_cost, s.min_gain):
            reasons.append(
                f"no candidate cuts the error by {s.min_gain:.1%} per parameter and {NOISE_GAIN * s.floor_cost:.1f} mm "
                f"(best: {c.name}, {gain:.1%})"
            )
            break
        prob = s.problem(sel + [c], bal)
        fo = s.fitter(prob, fo.x, max_nfev=FULL_NFEV)
        if bal is not None:  # balanced: what it corrects in its own blocks must not cost the motion as a whole
            size_now, size_then = fo.errors.with_balance(None).cost, ref.with_balance(None).cost
            if size_now > size_then * (1.0 + REDUNDANT_TOL):
                refuse(c, f"{c.name} raises the error by size ({size_then:.1f} -> {size_now:.1f} mm)")
                continue
        moved = rotor_moved_away(ref, fo.errors)
        if moved is not None:
            refuse(
                c,
                f"{c.name} lowers the error by moving the rotor speed away from the measured one (weighted "
                f"{moved[0]:.1f} -> {moved[1]:.1f} rpm): a stand-in for a thrust or load it does not model",
            )
            continue
        if c.kind == "effect" and c.name in s.ee.cols:  # missing physics explains its own block ...
            change = BlockChange.of_last(s.ee, fo.terms)
            bad, ratio, where = change.contradicts()
            if bad:  # ... and puts no load where the measured motion shows none
                refuse(
                    c,
                    f"{c.name} lowers the error but its loads contradict the measured ones: they add {ratio:.1f}x the "
                    f"residual they remove (most on {where}), each block against its noise floor",
                )
                continue
            rows = change.rows(top=1, phases=LOAD_JUDGED_PHASES)
            share = rows[0]["share"] if rows else 0.0
            if share < MIN_BLOCK_SHARE and not judged_elsewhere(s.ee, c.name, fo.terms[-1].values - c.neutral):
                refuse(
                    c,
                    f"{c.name} lowers the error but explains only {share:.0%} of the residual above noise in the "
                    "block where it acts most (a stand-in, not the missing physics)",
                )
                continue
        held = leave_one_out(prob, fo)
        if held.cost > held_cost * (1.0 - MIN_HELDOUT_GAIN) and sel:
            # with few trials a fold refitting every term at once can fall into another chaotic landing; the new
            # term holds if, fitted without each trial (the accepted terms as fitted), it predicts that trial
            own = leave_one_out(prob, fo, free=slice(len(fo.x) - len(c.params), None))
            if own.cost <= cur * (1.0 - MIN_HELDOUT_GAIN):
                s.say(f"explain:   {c.name} holds on held-out trials by itself ({cur:.1f} -> {own.cost:.1f} mm)")
                return (c, fo, d, held, own), rejected, ""
        if held.cost > held_cost * (1.0 - MIN_HELDOUT_GAIN):
            refuse(
                c,
                f"{c.name} lowers the fitted error ({cur:.1f} -> {fo.cost:.1f} mm) but not the error on held-out "
                f"trials ({held_cost:.1f} -> {held.cost:.1f} mm)",
            )  # over-fits: not a rival explanation either
            continue
        return (c, fo, d, held, None), rejected, ""
    return None, rejected, "; ".join(reasons)


def rotor_moved_away(before: Errors, after: Errors) -> tuple[float, float] | None:
    """(before, after) weighted RMS rotor speed error (rpm) where the trials measure the rotor speed and ``after``
    raises it by more than ROTOR_CONTRADICT (and 1 rpm); else None."""
    b, a = before.summary().get("weighted_rotor_rpm"), after.summary().get("weighted_rotor_rpm")
    if b is None or a is None or a <= b * (1.0 + ROTOR_CONTRADICT) or a - b <= 1.0:
        return None
    return float(b), float(a)


def pays_for_itself(before_mm: float, after_mm: float, p: int, floor_cost: float, min_gain: float = MIN_GAIN) -> bool:
    """Whether an error falling from before_mm to after_mm is what a step asks of a term of p parameters: a cut of
    at least min_gain per parameter of the error before, and of NOISE_GAIN of the replicas' level (floor_cost, mm)."""
    cut = before_mm - after_mm
    return cut >= min_gain * p * before_mm and cut >= NOISE_GAIN * floor_cost


def _heard_by_the_motion(
    s: _Search, sel, x_sel, left, top, ref: Errors, bal: BlockBalance
) -> list[tuple[float, Candidate, np.ndarray]]:
    """The effects off the shortlist (``top``) that, unfitted at their typical size either way (as the screen's start:
    the typical values and their mirror through neutral, where the bounds allow it) on what is selected, cut the
    output error (``ref``, by size) as much as a step asks of a term (``pays_for_itself``), by size or balanced
    (``bal``, the step's block balance); as
    shortlist entries (the cut by size, the candidate, the offset from neutral of the way that cuts most), largest
    cut first. One replay per effect, way and trial, in one batch. The shortlist ranks by loads at the measured pose,
    where an effect acting in contact (a cushion's hardening) or through the motion it changes shows little; its
    replay shows it."""
    on = {t[1].name for t in top}
    ways: list[tuple[Candidate, np.ndarray]] = []
    for c in left:
        typ = c.typical() if c.kind == "effect" and c.name not in on else None
        if typ is None:
            continue
        mirror = np.clip(2.0 * c.neutral - typ, c.lower, c.upper)
        ways += [(c, typ)] + ([(c, mirror)] if not np.allclose(mirror, c.neutral) else [])
    trials = range(len(s.ctx.measured))
    errs = judge([(s.problem(sel + [c], None), np.concatenate([x_sel, v]), trials) for c, v in ways])
    balanced = ref.with_balance(bal)
    best: dict[str, tuple[float, Candidate, np.ndarray]] = {}
    for (c, v), e in zip(ways, errs):
        p = len(c.params)
        by_size = pays_for_itself(ref.cost, e.cost, p, s.floor_cost, s.min_gain)
        if by_size or pays_for_itself(balanced.cost, e.with_balance(bal).cost, p, s.floor_cost, s.min_gain):
            cut = 1.0 - e.cost / ref.cost if ref.cost > 0 else 0.0
            if c.name not in best or cut > best[c.name][0]:
                best[c.name] = (cut, c, v - c.neutral)
    return sorted(best.values(), key=lambda t: -t[0])


def _held_reference(before: Errors, held: Errors, alone: Errors | None) -> Errors:
    """The held-out errors the next term must beat: the accepted term's (every term refitted without each trial),
    or, where it was taken for holding by itself (``alone``), the errors before it: that step did not lower them,
    and a bar it raised would let the next term through on what this one lost."""
    return held if alone is None else before


def _of_another_form(s: _Search, sel, x_sel, bal, left, top, c, fo, y, final, ref, held_ref):
    """An effect not on the shortlist that does what an accepted constant ended at its range edge for, in the phase
    where that constant acts (``edge_phases``): screened and, if it lowers the error as much within its own range
    and passes the step's checks, taken in its place: ((candidate, full fit, start delta, held-out errors), its
    screen, the constant's name, value and range) or None. The shortlist ranks by loads at the measured pose; an
    effect acting in contact alone ranks low there."""
    if c.name not in s.ee.cols:
        return None
    base_names = [t.name for t in sel]
    fits = []
    for e in same_phase_effects(s.ee, edge_phases(s.ee, fo.terms), left, {t[1].name for t in top}):
        dlt = s.ee.regress(y, base_names + [e.name], balanced=True)[0][-len(e.params) :]
        prob = s.problem(sel + [e], bal)
        fe = screen(prob, _best_start(prob, x_sel, e, dlt), final, ref)
        s.say(f"explain:   {c.name} ends at its range edge; {e.name} there: {fe.cost:.1f} mm")
        fits.append((e, fe, dlt))
    fits = [f for f in sorted(fits, key=lambda f: f[1].cost) if f[1].cost <= fo.cost * (1.0 + EDGE_SLACK)]
    if not fits:
        return None
    e, fe, dlt = fits[0]  # one Gauss-Newton step may fall short of a new form: fitted in full, as the constant was
    full = s.fitter(s.problem(sel + [e], bal), fe.x, max_nfev=FULL_NFEV)
    vals = ", ".join(f"{v:.3g}" for v in full.x[-len(e.params) :])
    s.say(f"explain:   {e.name} fitted in full ({vals}): {full.cost:.1f} mm against {c.name}'s {fo.cost:.1f}")
    if not nearly_as_good(ref.cost, fo.cost, full.cost, s.floor_cost):  # the trials rank the constant first
        return None
    accepted, _, _ = _accept(s, sel, bal, [(e, full, dlt)], ref, held_ref)
    if accepted is None:
        return None
    s.say(f"explain:   {accepted[0].name} in place of {c.name} (at its range edge): {accepted[1].cost:.1f} mm")
    i = next(i for i, n in enumerate(c.labels()) if n in fo.at_bound)
    edge = {
        "name": c.labels()[i],
        "value": float(fo.terms[-1].values[i]),
        "range": [float(c.lower[i]), float(c.upper[i])],
    }
    return accepted, fits[0], edge


def _confirmed(s: _Search, sel, final, pairs, rivals) -> list[list[str]]:
    """The confounded pairs that hold for the whole explanation: the runner-up put in the winner's place (from its
    screened values, everything refitted by one Gauss-Newton step) is nearly as good (``nearly_as_good`` with
    CONFIRM_SLACK) as the explanation, against the explanation without the winner, and (an effect, given the
    search's equation error, if any) its loads there do not contradict the measured ones (``BlockChange.contradicted``)."""
    parts = {t.candidate.name: t.values for t in final.terms}
    bal = final.errors.balance
    out = []
    for a, b in pairs:
        if a not in parts or (a, b) not in rivals:
            continue  # the winner left the explanation (redundant later): no choice left to report
        c2, v2 = rivals[(a, b)]
        # a rival group sharing a constant with a term accepted later (the thrust curve and rotor.thrust_lin)
        # takes that term's place too, from its fitted value
        fitted = {p: v for c in sel if c.name != a for p, v in zip(c.params, parts[c.name])}
        v2 = np.array([fitted.get(p, v) for p, v in zip(c2.params, v2)])
        rest = [c for c in sel if c.name != a and not _nested(c, c2)]
        x_rest = np.concatenate([parts[c.name] for c in rest]) if rest else np.zeros(0)
        keep = [c.name for c in rest]
        cols = [i for i, c in enumerate(c for c in sel for _p in c.params) if c.name in keep]
        known = None  # the others' Jacobian columns from the explanation's last fit (screen takes them as known)
        if rest:
            known = FitOutcome(
                [],
                [final.names[i] for i in cols],
                x_rest,
                final.sigma[cols],
                np.eye(len(cols)),
                [],
                final.errors,
                final.jac[:, cols],
                0,
                final.rows,
            )
        others = [c for c in sel if c.name != a]
        x_others = np.concatenate([parts[c.name] for c in others]) if others else np.zeros(0)
        before = s.problem(others, bal).errors([x_others])[0].cost
        swap = screen(s.problem(rest + [c2], bal), np.concatenate([x_rest, v2]), known)
        # two whole explanations: what both leave is not all that the next term could take (at a step it was)
        ok = nearly_as_good(before, final.cost, swap.cost, s.floor_cost, CONFIRM_SLACK)
        why = ""
        if ok and s.ee is not None and c2.kind == "effect" and c2.name in s.ee.cols:
            bad, _, where = BlockChange.of_last(s.ee, swap.terms).contradicts()
            if bad:
                ok, why = False, f" (its loads there contradict the measured ones, most on {where})"
        s.say(
            f"explain:   {b} in place of {a}: {swap.cost:.1f} mm against {final.cost:.1f} (without {a} "
            f"{before:.1f}): {'confounded' if ok else 'told apart'}{why}"
        )
        if ok:
            out.append([a, b])
    return out


def _sigma(fo: FitOutcome, c: Candidate) -> dict[str, float]:
    out = {}
    for p, label in zip(c.params, c.labels()):
        i = fo.names.index(label)
        out[p] = float(fo.sigma[i])
    return out


def _drop_redundant(s: _Search, sel, x_sel, fo, balance=None, balanced=False):
    """Drop earlier terms whose removal (values back to neutral, the rest refitted briefly) costs < REDUNDANT_TOL,
    by size and (``balanced``) block-balanced too: a term that pays in either way of judging stays."""
    splits = np.cumsum([len(c.params) for c in sel])[:-1]
    parts = np.split(x_sel, splits)
    prob = s.problem(sel, balance)
    trial_x = []
    for j in range(len(sel) - 1):
        xs = [p.copy() for p in parts]
        xs[j] = sel[j].neutral.copy()
        trial_x.append(np.concatenate(xs))
    if not trial_x:
        return sel, x_sel, fo, fo.cost, []
    errs = prob.errors(trial_x)
    metrics = [None, BlockBalance.of(fo.errors)] if balanced else [balance]
    for j, e in enumerate(errs):
        if all(e.with_balance(m).cost <= fo.errors.with_balance(m).cost * (1.0 + REDUNDANT_TOL) for m in metrics):
            keep = [i for i in range(len(sel)) if i != j]
            sel2 = [sel[i] for i in keep]
            x2 = np.concatenate([parts[i] for i in keep])
            prob2 = s.problem(sel2, balance)
            fo2 = s.fitter(prob2, x2, max_nfev=SCREEN_NFEV)
            return sel2, fo2.x, fo2, fo2.cost, [sel[j].name]
    return sel, x_sel, fo, fo.cost, []


def _screen_table(scored, fits, cur: float, ee: EquationError) -> list[dict[str, Any]]:
    """Every candidate at the first step: share of the blocks' excess explained by equation error (blocks weighed
    equally), output-error drop if decided."""
    S, n = ee.blocks(ee.y)
    tot = float(np.sum((S > 2.0 * n) & (n > 0))) or 1.0
    by_name = {c.name: fo for c, fo, _ in fits}
    out = []
    for g, c, d in scored:
        fo = by_name.get(c.name)
        out.append(
            {
                "candidate": c,
                "explained": max(g, 0.0) / tot,
                "start": _start(c, d),
                "fit": fo,
                "error_drop": (1.0 - fo.cost / cur) if fo is not None and cur > 0 else 0.0,
            }
        )
    out.sort(key=lambda r: (-r["error_drop"], -r["explained"]))
    return out
