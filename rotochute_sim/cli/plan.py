"""`rotochute plan TRIAL ... [--between A B | --identify P ...]`: the flight that best tells explanations apart."""

from __future__ import annotations

import argparse
import json
import sys

from rotochute_sim.cli.common import add_model_arguments, add_trial_arguments, trials_from_args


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


def run(args: argparse.Namespace) -> int:
    """Run `rotochute plan`."""
    from rotochute_sim.analysis.plan.planner import write_plan
    from rotochute_sim.analysis.plan.run import check_request, plan
    from rotochute_sim.model.vehicle import build_model

    kinds = tuple(k.strip() for k in args.kinds.split(",") if k.strip())
    check_request(args.budget, args.between, args.identify, kinds)  # before the trials are loaded
    trials = trials_from_args(args, "plan")
    model = build_model(overlays=args.params, sets=args.set, effects=args.effects)
    result = plan(trials, model, args.between, args.identify, args.budget, args.room, kinds, args.workers)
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
