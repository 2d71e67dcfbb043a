"""`rotochute import`: a motion-capture export, as its system writes it, into a rotochute-trial/1 directory.

    rotochute import FORMAT FILE --commands commands.csv --out TRIAL [--map g1=NAME,...]
                     [--layout layout.yaml] [--up z|y] [--units mm|m] [--t0 S] [--rotation helical|euler-xyz]

FORMAT is ``vicon-nexus`` (the Trajectories section of a Nexus CSV export), ``motive`` (an OptiTrack
Motive CSV export: markers, Y up and metres by default) or ``vicon-tracker`` (a Tracker object CSV:
a pose-only trial without the rotor-speed channel).  The marker columns found, and why, are printed;
the written trial.yaml keeps the layout, the original file's name and its metadata under ``imported:``.
``compare``, ``diagnose`` and ``fit`` read the same files directly with ``--format FORMAT --commands``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rotochute_sim.cli.common import add_force_argument, add_import_arguments, check_replace, import_options

__all__ = ["configure_parser", "run"]


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Options of `rotochute import`."""
    from rotochute_sim.trials.importers import IMPORTERS

    parser.add_argument("format", choices=sorted(IMPORTERS), metavar="FORMAT", help=", ".join(sorted(IMPORTERS)))
    parser.add_argument("file", metavar="FILE", help="the export file (CSV) as the motion-capture software wrote it")
    parser.add_argument(
        "--commands", required=True, metavar="commands.csv", help="what was sent during the take (time_s, rpm, deg)"
    )
    parser.add_argument("--out", required=True, metavar="TRIAL", help="trial directory to write (rotochute-trial/1)")
    add_force_argument(parser)
    add_import_arguments(parser)


def run(args: argparse.Namespace) -> int:
    """Run `rotochute import`: read the export, write the trial directory, say what was found."""
    from rotochute_sim.trials.format import write_trial
    from rotochute_sim.trials.load import load_trial

    check_replace(args.out, args.force)
    print(f"rotochute import: reading {args.file} as {args.format} ...", file=sys.stderr)
    trial = load_trial(args.file, fmt=args.format, commands=args.commands, **import_options(args))
    out = write_trial(trial, Path(args.out), length_unit="mm")
    absent = trial.extra.get("channels_absent")
    info = trial.extra["imported"]
    print(
        f"rotochute import: wrote {out} ({trial.n_frames} frames {info['first_frame']}-{info['last_frame']}, "
        f"{trial.duration:.3f} s at {trial.frame_rate_hz:g} Hz"
        + (f"; not measured: {', '.join(absent)}" if absent else "")
        + ")",
        file=sys.stderr,
    )
    return 0
