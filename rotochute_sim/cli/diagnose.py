"""`rotochute diagnose TRIAL ...`: where the model fails, which constants are off and which physical effect it lacks.

    rotochute diagnose TRIAL ... [--with-effect E ...] [--candidate FILE.py:Class ...] [--no-params]
                       [--set K=V ...] [--params overlay.yaml] [--restart {none,hops,landings}]
                       [--smoothing {savgol,gaussian}] [--folds {trials,hops}] [--report DIR] [--json]

The computation is rotochute_sim.analysis.diagnose; this module is the argparse glue.
Default restart policy: ``landings`` (every bounce judged from the state just before it).
"""

from __future__ import annotations

import argparse
import json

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
    """Options of `rotochute diagnose`."""
    add_trial_arguments(parser)
    add_model_arguments(parser, effect_flag="--with-effect")
    add_restart_argument(parser, "diagnose")
    parser.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    parser.add_argument(
        "--report",
        metavar="DIR",
        help="write index.html (verdict, steps, residual loads with noise bands), PNG/SVG figures, residual CSVs and the table to DIR",
    )
    parser.add_argument(
        "--candidate",
        action="append",
        default=[],
        metavar="FILE.py:Class",
        help="a user effect to rank with the library",
    )
    parser.add_argument("--no-params", action="store_true", help="do not re-estimate the model's own constants")
    parser.add_argument(
        "--smoothing",
        choices=("savgol", "gaussian"),
        default="savgol",
        help="how the measured motion is differentiated (default savgol: Savitzky-Golay, no edge artefact)",
    )
    from rotochute_sim.analysis.replay import FOLDS  # imported for --restart's choices already

    parser.add_argument(
        "--folds",
        choices=FOLDS,
        default=FOLDS[0],
        help="what the search holds out in turn to check each term against over-fitting: whole trials (default), "
        "or each hop (every trial cut at its hops' starts: one recording of several hops gets the check)",
    )
    add_prior_argument(parser, "the search's fits")


def run(args: argparse.Namespace) -> int:
    """Run `rotochute diagnose`."""
    from rotochute_sim.analysis import diagnose as D
    from rotochute_sim.analysis.residuals import progress
    from rotochute_sim.model.params import covariance_sigmas
    from rotochute_sim.model.vehicle import build_model

    trials = trials_from_args(args, "diagnose")
    model = build_model(overlays=args.params, sets=args.set, effects=args.effects)
    # the 1-sigma a calibration gave the constants (the overlays' covariance): the verdict says which the
    # explanation moves beyond it
    calibrated = covariance_sigmas(args.params or [])
    d = D.diagnose(
        trials,
        model,
        args.candidate,
        with_params=not args.no_params,
        restart=args.restart,
        diff=D.SMOOTHING[args.smoothing],
        folds=args.folds,
        calibrated=calibrated,
        prior=prior_from_args(args, trials),
    )
    if args.report:
        from rotochute_sim.reports import write_diagnose_report

        D.write_report(d, args.report)
        progress(f"diagnose: report in {write_diagnose_report(d, args.report)}")
    if args.json:
        print(json.dumps(d.to_json(), indent=2))
    else:
        print(D.format_text(d), end="")
    progress(f"diagnose: done in {d.seconds:.1f} s")
    return 0
