"""The whole plan, as `rotochute plan` and ``rotochute_sim.plan`` make it: competitors, limits, menu, ranking."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from rotochute_sim.analysis.plan.competitors import Misfit, check_candidate, fitted_model, judges_rotor_speed, misfit
from rotochute_sim.analysis.plan.design import effect_key
from rotochute_sim.analysis.plan.menu import build_menu, flight_of_trial
from rotochute_sim.analysis.plan.planner import (
    Limits,
    PlanError,
    PlanResult,
    information,
    plan_discrimination,
    plan_parameters,
)
from rotochute_sim.model.vehicle import Model

#: the menu's parts (params/plan.yaml)
KINDS = ("hop", "two_step", "drop")


def _say(progress: bool, text: str) -> None:
    if progress:
        print(f"rotochute plan: {text}", file=sys.stderr)


def competitors_from_diagnosis(trials: Sequence[Any], model: Model, progress: bool = True) -> tuple[str, list[str]]:
    """('between', [A, B]) from a diagnosis' first confounded pair, else ('identify', [a, b]) of a calibration's
    most correlated constants (the poorly identified combination)."""
    from rotochute_sim.analysis.calibrate import calibrate
    from rotochute_sim.analysis.diagnose import diagnose

    _say(progress, "diagnosing the trials to find what is confounded ...")
    d = diagnose(trials, model, quiet=not progress)
    exp = getattr(d, "explanation", None)
    pairs = list(exp.confounded) if exp is not None else []
    if pairs:
        _say(progress, f"confounded: {' and '.join(pairs[0])}")
        return "between", list(pairs[0])
    _say(progress, "nothing confounded; calibrating to find poorly identified constants ...")
    cal = calibrate(trials, model, quiet=True)
    if cal.correlated:
        worst = max(cal.correlated, key=lambda c: abs(c["correlation"]))
        _say(progress, f"{worst['a']} and {worst['b']} correlate ({worst['correlation']:+.2f})")
        return "identify", [worst["a"], worst["b"]]
    raise PlanError(
        "the diagnosis leaves nothing to tell apart (no confounded pair, no poorly identified constants): "
        "give --between A B or --identify PARAM ..."
    )


def check_request(
    budget: int, between: Sequence[str] | None, identify: Sequence[str] | None, kinds: Sequence[str]
) -> tuple[str, ...]:
    """The request's options, checked before any trial is read (a clear error for a bad one): the menu's parts."""
    if budget < 1:
        raise PlanError(f"--budget must be >= 1, got {budget}")
    if between and identify:
        raise PlanError("give --between A B or --identify PARAM ..., not both")
    if between is not None and len(between) != 2:
        raise PlanError(f"--between takes two candidates, got {len(between)}: {', '.join(between)}")
    kinds = tuple(kinds)
    bad = [k for k in kinds if k not in KINDS]
    if bad or not kinds:
        raise PlanError(f"--kinds: unknown menu part(s) {bad or kinds} (have {', '.join(KINDS)})")
    return kinds


def plan(
    trials: Sequence[Any],
    model: Model,
    between: Sequence[str] | None = None,
    identify: Sequence[str] | None = None,
    budget: int = 5,
    room: str | None = None,
    kinds: Sequence[str] = KINDS,
    workers: int | None = None,
    progress: bool = True,
) -> PlanResult:
    """The flights of the menu (``kinds``) that best tell ``between``'s two explanations apart (effects or
    section.key constants, each fitted to the flown ``trials`` first), or most shrink the joint interval of
    ``identify``'s parameters (section.key or effect.param; D-optimal), best first, at most ``budget``; with neither,
    what a diagnosis leaves confounded or a calibration correlated. ``room`` "LxWxH" in m (default params/plan.yaml)."""
    from rotochute_sim.analysis.plan.competitors import is_parameter

    kinds = check_request(budget, between, identify, kinds)
    for n in between or ():
        check_candidate(model, n)
    not_params = [n for n in identify or () if not is_parameter(model, n) and effect_key(model, n) is None]
    if not_params:
        raise PlanError(
            "--identify takes model parameters (section.key) or effect parameters (effect.param, e.g. "
            f"hardening_cushion.k3); not one: {', '.join(not_params)}"
        )
    limits = Limits.from_params(model.params, room, rotor=judges_rotor_speed(trials, model))
    if limits.rotor:
        _say(progress, "the rotor speed is judged beside the markers (ROTOCHUTE_JUDGE_ROTOR_SPEED=0: markers only)")
    menu = build_menu(model.params, kinds)
    if between:
        mode, names = "between", list(between)
    elif identify:
        mode, names = "identify", list(identify)
    else:
        mode, names = competitors_from_diagnosis(trials, model, progress)
    flown = [flight_of_trial(tr) for tr in trials]
    if mode == "between":
        models, values = [], []
        for n in names:
            _say(progress, f"fitting {n} to the {len(trials)} trial(s) ...")
            m, vals = fitted_model(trials, model, n)
            _say(progress, f"  {n}: " + ", ".join(f"{k} = {v:.4g}" for k, v in vals.items()))
            models.append(m)
            values.append(vals)
        miss = Misfit.combine([misfit(trials, m) for m in models])
        return plan_discrimination(
            names, models, model, menu, limits, budget, workers, progress, values=values, flown=flown, misfit=miss
        )
    infos = information(model, names, flown, limits, workers)
    p = len(names)
    F0 = sum(F for F in infos if F is not None) if any(F is not None for F in infos) else np.zeros((p, p))
    return plan_parameters(names, model, F0, menu, limits, budget, workers, progress)
