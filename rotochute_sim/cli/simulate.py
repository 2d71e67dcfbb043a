"""`rotochute simulate`: a trial as a Vicon would have recorded it, from the model plus effects.

    rotochute simulate --commands commands.csv [--init altitude=1.2,roll=4] [--effect E ...]
                       [--set KEY=VALUE ...] [--params overlay.yaml] [--noise-mm 0.5]
                       [--occlusion RATE] [--seed N] [--rate-hz 500] [--duration S] --out TRIAL_DIR
    rotochute simulate --world WORLD[:EFFECT[:k=v,...],...] --commands commands.csv ... --out TRIAL_DIR

writes ``markers.csv`` (world frame, mm, Gaussian noise and occlusions), ``commands.csv``,
``trial.yaml`` (default marker layout, internal mass at the start, how it was made under
``simulated:``) and ``truth.csv`` (the model's own states at the frame times).

Start: without ``--init`` the vehicle rests on the cushion, settled for integrator.settle_time
with the internal mass at the first servo command; with ``--init`` it starts where told
(mass-center altitude m, Euler deg, world velocities m/s, body rates deg/s), e.g. a drop.
Frames are at k / rate_hz; the model runs at integrator.dt and is recorded at every frame
when 1/rate_hz is a multiple of dt, otherwise every step and interpolated linearly.

``--world WORLD[:...]`` makes the trial in an independent world instead of the model: a
build of the vehicle written apart from it (rotochute_sim.worlds; WORLD ``mismatch``,
``second_build`` or ``third_build``, params/worlds) with the named hidden effects, e.g. ``--world
mismatch:climb_inflow:k=0.15,yaw_torque`` (an effect without values is at its typical
size); --effect, --set and --params are the model's and do not apply.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path

from rotochute_sim.cli.common import add_force_argument, check_replace
from rotochute_sim.errors import ParamError
from rotochute_sim.model.simulator import Commands
from rotochute_sim.model.vehicle import InitialCondition, build_model
from rotochute_sim.trials.commands import read_commands
from rotochute_sim.trials.format import write_trial
from rotochute_sim.trials.synthetic import DEFAULT_TAIL_S, SimulationError, simulate_trial, truth_columns

__all__ = ["configure_parser", "run", "simulate_trial", "truth_columns", "SimulationError", "DEFAULT_TAIL_S"]


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Options of `rotochute simulate`."""
    parser.add_argument(
        "--commands",
        required=True,
        metavar="CSV",
        help="commands.csv: time_s, rotor_speed_cmd_rpm, servo_cmd_deg (piecewise constant)",
    )
    parser.add_argument(
        "--init",
        metavar="K=V,...",
        default=None,
        help="initial condition, e.g. altitude=1.2,roll=4,pitch=-3,vx=0,p=0 (m, deg, world m/s, body deg/s;"
        " missing keys are 0); default: at rest on the ground, settled",
    )
    parser.add_argument(
        "--effect",
        action="append",
        default=[],
        metavar="E",
        help="an effect: library name[:k=v,...] or file.py:Class[:k=v,...] (repeatable)",
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="change one parameter, e.g. contact.mu=2.5 (repeatable)",
    )
    parser.add_argument(
        "--params", action="append", default=[], metavar="YAML", help="parameter overlay file (repeatable)"
    )
    parser.add_argument(
        "--noise-mm", type=float, default=0.5, help="marker noise, standard deviation per axis, mm (default 0.5)"
    )
    parser.add_argument(
        "--occlusion",
        type=float,
        default=0.0,
        metavar="RATE",
        help="probability that a marker is occluded in a frame, 0..1 (default 0)",
    )
    parser.add_argument("--seed", type=int, default=0, help="random seed of the noise and occlusions (default 0)")
    parser.add_argument("--rate-hz", type=float, default=500.0, help="Vicon frame rate, Hz (default 500)")
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help=f"length of the trial, s (default: last command + {DEFAULT_TAIL_S:g} s)",
    )
    parser.add_argument("--name", default=None, help="trial name (default: the output directory's name)")
    parser.add_argument(
        "--world",
        default=None,
        metavar="WORLD[:E[:k=v,...],...]",
        help="make the trial in an independent world (rotochute_sim.worlds: mismatch, second_build or third_build), not the model, with hidden effects",
    )
    parser.add_argument("--out", required=True, metavar="TRIAL_DIR", help="directory to write the trial into")
    add_force_argument(parser)


def run(args: argparse.Namespace) -> int:
    """Run `rotochute simulate`: build the model, simulate, write the trial directory."""
    if not (math.isfinite(args.noise_mm) and args.noise_mm >= 0):
        raise ParamError(f"--noise-mm: expected a standard deviation >= 0 mm, got {args.noise_mm:g}")
    if not (0.0 <= args.occlusion <= 1.0):
        raise ParamError(f"--occlusion: expected a probability in [0, 1], got {args.occlusion:g}")
    check_replace(args.out, args.force)
    cmd = read_commands(args.commands)
    init = InitialCondition.parse(args.init) if args.init is not None else None
    if args.world is not None:
        return _run_world(args, cmd, init)
    print("rotochute simulate: building the model ...", file=sys.stderr)
    model = build_model(overlays=args.params, sets=args.set, effects=args.effect)
    out = Path(args.out)
    name = args.name or out.resolve().name
    trial = simulate_trial(
        model,
        cmd,
        init=init,
        rate_hz=args.rate_hz,
        noise_m=args.noise_mm * 1e-3,
        occlusion=args.occlusion,
        seed=args.seed,
        name=name,
        duration=args.duration,
        progress=True,
    )
    trial.extra["simulated"].update(
        {
            "commands_file": str(args.commands),
            "sets": list(args.set),
            "overlays": [str(p) for p in args.params],
            "init": args.init or "settled",
        }
    )
    write_trial(trial, out, length_unit="mm")
    print(f"rotochute simulate: wrote {out} ({trial.n_frames} frames, {trial.duration:.3f} s)", file=sys.stderr)
    return 0


def _run_world(args: argparse.Namespace, cmd: Commands, init: InitialCondition | None) -> int:
    """`rotochute simulate --world`: the trial from an independent world (rotochute_sim.worlds), written as usual."""
    from rotochute_sim.worlds.mismatch import MismatchWorld
    from rotochute_sim.worlds.mismatch import simulate_trial as world_trial

    if args.effect or args.set or args.params:
        raise ParamError("--world: --effect, --set and --params change the model, not a world; give effects in --world")
    world = MismatchWorld.from_spec(args.world, seed=args.seed)
    out = Path(args.out)
    print(f"rotochute simulate: running the world {args.world} ...", file=sys.stderr)
    trial = world_trial(
        cmd,
        init=init,
        noise_mm=args.noise_mm,
        occlusion=args.occlusion,
        seed=args.seed,
        duration=args.duration,
        rate_hz=args.rate_hz,
        name=args.name or out.resolve().name,
        world=world,
    )
    trial.extra["simulated"].update({"commands_file": str(args.commands), "init": args.init or "settled"})
    write_trial(trial, out, length_unit="mm")
    print(f"rotochute simulate: wrote {out} ({trial.n_frames} frames, {trial.duration:.3f} s)", file=sys.stderr)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Stand-alone entry (the `rotochute` CLI normally routes here)."""
    from rotochute_sim.cli.main import main as cli_main

    return cli_main(["simulate", *(argv if argv is not None else sys.argv[1:])])
