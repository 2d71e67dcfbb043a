"""`rotochute simulate`: a trial as a Vicon would have recorded it, from the model plus effects.

    rotochute simulate --commands commands.csv [--init altitude=1.2,roll=4] [--effect E ...]
                       [--set KEY=VALUE ...] [--params overlay.yaml] [--noise-mm 0.5]
                       [--occlusion RATE] [--seed N] [--rate-hz 500] [--duration S] --out TRIAL_DIR

writes ``markers.csv`` (world frame, mm, Gaussian noise and occlusions), ``commands.csv``,
``trial.yaml`` (default marker layout, internal mass at the start, how it was made under
``simulated:``) and ``truth.csv`` (the model's own states at the frame times).

Start: without ``--init`` the vehicle rests on the cushion, settled for integrator.settle_time
with the internal mass at the first servo command; with ``--init`` it starts where told
(mass-center altitude m, Euler deg, world velocities m/s, body rates deg/s), e.g. a drop.
Frames are at k / rate_hz; the model runs at integrator.dt and is recorded at every frame
when 1/rate_hz is a multiple of dt, otherwise every step and interpolated linearly.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from rotochute_sim.errors import ModelDiverged, ParamError, UserError
from rotochute_sim.model import dynamics as dyn
from rotochute_sim.model.frames import T_IB, paper_to_world
from rotochute_sim.model.simulator import Commands, Simulator, Trajectory
from rotochute_sim.model.vehicle import InitialCondition, Model, build_model
from rotochute_sim.sensing.markers import MarkerLayout, add_vicon_noise, marker_positions_world_batch
from rotochute_sim.trials.commands import commands_to_columns, read_commands, through_radio
from rotochute_sim.trials.format import InternalMass, Trial, write_trial

__all__ = ["configure_parser", "run", "simulate_trial", "truth_columns", "SimulationError", "DEFAULT_TAIL_S"]

#: time simulated after the last command when no duration is given, s
DEFAULT_TAIL_S = 2.0


class SimulationError(UserError):
    """The model could not produce the trial (diverged, or a duration/rate that makes no trial)."""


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
    parser.add_argument("--out", required=True, metavar="TRIAL_DIR", help="directory to write the trial into")


def run(args: argparse.Namespace) -> int:
    """Run `rotochute simulate`: build the model, simulate, write the trial directory."""
    if not (math.isfinite(args.noise_mm) and args.noise_mm >= 0):
        raise ParamError(f"--noise-mm: expected a standard deviation >= 0 mm, got {args.noise_mm:g}")
    if not (0.0 <= args.occlusion <= 1.0):
        raise ParamError(f"--occlusion: expected a probability in [0, 1], got {args.occlusion:g}")
    cmd = read_commands(args.commands)
    init = InitialCondition.parse(args.init) if args.init is not None else None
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


def simulate_trial(
    model: Model,
    commands: Commands,
    init: InitialCondition | None = None,
    rate_hz: float = 500.0,
    noise_m: float = 0.0005,
    occlusion: float = 0.0,
    seed: int = 0,
    name: str = "simulated",
    duration: float | None = None,
    layout: MarkerLayout | None = None,
    progress: bool = False,
    radio: bool = True,
) -> Trial:
    """A Trial (SI, world-frame markers in m with noise_m per-axis noise and occlusion rate) simulated from the model under commands (rad/s, rad, as sent: through the Futaba link unless radio=False) for duration s; truth attached."""
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise SimulationError(f"frame rate must be a positive number of Hz, got {rate_hz:g}")
    t_end = float(commands.time_s[-1] + DEFAULT_TAIL_S) if duration is None else float(duration)
    if not (math.isfinite(t_end) and t_end > 0):
        raise SimulationError(f"duration must be a positive number of s, got {t_end:g}")
    layout = layout or MarkerLayout.default()
    psi0 = float(commands.at(0.0)[1])
    sim = Simulator(model, settle=False)
    if init is None:
        if progress:
            print("rotochute simulate: settling on the ground ...", file=sys.stderr)
        sim.reset_on_ground(psi_im=psi0, settle=True)
        start = "settled on the ground"
    else:
        if init.psi_im is None:
            init = dataclasses.replace(init, psi_im=psi0)
        sim.reset(init)
        start = "initial condition"
    frame_dt = 1.0 / rate_hz
    n_frames = int(math.floor(t_end * rate_hz + 1e-9)) + 1
    t_frames = np.arange(n_frames) * frame_dt
    ratio = frame_dt / sim.dt
    exact = abs(ratio - round(ratio)) < 1e-9 and round(ratio) >= 1
    if progress:
        print(f"rotochute simulate: running {t_end:.3f} s at dt = {sim.dt * 1e3:g} ms ...", file=sys.stderr)
    try:
        acted = through_radio(commands, float(t_frames[-1]) + 0.1) if radio else commands  # as the vehicle gets them
        tr = sim.run(acted, t_frames[-1] + (0.0 if exact else sim.dt), record_dt=frame_dt if exact else sim.dt)
    except ModelDiverged as exc:  # pragma: no cover - run() catches it and sets meta
        raise SimulationError(f"the model diverged {exc}") from None
    if progress and tr.meta.get("wall_s"):
        model_s, wall_s, cpu_s = tr.meta["model_s"], tr.meta["wall_s"], tr.meta["cpu_s"]
        print(
            f"rotochute simulate: model ran {model_s:.3f} s in {cpu_s:.4f} s of processor time"
            f" ({model_s / max(cpu_s, 1e-9):.0f}x real time on one core; {wall_s:.4f} s wall; stepping and recording)",
            file=sys.stderr,
        )
    if tr.meta.get("diverged"):
        raise SimulationError(
            f"the model diverged {tr.meta['diverged']} (effects: {model.effects or 'none'}); no trial written"
        )
    states = _at_times(tr, t_frames)
    cg_F = states["cg_F"]
    markers = marker_positions_world_batch(states["pos_I"], T_IB(states["euler"]), cg_F, states["phase"], layout)
    markers = add_vicon_noise(markers, noise_m, occlusion, rng=seed)
    truth = truth_columns(t_frames, states)
    c_t, c_rot, c_psi = commands_to_columns(commands)
    d_im = float(model.params.get("vehicle.internal_mass_d_ref"))
    extra = {
        "simulated": {
            "start": start,
            "effects": [repr(e) for e in model.effects],
            "noise_mm": noise_m * 1e3,
            "occlusion": float(occlusion),
            "seed": int(seed),
            "dt_s": sim.dt,
        }
    }
    return Trial(
        name=name,
        description=f"simulated by rotochute simulate ({start})",
        frame_rate_hz=float(rate_hz),
        layout=layout,
        internal_mass=InternalMass(d_im, float(states["psi_im"][0])),
        frame=np.arange(n_frames, dtype=np.int64),
        time=t_frames,
        markers=markers,
        marker_names=tuple(layout.names),
        cmd_time=c_t,
        rotor_cmd=c_rot,
        servo_cmd=c_psi,
        truth=truth,
        extra=extra,
        source="simulated",
        length_unit="mm",
    )


def _at_times(tr: Trajectory, t: np.ndarray) -> dict[str, np.ndarray]:
    """Recorded states at times t (s): exact samples where they match, else linear interpolation (yaw unwrapped)."""
    euler = tr.euler.copy()
    euler[:, 2] = np.unwrap(euler[:, 2])
    cg = np.column_stack([tr.col("cg_x"), tr.col("cg_y"), tr.col("cg_z")])
    src = {
        "pos_I": tr.pos_I,
        "euler": euler,
        "vel_B": tr.vel_B,
        "omega_B": tr.omega_B,
        "cg_F": cg,
        "rotor_speed": tr.rotor_speed,
        "phase": tr.a[:, dyn.A_PHASE],
        "psi_im": tr.a[:, dyn.A_PSI],
        "n_contact": tr.col("n_contact"),
    }
    if len(tr.t) == len(t) and np.allclose(tr.t, t, atol=1e-9):
        return {k: np.array(v, dtype=float) for k, v in src.items()}
    out = {}
    for k, v in src.items():
        v = np.asarray(v, dtype=float)
        if v.ndim == 1:
            out[k] = np.interp(t, tr.t, v)
        else:
            out[k] = np.column_stack([np.interp(t, tr.t, v[:, j]) for j in range(v.shape[1])])
    out["n_contact"] = np.round(out["n_contact"])
    return out


def truth_columns(t: np.ndarray, states: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """truth.csv columns: mass center in world (m), paper Euler (deg), world velocity (m/s), body rates (deg/s), rotor (rpm), psi_IM (deg), contacts."""
    pos_W = paper_to_world(states["pos_I"])
    vel_W = paper_to_world(np.einsum("nij,nj->ni", T_IB(states["euler"]), states["vel_B"]))
    eul = np.degrees(states["euler"])
    eul[:, 2] = (eul[:, 2] + 180.0) % 360.0 - 180.0
    w = np.degrees(states["omega_B"])
    return {
        "time_s": np.asarray(t, float),
        "x_m": pos_W[:, 0],
        "y_m": pos_W[:, 1],
        "z_m": pos_W[:, 2],
        "roll_deg": eul[:, 0],
        "pitch_deg": eul[:, 1],
        "yaw_deg": eul[:, 2],
        "rotor_speed_rpm": states["rotor_speed"] * 30.0 / math.pi,
        "vx_m_s": vel_W[:, 0],
        "vy_m_s": vel_W[:, 1],
        "vz_m_s": vel_W[:, 2],
        "u_m_s": states["vel_B"][:, 0],
        "v_m_s": states["vel_B"][:, 1],
        "w_m_s": states["vel_B"][:, 2],
        "p_deg_s": w[:, 0],
        "q_deg_s": w[:, 1],
        "r_deg_s": w[:, 2],
        "rotor_phase_rad": states["phase"],
        "psi_im_deg": np.degrees(states["psi_im"]),
        "n_contact": states["n_contact"],
    }


def main(argv: Sequence[str] | None = None) -> int:
    """Stand-alone entry (the `rotochute` CLI normally routes here)."""
    from rotochute_sim.cli.main import main as cli_main

    return cli_main(["simulate", *(argv if argv is not None else sys.argv[1:])])
