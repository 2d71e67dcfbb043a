"""The `rotochute` console command: one subcommand per job, each in its own module.

Each subcommand module exposes ``configure_parser(parser)`` and ``run(args) -> int``.
Modules are imported only when their subcommand runs (or for ``--help`` of it), so a
command that needs no ROS never imports rclpy.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from pathlib import Path

from rotochute_sim.errors import UserError

# name -> (module, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "hop": ("rotochute_sim.cli.hop", "simulate one hop (or a drop) and write its plots"),
    "simulate": (
        "rotochute_sim.cli.simulate",
        "simulate a trial as a Vicon records it (markers.csv, commands.csv, trial.yaml, truth.csv)",
    ),
    "import": (
        "rotochute_sim.cli.import_trial",
        "a motion-capture export (vicon-nexus, motive, vicon-tracker) into a trial directory",
    ),
    "compare": ("rotochute_sim.cli.compare", "compare the model with measured trials, per channel and phase"),
    "diagnose": ("rotochute_sim.cli.diagnose", "find where the model fails and which physical effect is missing"),
    "calibrate": (
        "rotochute_sim.cli.calibrate",
        "fit the model's uncertain constants jointly within their ranges and write an overlay",
    ),
    "fit": ("rotochute_sim.cli.fit", "add an effect or free parameters and fit them to trials by least squares"),
    "plan": ("rotochute_sim.cli.plan", "the flight that best tells competing explanations apart (what to fly next)"),
    "sweep": ("rotochute_sim.cli.sweep", "hops over a grid of parameters/commands or a Monte Carlo, on a Dask cluster"),
    "reproduce": (
        "rotochute_sim.cli.reproduce",
        "run the paper's scenarios and print the paper-vs-project table",
    ),
    "demo": (
        "rotochute_sim.cli.demo",
        "the main job: ROS run with a hidden effect -> bag -> compare, diagnose, fit, compare",
    ),
    "sim-node": ("rotochute_sim.nodes.sim_node", "run the ROS 2 simulator node"),
    "estimator-node": ("rotochute_sim.nodes.estimator_node", "run the ROS 2 marker estimator node"),
    "teleop-bridge": ("msg_bridges.teleop_bridge", "run the /cmd_vel and /joy teleop bridge node"),
    "hop-sequence": (
        "rotochute_sim.nodes.hop_sequence",
        "publish the commands of a hop profile (fig20 or a commands.csv)",
    ),
    "record": ("rotochute_sim.nodes.recorder", "record topics to a rosbag2 (sqlite3 or mcap) with rosbags"),
}


#: subcommands that start a ROS node: they accept ``--ros-args ...`` (remaps, parameters) and pass it on
ROS_NODE_COMMANDS = frozenset({"sim-node", "estimator-node", "teleop-bridge", "hop-sequence", "record"})


class CliError(UserError):
    """An error the user can fix; printed as one line, exit code 2."""


#: output options naming a file (every other --out and --report names a folder, made if missing)
OUTPUT_FILES = frozenset({("fit", "out"), ("calibrate", "out")})


def output_problem(path: Path, is_file: bool) -> str | None:
    """Why ``path`` cannot be written as an output file (``is_file``) or folder, or None: checked before a command
    runs, so a fit does not run for minutes to fail on its last line."""
    if path.exists():
        if is_file and path.is_dir():
            return "is a folder; give a file name"
        if not is_file and not path.is_dir():
            return "is a file, not a folder"
        return None if os.access(path, os.W_OK) else "is not writable"
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        if is_file:
            return f"its folder '{parent}' does not exist"
        parent = parent.parent
    if not parent.is_dir():
        return f"'{parent}' is a file, not a folder"
    return None if os.access(parent, os.W_OK) else f"folder '{parent}' is not writable"


def _check_outputs(args: argparse.Namespace) -> None:
    for dest in ("out", "report"):
        value = getattr(args, dest, None)
        if isinstance(value, str) and value:
            problem = output_problem(Path(value), (args.command, dest) in OUTPUT_FILES)
            if problem:
                raise CliError(f"--{dest} {value}: {problem}")


def _one_line_warnings(command: str) -> None:
    """Python warnings as the command's own lines ('rotochute hop: warning: ...'), not with a source file's line."""
    import warnings

    def show(message, category, filename, lineno, file=None, line=None):  # noqa: ARG001 - warnings' signature
        print(f"rotochute {command}: warning: {message}", file=file or sys.stderr)

    warnings.showwarning = show


def _load(name: str):
    module, _ = SUBCOMMANDS[name]
    return importlib.import_module(module)


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The top-level parser; with ``only`` the named subcommand gets its full options."""
    parser = argparse.ArgumentParser(
        prog="rotochute",
        description="Hopping rotochute simulator and model-vs-measurement tools.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (_, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == only:
            _load(name).configure_parser(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `rotochute` command."""
    argv = list(sys.argv[1:] if argv is None else argv)
    name = argv[0] if argv and argv[0] in SUBCOMMANDS else None
    parser = build_parser(only=name)
    ros_argv = None
    if name in ROS_NODE_COMMANDS:  # --ros-args ... go to rclpy.init, the rest to the subcommand's parser
        from rotochute_sim.nodes.ros_env import split_ros_args

        argv, ros_argv = split_ros_args(argv)
    args = parser.parse_args(argv)
    args.ros_argv = ros_argv
    if args.command is None:
        parser.print_help()
        return 0
    _one_line_warnings(args.command)
    try:
        _check_outputs(args)
        return int(_load(args.command).run(args) or 0)
    except UserError as exc:  # input errors carry their own one-line text: file, line, key
        print(f"rotochute {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader went away (`rotochute compare ... | head`): stop quietly, as a pipe's tools do
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # the last flush at exit must not fail
        except (OSError, ValueError, AttributeError):  # a stdout without a file (a test's capture)
            pass
        return 141
    except OSError as exc:  # a path the system refused (missing, a file where a folder is needed, permissions)
        if exc.filename is None:
            raise
        print(f"rotochute {args.command}: error: {exc.strerror or exc}: '{exc.filename}'", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
