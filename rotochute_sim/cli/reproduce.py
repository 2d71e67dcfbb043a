"""`rotochute reproduce`: run the paper's scenarios and print the paper-vs-project table.

    rotochute reproduce [--rows IDS] [--record-dt S] [--set K=V ...] [--report DIR] [--json]

The computation is rotochute_sim.scenarios.reproduce; this module is the argparse glue.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from rotochute_sim.errors import UserError

__all__ = ["configure_parser", "run"]


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Options of `rotochute reproduce`."""
    parser.add_argument("--json", action="store_true", help="print the rows as a JSON list")
    parser.add_argument("--report", metavar="DIR", help="write the Figs. 6-21 analogues (PNG) and index.html here")
    parser.add_argument("--rows", metavar="IDS", help="comma-separated row ids (default: all)")
    parser.add_argument("--record-dt", type=float, default=0.002, help="record step, s (default 0.002)")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a parameter (file units), e.g. rotor.motor_tau_up=0.3",
    )


def run(args: argparse.Namespace) -> int:
    """Run the scenarios and print the table (or JSON); 0 when done."""
    from rotochute_sim.model.vehicle import build_model
    from rotochute_sim.scenarios.reproduce import _log, compute, format_table, write_report

    if not (args.record_dt > 0 and np.isfinite(args.record_dt)):
        raise UserError(f"--record-dt must be positive, got {args.record_dt}")
    ids = [i.strip().upper() for i in args.rows.split(",") if i.strip()] if args.rows else None
    model = build_model(sets=args.set)
    rows, res = compute(model, ids, args.record_dt)
    res["model"] = model
    if args.json:
        print(json.dumps([r.as_dict() for r in rows], indent=1))
    else:
        print(format_table(rows))
    if args.report:
        _log(f"writing the report to {args.report}")
        write_report(Path(args.report), rows, res)
    return 0
