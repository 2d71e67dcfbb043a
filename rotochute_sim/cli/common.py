"""Options shared by the subcommands that read trials and build a model (compare, diagnose, fit, calibrate, plan)."""

from __future__ import annotations

import argparse
import sys

from rotochute_sim.errors import UserError
from rotochute_sim.trials.format import Trial


def add_trial_arguments(parser: argparse.ArgumentParser) -> None:
    """TRIAL ... positional arguments, plus --format/--commands for motion-capture exports imported on the fly."""
    parser.add_argument(
        "trials",
        nargs="+",
        metavar="TRIAL",
        help="trial directory (rotochute-trial/1), rosbag2 recording, or with --format a motion-capture export",
    )
    parser.add_argument(
        "--format",
        dest="trial_format",
        default=None,
        metavar="FORMAT",
        help="the TRIAL files are motion-capture exports of this format (see `rotochute import --help`)",
    )
    parser.add_argument(
        "--commands",
        dest="trial_commands",
        default=None,
        metavar="commands.csv",
        help="with --format: the commands sent during the take (trial format's commands.csv)",
    )


def trials_from_args(args: argparse.Namespace, prog: str) -> list[Trial]:
    """Load every TRIAL of ``args`` (printing progress on stderr); a bad one stops with its one-line error."""
    from rotochute_sim.trials.load import load_trial

    if not args.trials:
        raise UserError("give at least one trial")
    fmt = getattr(args, "trial_format", None)
    cmds = getattr(args, "trial_commands", None)
    if fmt is None and cmds is not None:
        raise UserError("--commands is only for motion-capture exports: give --format too")
    if fmt is not None and cmds is None:
        raise UserError(f"--format {fmt} needs --commands commands.csv (what was sent during the take)")
    out = []
    for p in args.trials:
        print(f"rotochute {prog}: loading {p} ...", file=sys.stderr)
        out.append(load_trial(p, fmt=fmt, commands=cmds))
    return out


def add_model_arguments(parser: argparse.ArgumentParser, effect_flag: str = "--effect") -> None:
    """--params YAML, --set KEY=VALUE and an effect option (repeatable) that build the model."""
    parser.add_argument(
        "--params",
        action="append",
        default=[],
        metavar="YAML",
        help="parameter overlay file (repeatable; its effects: section included)",
    )
    parser.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="change one parameter (repeatable)"
    )
    parser.add_argument(
        effect_flag,
        dest="effects",
        action="append",
        default=[],
        metavar="E",
        help="an effect the model has: library NAME[:k=v] or file.py:Class[:k=v] (repeatable)",
    )


def add_restart_argument(parser: argparse.ArgumentParser, command: str) -> None:
    """--restart {none,hops,landings} with the command's default (analysis.replay.DEFAULT_RESTART)."""
    from rotochute_sim.analysis.replay import DEFAULT_RESTART, RESTART_POLICIES

    parser.add_argument(
        "--restart",
        choices=RESTART_POLICIES,
        default=DEFAULT_RESTART[command],
        help="how the model is run through a trial: none = one run from the trial's start; hops = a new run from "
        "the measured state before each hop; landings = also one just before each landing "
        "(default for %(prog)s: %(default)s)",
    )
