"""`rotochute plan TRIAL ... [--between A B | --identify P ...]`: the flight that best tells explanations apart."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from rotochute_sim.cli.common import add_model_arguments, add_trial_arguments, trials_from_args
from rotochute_sim.errors import UserError


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Options of `rotochute plan`."""
    add_trial_arguments(parser)
    add_model_arguments(parser)
    parser.add_argument(
        "--between",
        nargs=2,
        metavar=("A", "B"),
        help="two competing candidates (effect names or section.key parameters), each fitted to the trials first",
    )
    parser.add_argument(
        "--identify",
        nargs="+",
        metavar="PARAM",
        help="poorly identified parameters (section.key, or effect.param: an effect's, e.g. hardening_cushion.k3, "
        "judged where the model has it or at its default 0): the flight that shrinks their joint interval most",
    )
    parser.add_argument("--budget", type=int, default=5, help="flights to propose, best first (default 5)")
    parser.add_argument("--room", metavar="LxWxH", help="the lab in m (default params/plan.yaml: 6x6x3.5)")
    parser.add_argument(
        "--kinds", default="hop,two_step,drop", help="menu parts: hop, two_step, drop (comma-separated; default all)"
    )
    parser.add_argument("--workers", type=int, default=None, help="worker processes (default: one per core)")
    parser.add_argument("--out", metavar="DIR", help="write the winner's commands.csv, its figure and plan.json")
    parser.add_argument("--report", metavar="DIR", help="write an HTML report of the plan")
    parser.add_argument("--json", action="store_true", help="print the plan as JSON on stdout")


def _competitors_from_diagnosis(trials, model) -> tuple[str, list[str]]:
    """('between', [A, B]) from a diagnosis' first confounded pair, else ('identify', [a, b]) of a calibration's
    most correlated constants (the poorly identified combination)."""
    from rotochute_sim.analysis.calibrate import calibrate
    from rotochute_sim.analysis.diagnose import diagnose

    print("rotochute plan: diagnosing the trials to find what is confounded ...", file=sys.stderr)
    d = diagnose(trials, model)
    exp = getattr(d, "explanation", None)
    pairs = list(exp.confounded) if exp is not None else []
    if pairs:
        print(f"rotochute plan: confounded: {' and '.join(pairs[0])}", file=sys.stderr)
        return "between", list(pairs[0])
    print("rotochute plan: nothing confounded; calibrating to find poorly identified constants ...", file=sys.stderr)
    cal = calibrate(trials, model, quiet=True)
    if cal.correlated:
        worst = max(cal.correlated, key=lambda c: abs(c["correlation"]))
        print(f"rotochute plan: {worst['a']} and {worst['b']} correlate ({worst['correlation']:+.2f})", file=sys.stderr)
        return "identify", [worst["a"], worst["b"]]
    raise UserError(
        "the diagnosis leaves nothing to tell apart (no confounded pair, no poorly identified constants): "
        "give --between A B or --identify PARAM ..."
    )


def run(args: argparse.Namespace) -> int:
    """Run `rotochute plan`."""
    from rotochute_sim.analysis.plan.competitors import (
        Misfit,
        check_candidate,
        fitted_model,
        judges_rotor_speed,
        misfit,
    )
    from rotochute_sim.analysis.plan.menu import build_menu, flight_of_trial
    from rotochute_sim.analysis.plan.planner import (
        Limits,
        information,
        plan_discrimination,
        plan_parameters,
        write_plan,
    )
    from rotochute_sim.model.vehicle import build_model

    if args.budget < 1:
        raise UserError(f"--budget must be >= 1, got {args.budget}")
    if args.between and args.identify:
        raise UserError("give --between A B or --identify PARAM ..., not both")
    trials = trials_from_args(args, "plan")
    model = build_model(overlays=args.params, sets=args.set, effects=args.effects)
    kinds = tuple(k.strip() for k in args.kinds.split(",") if k.strip())
    bad = [k for k in kinds if k not in ("hop", "two_step", "drop")]
    if bad or not kinds:
        raise UserError(f"--kinds: unknown menu part(s) {bad or kinds} (have hop, two_step, drop)")
    limits = Limits.from_params(model.params, args.room, rotor=judges_rotor_speed(trials, model))
    if limits.rotor:
        print(
            "rotochute plan: the rotor speed is judged beside the markers (ROTOCHUTE_JUDGE_ROTOR_SPEED=0: markers only)",
            file=sys.stderr,
        )
    menu = build_menu(model.params, kinds)
    if args.between:
        mode, names = "between", list(args.between)
    elif args.identify:
        mode, names = "identify", list(args.identify)
    else:
        mode, names = _competitors_from_diagnosis(trials, model)
    if mode == "between":
        for n in names:
            check_candidate(model, n)
        models, values = [], []
        for n in names:
            print(f"rotochute plan: fitting {n} to the {len(trials)} trial(s) ...", file=sys.stderr)
            m, vals = fitted_model(trials, model, n)
            print(f"rotochute plan:   {n}: " + ", ".join(f"{k} = {v:.4g}" for k, v in vals.items()), file=sys.stderr)
            models.append(m)
            values.append(vals)
        flown = [flight_of_trial(tr) for tr in trials]
        miss = Misfit.combine([misfit(trials, m) for m in models])
        result = plan_discrimination(
            names, models, model, menu, limits, args.budget, args.workers, values=values, flown=flown, misfit=miss
        )
    else:
        from rotochute_sim.analysis.plan.competitors import is_parameter
        from rotochute_sim.analysis.plan.design import effect_key

        not_params = [n for n in names if not is_parameter(model, n) and effect_key(model, n) is None]
        if not_params:
            raise UserError(
                "--identify takes model parameters (section.key) or effect parameters (effect.param, e.g. "
                f"hardening_cushion.k3); not one: {', '.join(not_params)}"
            )
        flown = [flight_of_trial(tr) for tr in trials]
        infos = information(model, names, flown, limits, args.workers)
        F0 = sum(F for F in infos if F is not None) if any(F is not None for F in infos) else np.zeros((1, 1))
        result = plan_parameters(names, model, F0, menu, limits, args.budget, args.workers)
    if args.out:
        paths = write_plan(result, args.out)
        print(f"rotochute plan: wrote {', '.join(str(p) for p in paths.values())}", file=sys.stderr)
    if args.report:
        try:
            from rotochute_sim.reports import write_plan_report
        except ImportError:
            print("rotochute plan: HTML reports are not available in this build", file=sys.stderr)
        else:
            print(f"rotochute plan: report in {write_plan_report(result.to_dict(), args.report)}", file=sys.stderr)
    print(json.dumps(result.to_dict(), indent=1) if args.json else result.summary())
    return 0
