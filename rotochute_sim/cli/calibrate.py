"""`rotochute calibrate TRIAL ... [--free PARAM ...] --out cal.yaml`: the model's uncertain constants fitted jointly.

    rotochute calibrate TRIAL ... [--free rotor.thrust_lin rotor.motor_tau_up ...] [--out cal.yaml]
                        [--params overlay.yaml] [--set K=V ...] [--restart {none,hops,landings}]
                        [--max-iter N] [--report DIR] [--json]

Default free constants: thrust (lin, quad), motor (up, down, its current limit), drag and CP
(powered, unpowered), contact (k1n, c1n, mu), the mass centre across the shaft (cg_F x, y), each
bounded by its ``range`` in params/*.yaml. The
overlay it writes is read by ``diagnose --params cal.yaml`` (and compare, fit, simulate).
The computation is rotochute_sim.analysis.calibrate; this module is the argparse glue.
"""

from __future__ import annotations

import argparse
import json

from rotochute_sim.cli.common import add_model_arguments, add_restart_argument, add_trial_arguments, trials_from_args

__all__ = ["configure_parser", "run"]


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Options of `rotochute calibrate`."""
    from rotochute_sim.analysis.calibrate import DEFAULT_FREE

    add_trial_arguments(parser)
    add_model_arguments(parser)
    add_restart_argument(parser, "fit")
    parser.add_argument(
        "--free",
        nargs="+",
        default=list(DEFAULT_FREE),
        metavar="PARAM",
        help=f"constants to fit (section.key or section.key[i]; default: {' '.join(DEFAULT_FREE)})",
    )
    parser.add_argument("--out", metavar="cal.yaml", help="write the fitted constants as a params overlay")
    parser.add_argument("--max-iter", type=int, default=12, help="output-error evaluations of the fit (default 12)")
    parser.add_argument(
        "--report", metavar="DIR", help="write index.html (verdict, constants with intervals, before/after) to DIR"
    )
    parser.add_argument("--json", action="store_true", help="print the result as JSON on stdout")


def run(args: argparse.Namespace) -> int:
    """Run `rotochute calibrate`."""
    from rotochute_sim.analysis.calibrate import calibrate
    from rotochute_sim.analysis.residuals import progress
    from rotochute_sim.model.vehicle import build_model

    trials = trials_from_args(args, "calibrate")
    model = build_model(overlays=args.params, sets=args.set, effects=args.effects)
    cal = calibrate(trials, model, args.free, restart=args.restart, max_nfev=args.max_iter)
    if args.out:
        cal.write_overlay(args.out)
        progress(f"calibrate: wrote {args.out}")
    if args.report:
        from rotochute_sim.reports import write_calibrate_report

        progress(f"calibrate: report in {write_calibrate_report(cal, args.report)}")
    print(json.dumps(cal.to_dict(), indent=2) if args.json else cal.text(), end="\n" if args.json else "")
    progress(f"calibrate: done in {cal.seconds:.1f} s")
    return 0
