"""`rotochute fit TRIAL ... --effect E [--effect E2 ...] [--free PARAM ...]`: add effects (or free parameters) and fit all trials jointly.

    rotochute fit TRIAL ... [--effect E ...] [--free PARAM ...] [--max-iter N] [--out overlay.yaml]
                  [--set K=V ...] [--params overlay.yaml] [--prior {auto,on,off}] [--restart {none,hops,landings}]
                  [--report DIR] [--json]

The computation is rotochute_sim.analysis.fit; this module is the argparse glue.
Default restart policy: ``landings``, as diagnose.
"""

from __future__ import annotations

import argparse
import json
import sys

from rotochute_sim.cli.common import (
    add_model_arguments,
    add_prior_argument,
    add_restart_argument,
    add_trial_arguments,
    prior_from_args,
    trials_from_args,
)

__all__ = ["configure_parser", "run"]


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Options of `rotochute fit`."""
    add_trial_arguments(parser)
    parser.add_argument(
        "--effect",
        action="append",
        default=[],
        metavar="E",
        help="effect to add: library NAME[:k=v], file.py:Class[:k=v], or a parameter name as diagnose prints it "
        "(repeatable: several effects fitted jointly, their parameters reported as NAME.param)",
    )
    parser.add_argument(
        "--free", nargs="+", default=[], metavar="PARAM", help="model parameters to fit (section.key or section.key[i])"
    )
    add_model_arguments(parser, effect_flag=None)  # --effect is the effect to fit
    add_restart_argument(parser, "fit")
    add_prior_argument(parser, "the freed constants")
    parser.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    parser.add_argument("--out", metavar="overlay.yaml", help="write the fitted values as a params overlay")
    parser.add_argument(
        "--report",
        metavar="DIR",
        help="write index.html (verdict, the error per evaluation), PNG/SVG figures and the fit result (JSON, text) to DIR",
    )
    parser.add_argument("--max-iter", type=int, default=8, help="least-squares iterations (default 8)")


def run(args: argparse.Namespace) -> int:
    """Run `rotochute fit`."""
    from rotochute_sim.analysis.fit import fit, format_text, write_report
    from rotochute_sim.model.vehicle import build_model

    trials = trials_from_args(args, "fit")
    model = build_model(overlays=args.params, sets=args.set)
    r = fit(
        trials,
        model,
        args.effect or None,
        args.free,
        max_iter=args.max_iter,
        restart=args.restart,
        prior=prior_from_args(args, trials),
    )
    if args.out:
        r.write_overlay(args.out)
    if args.report:
        out = write_report(r, args.report)
        from rotochute_sim.reports import write_fit_report

        print(f"rotochute fit: report in {write_fit_report(r, out)}", file=sys.stderr)
    print(json.dumps(r.to_json(), indent=2) if args.json else format_text(r), end="" if not args.json else "\n")
    return 0
