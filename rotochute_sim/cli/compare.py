"""`rotochute compare`: the model against measured trials, per channel and per flight phase.

    rotochute compare TRIAL ... [--effect E ...] [--set K=V ...] [--params overlay.yaml]
                      [--restart {none,hops,landings}] [--report DIR] [--json]

The computation is rotochute_sim.analysis.compare (on the replay, rotochute_sim.analysis.replay);
this module is the argparse glue. Default restart policy: ``hops`` (``--no-restart`` = ``none``).
"""

from __future__ import annotations

import argparse
import json
import sys

from rotochute_sim.cli.common import add_model_arguments, add_restart_argument, add_trial_arguments, trials_from_args

__all__ = ["configure_parser", "run"]


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Options of `rotochute compare`."""
    add_trial_arguments(parser)
    add_model_arguments(parser)
    add_restart_argument(parser, "compare")
    parser.add_argument(
        "--no-restart",
        dest="restart",
        action="store_const",
        const="none",
        help="the same as --restart none: one model run over the whole trial",
    )
    parser.add_argument(
        "--report",
        metavar="DIR",
        default=None,
        help="write a self-contained index.html (interactive figures) and the PNG/SVG figures into DIR",
    )
    parser.add_argument("--json", action="store_true", help="print the comparison as JSON on stdout")


def run(args: argparse.Namespace) -> int:
    """Run `rotochute compare`."""
    from rotochute_sim.analysis.compare import compare_trials, summary_text
    from rotochute_sim.model.vehicle import build_model

    trials = trials_from_args(args, "compare")
    model = build_model(overlays=args.params, sets=args.set, effects=args.effects)
    comp = compare_trials(trials, model, progress=True, restart=args.restart)
    if args.report:
        from rotochute_sim.reports import write_compare_report

        index = write_compare_report(comp, args.report)
        print(f"rotochute compare: report in {index}", file=sys.stderr)
    if args.json:
        print(json.dumps(comp.to_json(), indent=1))
    else:
        print(summary_text(comp))
    return 0
