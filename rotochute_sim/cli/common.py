"""Options shared by the subcommands that read trials and build a model (compare, diagnose, fit, calibrate, plan)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING

from rotochute_sim.errors import UserError
from rotochute_sim.trials.format import Trial

if TYPE_CHECKING:  # pragma: no cover - the analysis is imported when a command runs
    from rotochute_sim.analysis.discovery.prior import Prior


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
    add_import_arguments(parser)


#: import options: dest -> (flag, metavar, help); passed to the importer as the keyword of the same name
_IMPORT_OPTIONS = {
    "marker_map": (
        "--map",
        "g1=NAME,...",
        "which column is which marker (NAME: label or marker part; none = not in the take)",
    ),
    "layout": (
        "--layout",
        "layout.yaml",
        "marker layout, internal mass, Tracker object origin (default: docs/CONVENTIONS.md)",
    ),
    "up": ("--up", "z|y", "the export's up axis (y: world X = x, Y = -z, Z = y); default z, Motive y"),
    "units": ("--units", "mm|m", "length unit of the export when it states none (must agree when it does)"),
    "t0": ("--t0", "S", "time of the export's first frame on the clock of commands.csv, s (default 0)"),
    "rotation": (
        "--rotation",
        "helical|euler-xyz",
        "vicon-tracker: how RX, RY, RZ encode the rotation (default helical)",
    ),
}


def add_import_arguments(parser: argparse.ArgumentParser) -> None:
    """--map, --layout, --up, --units, --t0, --rotation: how a motion-capture export is read (see `rotochute import`)."""
    from rotochute_sim.trials.importers.options import ROTATION_CHOICES, UNIT_CHOICES, UP_CHOICES

    choices = {"up": UP_CHOICES, "units": UNIT_CHOICES, "rotation": ROTATION_CHOICES}
    for dest, (flag, metavar, text) in _IMPORT_OPTIONS.items():
        parser.add_argument(
            flag,
            dest=f"import_{dest}",
            default=None,
            metavar=metavar,
            choices=choices.get(dest),
            type=float if dest == "t0" else None,
            help=text,
        )


def import_options(args: argparse.Namespace) -> dict[str, object]:
    """The import options given on the command line, as load_trial's keywords."""
    out = {}
    for dest in _IMPORT_OPTIONS:
        v = getattr(args, f"import_{dest}", None)
        if v is not None:
            out[dest] = v
    return out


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
    opts = import_options(args)
    if fmt is None and opts:
        flags = ", ".join(_IMPORT_OPTIONS[k][0] for k in opts)
        raise UserError(f"{flags}: only for motion-capture exports: give --format too")
    out = []
    for p in args.trials:
        print(f"rotochute {prog}: loading {p} ...", file=sys.stderr)
        trial = load_trial(p, fmt=fmt, commands=cmds, **opts) if fmt is not None else load_trial(p)
        absent = trial.extra.get("channels_absent")
        if absent:
            print(f"rotochute {prog}: {p}: not measured in this trial: {', '.join(map(str, absent))}", file=sys.stderr)
        out.append(trial)
    return out


def add_model_arguments(parser: argparse.ArgumentParser, effect_flag: str | None = "--effect") -> None:
    """--params YAML, --set KEY=VALUE and an effect option (repeatable; none with effect_flag=None) that build the model."""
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
    if effect_flag is None:
        parser.set_defaults(effects=[])
        return
    parser.add_argument(
        effect_flag,
        dest="effects",
        action="append",
        default=[],
        metavar="E",
        help="an effect the model has: library NAME[:k=v] or file.py:Class[:k=v] (repeatable)",
    )


def add_prior_argument(parser: argparse.ArgumentParser, held: str) -> None:
    """--prior {auto,on,off}: whether ``held`` (the fits a command runs) are held to a --params calibration."""
    from rotochute_sim.analysis.discovery.prior import MODES

    parser.add_argument(
        "--prior",
        choices=MODES,
        default=MODES[0],
        help=f"hold {held} to a --params calibration's 1-sigma (its covariance: section) as prior knowledge: auto "
        "(default) where the calibration names the trials it was fitted on and most are not among these, on (always), "
        "off (never)",
    )


def prior_from_args(args: argparse.Namespace, trials: Sequence[Trial]) -> Prior:
    """The calibration prior (discovery.prior.Prior) the --params overlays give these trials under --prior."""
    from rotochute_sim.analysis.discovery.prior import calibration_prior

    return calibration_prior(args.params or [], trials, args.prior)


def add_restart_argument(parser: argparse.ArgumentParser, command: str) -> None:
    """--restart {none,hops,landings} with the command's default (analysis.replay.DEFAULT_RESTART)."""
    from rotochute_sim.analysis.replay import DEFAULT_RESTART, RESTART_POLICIES

    parser.add_argument(
        "--restart",
        choices=RESTART_POLICIES,
        default=DEFAULT_RESTART[command],
        help="how the model is run through a trial: none = one run from the trial's start; hops = a new run, "
        "settled at the measured place and yaw, before each hop that follows a rest; landings = also one from the "
        "measured state just before each landing (default for %(prog)s: %(default)s)",
    )


def add_force_argument(parser: argparse.ArgumentParser) -> None:
    """--force: replace what --out already holds (a trial written before, measurements imported before)."""
    parser.add_argument("--force", action="store_true", help="replace what the --out folder already holds")


def check_replace(out: str, force: bool) -> None:
    """Refuse to write into a folder that already holds files unless ``force``: a trial replaced by mistake may be
    the only copy of a measurement."""
    from pathlib import Path

    path = Path(out)
    if not force and path.is_dir() and any(path.iterdir()):
        what = "a trial" if (path / "trial.yaml").is_file() else "files"
        raise UserError(f"--out {out} already holds {what}; give --force to replace it, or another folder")
