"""The finding in words: which constants are off and by how much, which effect explains what remains, how sure.

``finding`` writes the text a person acts on from an ``explain.Explanation``; the JSON is the
explanation's ``to_dict()``. Constants come first (a wrong number is cheaper to fix than
missing physics), then the effects with their share of the residual above its noise floor in
the block where they act, then what cannot be told apart, then what remains unexplained.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from rotochute_sim.analysis.discovery.explain import Explanation, Step
from rotochute_sim.analysis.discovery.visibility import Visibility
from rotochute_sim.model.params import UNITS, in_unit

AXIS_WORDS = {
    "F_x": "force along inertial x",  # the residual's forces are in inertial axes (as their noise floors), moments in body axes
    "F_y": "force along inertial y",
    "F_z": "force along inertial z (down)",
    "M_x": "roll moment",
    "M_y": "pitch moment",
    "M_z": "yaw moment",
}
#: a block whose residual stays this far above its noise floor after the explanation is "unexplained"
UNEXPLAINED_SNR = 2.0


#: how a step's cut of the output error was judged, in words (Step.judged)
_JUDGED = {"size": "", "balanced": " (each phase and channel weighed against its own level)"}


def _g(v: float) -> str:
    return f"{v:.4g}"


def _err(d: dict[str, float]) -> str:
    rotor = f", {d['rms_rotor_rpm']:.0f} rpm rotor speed" if d.get("rms_rotor_rpm") is not None else ""
    return f"{d.get('rms_position_mm', float('nan')):.1f} mm, {d.get('rms_attitude_deg', float('nan')):.2f} deg{rotor}"


def _constant_line(s: Step, held_out: bool) -> str:
    moves = []
    for j, key in enumerate(s.candidate.params):
        new = s.params[key]
        old = float(s.candidate.neutral[j])
        sd = s.sigma.get(key, float("nan"))
        unit = s.candidate.units.get(key, "")  # a ratio (a friction, a drag coefficient): no unit printed
        rel = f" ({(new - old) / old:+.1%})" if old else ""
        moves.append(f"{key}: {in_unit(unit, old, new, sep=' -> ')}{rel}, +-{in_unit(unit, sd)} (1 sigma)")
    together = " (together)" if len(moves) > 1 else ""
    held = f", on held-out trials {_held(s)}" if held_out else ""
    # the cut as the search judged it (weighted samples, or balanced blocks), beside the plain RMS of the replays
    cut = f"it cuts the output error{_JUDGED[s.judged]} by {s.gain:.0%}"
    return f"  {'; '.join(moves)}{together}; {cut}; error then {_err(s.error_after)}{held}"


#: a constant the explanation moves further than this many of its calibration's 1-sigma is said to leave it
BEYOND_CALIBRATION = 3.0


def beyond_calibration(exp: Explanation, calibrated: Mapping[str, float] | None) -> list[dict[str, Any]]:
    """The explanation's constants moved from the model's value by more than BEYOND_CALIBRATION of the 1-sigma the
    calibration gave them (``calibrated``: name -> SI sigma, from an overlay's covariance): name, from, to, the
    calibration's sigma (SI) and how many of it, largest first."""
    out = []
    for s in exp.steps:
        if s.candidate.kind != "parameter":
            continue
        for j, key in enumerate(s.candidate.params):
            sd = (calibrated or {}).get(key)
            if not sd or not math.isfinite(sd):
                continue
            old, new = float(s.candidate.neutral[j]), float(s.params[key])
            n = abs(new - old) / sd
            if n > BEYOND_CALIBRATION:
                unit = s.candidate.units.get(key, "")
                out.append({"name": key, "from": old, "to": new, "calibrated_sigma": sd, "sigmas": n, "unit": unit})
    return sorted(out, key=lambda d: -d["sigmas"])


def _beyond_line(rows: Sequence[dict[str, Any]]) -> str:
    moves = []
    for r in rows:
        moves.append(
            f"{r['name']} {in_unit(r['unit'], r['from'], r['to'], sep=' -> ')}, {r['sigmas']:.0f}x its calibrated "
            f"1 sigma ({in_unit(r['unit'], r['calibrated_sigma'])})"
        )
    return (
        "Beyond what the calibration allows: "
        + "; ".join(moves)
        + ". Either the calibration took up part of what the explanation's effects now do (calibrated on these "
        "trials, or on others with the same effect), or the constants trade with them (see the correlations): a "
        "trial that moves one without the other tells them apart."
    )


def _held(s: Step) -> str:
    """The step's held-out errors, and, where it was taken for holding by itself, that check's errors beside."""
    if s.heldout_alone is None:
        return _err(s.heldout_after)
    return (
        f"{_err(s.heldout_after)} with every term refitted, no better than before; it holds by itself (only its "
        f"values refitted without each trial): {_err(s.heldout_alone)}"
    )


def _block_words(b: dict[str, Any]) -> str:
    return (
        f"{b['share']:.0%} of the residual above noise on {b['axis']} ({AXIS_WORDS[b['axis']]}) in "
        f"{b['phase']} (residual {b['snr_before']:.1f}x its noise floor, {b['snr_after']:.1f}x after)"
    )


#: an effect whose loads explain less than this share of their best block (one acting in contact, where the loads at
#: the measured pose say little; often one heard by the motion): said so, not as a share of a block it hardly touches
LITTLE_SHARE = 0.05


def _effect_line(s: Step, held_out: bool) -> str:
    c = s.candidate
    vals = ", ".join(
        f"{k} = {_g(v)} +- {_g(s.sigma.get(k, float('nan')))} {c.units.get(k, '')}".rstrip()
        for k, v in s.params.items()
    )
    where = _block_words(s.blocks[0]) if s.blocks else "no block of the residual in particular"
    if (s.found_by == "motion" and not s.blocks) or (s.blocks and s.blocks[0]["share"] < LITTLE_SHARE):
        where = "little of the residual loads (at the measured pose they say little of it; the motion does)"
    conf = (
        f"chosen in {s.folds_won} of {s.folds} leave-one-out folds"
        + ("" if s.folds_won == s.folds else " (a suspicion, not a finding)")
        if s.folds and held_out
        else ""
    )
    held = f"; held out {_held(s)}" if held_out else ""
    eq = f" ({c.equation})" if c.equation else ""
    motion = ", ".join(
        f"{m['channel'].replace('_', ' ')} in {m['phase']} {m['before']:.3g} -> {m['after']:.3g}" for m in s.motion
    )
    instead = ""
    if s.instead_of:
        lo, hi = s.instead_of["range"]
        instead = (
            f"; taken in the place of {s.instead_of['name']}, which the data pushed to the edge of its plausible range "
            f"({_g(s.instead_of['value'])} of {_g(lo)} to {_g(hi)})"
        )
    if s.found_by == "motion":
        instead += (
            "; off the shortlist of loads (its loads at the measured pose say little of it), heard by the motion: "
            "unfitted at its typical size it cut the error as much as a step asks"
        )
    return (
        f"  {c.name}{eq}: {vals}{instead}; it explains {where}; in the motion it corrects {motion or 'no block in particular'}; "
        f"it cuts the output error{_JUDGED[s.judged]} by {s.gain:.0%} "
        f"(then {_err(s.error_after)}{held})" + (f"; {conf}." if conf else ".")
    )


def _subject(P: Any) -> str:
    """Which model the verdict speaks of: the shipped one, or the one with the files (overlays, --set) that changed
    its parameters."""
    changed = sorted(
        {
            e.file
            for sec in (P.entries.values() if P is not None else ())
            for e in sec.values()
            if e.source.startswith("set by ")
        }
    )
    return f"The model with {', '.join(changed)}" if changed else "The shipped model"


def finding(
    exp: Explanation,
    signature: dict[str, Any] | None,
    P: Any = None,
    visibility: Sequence[Visibility] = (),
    beyond: Sequence[dict[str, Any]] = (),
    prior_notes: Sequence[str] = (),
    trial_notes: Sequence[str] = (),
) -> str:
    """The verdict: constants off, missing effects, confounded pairs, what remains, what the trials cannot show (one
    paragraph each); ``beyond``: the constants moved beyond their calibration (``beyond_calibration``);
    ``prior_notes``: how the calibrations were taken as prior (prior.Prior.notes); ``trial_notes``: what the
    replays say of the trials themselves (a hop started while the vehicle still rocked: Replay.unsettled_text)."""
    consts = [s for s in exp.steps if s.candidate.kind == "parameter"]
    effects = [s for s in exp.steps if s.candidate.kind == "effect"]
    out = [f"{_subject(P)} misses the motion by {_err(exp.before)} (RMS over the trials)."]
    out += [f"{n[0].upper()}{n[1:]}." for n in trial_notes]
    if prior_notes:
        out.append("Calibration as prior (--prior): " + "; ".join(prior_notes) + ".")
    if consts:
        out.append("Constants that are off (refitted jointly by output error, within their ranges in params/):")
        out += [_constant_line(s, exp.held_out) for s in consts]
    if effects:
        out.append("Then the model most likely lacks:" if consts else "The model most likely lacks:")
        out += [_effect_line(s, exp.held_out) for s in effects]
    for a, b in exp.confounded:
        out.append(
            f"'{a}' and '{b}' explain the same thing in these trials (their fitted loads have the same shape, or the "
            f"choice flips between folds): it is '{a}' or '{b}'; a trial that moves one without the other "
            "(another rotor speed, climb rate or landing) tells them apart."
        )
    for c in exp.correlations():
        out.append(
            f"{c['a']} and {c['b']} are correlated ({c['correlation']:+.2f}): only a combination of them is identified."
        )
    if beyond:
        out.append(_beyond_line(beyond))
    if exp.final is not None and exp.final.at_bound:
        out.append(
            "At the edge of its plausible range (the data want more; check the range or the model): "
            + ", ".join(exp.final.at_bound)
            + "."
        )
    if not effects:
        out.append(_unexplained(exp, signature, none_found=True))
    else:
        rest = _unexplained(exp, signature, none_found=False)
        if rest:
            out.append(rest)
    unseen = [v for v in visibility if not v.seen]
    refused = getattr(exp, "refused", {}) or {}  # fitted and turned away by a step's check: why
    out += _visibility_lines(visibility, refused)
    if not exp.held_out:
        out.append(
            "One trial: nothing could be held out of the fits, so every term is judged on the error it was fitted to "
            "and nothing checks it against over-fitting. Diagnose two or more trials (recordings of other flights), "
            "or a recording of several hops with --folds hops (each hop held out in turn), for that check."
        )
    free = " ".join(k for s in consts for k in s.candidate.params)
    if effects:  # the whole explanation, fitted jointly from its values (a fit of the effects alone, from the
        # residual loads, may end in another valley of a landing-dominated error than the one the search found)
        specs = " ".join(
            f"--effect {s.candidate.name}:" + ",".join(f"{k}={_g(v)}" for k, v in s.params.items()) for s in effects
        )
        sets = "".join(
            f" --set {k}={_g(s.params[k] / UNITS.get(s.candidate.units.get(k, ''), 1.0))}"
            for s in consts
            for k in s.candidate.params
        )
        joint = f" --free {free}{sets}" if consts else ""
        out.append(f"Try: rotochute fit TRIAL ... {specs}{joint} --out fitted.yaml")
    elif consts:
        out.append(f"Try: rotochute calibrate TRIAL ... --free {free} --out cal.yaml")
    for a, b in exp.confounded:  # the flight that tells the pair apart (rotochute plan, "What to fly next")
        out.append(f"Try: rotochute plan TRIAL ... --between {a} {b} --out next/")
    # an effect that pays unfitted and that the search did not already fit and refuse
    paying = [v.name for v in visibility if v.pays and v.name not in refused]
    if paying:  # an effect that pays unfitted: fit it beside the explanation's (rotochute fit)
        both = [s.candidate.name for s in effects] + paying
        out.append("Try: rotochute fit TRIAL ... " + " ".join(f"--effect {n}" for n in both))
    if unseen:  # the flight that would show them (rotochute plan --identify)
        ident = " ".join(f"{v.name}.{k}" for v in unseen for k in v.params)
        out.append(f"Try: rotochute plan TRIAL ... --identify {ident} --out next/")
    return "\n".join(out)


def _visibility_lines(visibility: Sequence[Visibility], refused: Mapping[str, str] | None = None) -> list[str]:
    """What the trials could and could not have shown of the effects left out (visibility.visibility); ``refused``:
    the candidates the search fitted and refused, with why (Explanation.refused)."""
    refused = refused or {}

    def size(v: Visibility) -> str:
        return ", ".join(f"{k} {_g(x)}" for k, x in v.smallest_params().items())

    out = []
    unseen = [v for v in visibility if not v.seen]
    if unseen:
        each = "; ".join(
            f"{v.name} (at its typical size it moves the judged motion {v.moves_mm:.1f} mm RMS where the search "
            f"needs a change of {v.needs_mm:.1f} mm to take a term"
            + (
                f"; it could show only from about {v.smallest:.1f}x that size: {size(v)})"
                if math.isfinite(v.smallest)
                else ")"
            )
            for v in unseen
        )
        out.append(
            f"These trials cannot show, at their typical sizes: {each}. That they were not found says nothing of them; "
            "a flight planned to identify them can."
        )
    for v in visibility:
        if v.pays:
            cut = 1.0 - v.error_at_typical_mm / v.error_without_mm if v.error_without_mm > 0 else 0.0
            out.append(
                f"{v.name} at its typical size ({', '.join(f'{k} = {_g(x)}' for k, x in v.params.items())}), "
                f"unfitted, lowers the error from {v.error_without_mm:.1f} to {v.error_at_typical_mm:.1f} mm "
                f"({cut:.0%}), as much as the search asks of a term, though the search did not take it"
                + (
                    f": fitted, it was refused ({refused[v.name]})."
                    if v.name in refused
                    else " (fitted, it failed a step's check, or the search stopped before its last look): fit it "
                    "and judge it on held-out trials."
                )
            )
    seen = [v for v in visibility if v.seen]
    if seen:
        out.append(
            "Below these sizes these trials cannot show the effects left out (a bound, from one replay at the typical "
            "size scaled: the search needs more where a landing's chaos or another term takes the change up): "
            + "; ".join(f"{v.name} {v.smallest:.0%} of typical ({size(v)})" for v in seen)
            + "."
        )
    return out


def _unexplained(exp: Explanation, sig: dict[str, Any] | None, none_found: bool) -> str:
    """What the explanation leaves: the signature of the remaining residual, with its noise floor."""
    worst = next((b for b in exp.evidence if b["after_over_floor"] > UNEXPLAINED_SNR), None)
    if not none_found and worst is None:
        return ""
    if not sig:
        if none_found:
            return "No candidate explains the residual, and none of it stands above its noise floor."
        return ""
    corr = sig.get("correlation")
    if sig.get("grows_with") and corr is not None:
        trend = f"it {'grows' if corr > 0 else 'falls'} with {sig['grows_with']} (correlation {corr:+.2f})"
    else:
        trend = "it follows none of altitude, climb rate, rotor speed, speed, penetration, time"
    floor, unit = sig.get("floor_rms"), sig.get("unit", "")
    fl = f" against a noise floor of {floor:.3g} {unit}" if floor else ""
    times = f" ({sig.get('rms', 0) / floor:.1f}x)" if floor else ""
    head = "No candidate explains the residual" if none_found else "No candidate explains what remains"
    return (
        f"{head}: it stands highest above its noise floor in {sig['phase']}, on the "
        f"{sig.get('axis_words', sig['axis'])} ({sig['axis']}: rms {sig.get('rms', 0):.3g} {unit}{fl}{times}, mean "
        f"{sig.get('mean', 0):+.3g} {unit}; {sig.get('share', 0):.0%} of the residual's power above noise); "
        f"{trend}. Write an effect with that dependence (docs/EFFECTS.md) and rank it with --candidate file.py:Class."
    )
