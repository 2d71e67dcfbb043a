"""Synthetic trials: what a Vicon would have recorded of the model (plus effects) under commands.

A Trial (world-frame markers with Gaussian noise and occlusions, the commands as sent, the
model's own states as truth) from one model run through rotochute_sim.model.run.run_from,
the same run path the replay of measured trials uses. ``rotochute simulate`` writes it.

Start: without ``init`` the vehicle rests on the cushion, settled for integrator.settle_time
with the internal mass at the first servo command; with ``init`` it starts where told.
Frames are at k / rate_hz; the model runs at integrator.dt and is recorded at every frame
when 1/rate_hz is a multiple of dt, otherwise every step and interpolated linearly.
"""

from __future__ import annotations

import dataclasses
import math
import sys

import numpy as np

from rotochute_sim.errors import ModelDiverged, UserError
from rotochute_sim.model import dynamics as dyn
from rotochute_sim.model.frames import T_IB
from rotochute_sim.model.run import Start, run_from
from rotochute_sim.model.simulator import Commands, Trajectory
from rotochute_sim.model.vehicle import InitialCondition, Model
from rotochute_sim.sensing.markers import MarkerLayout, add_vicon_noise, marker_positions_world_batch
from rotochute_sim.trials.commands import commands_to_columns, through_radio
from rotochute_sim.trials.format import InternalMass, Trial
from rotochute_sim.trials.truth import truth_columns

__all__ = ["simulate_trial", "simulate_run", "truth_columns", "SimulationError", "DEFAULT_TAIL_S"]

#: time simulated after the last command when no duration is given, s
DEFAULT_TAIL_S = 2.0


class SimulationError(UserError):
    """The model could not produce the trial (diverged, or a duration/rate that makes no trial)."""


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
    return simulate_run(
        model, commands, init, rate_hz, noise_m, occlusion, seed, name, duration, layout, progress, radio
    )[1]


def simulate_run(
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
) -> tuple[Trajectory, Trial]:
    """The model's run (trajectory recorded at the frame times, trial clock s) and the Trial it makes, as simulate_trial."""
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise SimulationError(f"frame rate must be a positive number of Hz, got {rate_hz:g}")
    t_end = float(commands.time_s[-1] + DEFAULT_TAIL_S) if duration is None else float(duration)
    if not (math.isfinite(t_end) and t_end > 0):
        raise SimulationError(f"duration must be a positive number of s, got {t_end:g}")
    layout = layout or MarkerLayout.default()
    psi0 = float(commands.at(0.0)[1])
    dt = model.dt
    if init is None:
        if progress:
            print("rotochute simulate: settling on the ground ...", file=sys.stderr)
        first = Start("settled", 0.0, InitialCondition(psi_im=psi0))
        start = "settled on the ground"
    else:
        if init.psi_im is None:
            init = dataclasses.replace(init, psi_im=psi0)
        first = Start("measured", 0.0, init)
        start = "initial condition"
    frame_dt = 1.0 / rate_hz
    n_frames = int(math.floor(t_end * rate_hz + 1e-9)) + 1
    t_frames = np.arange(n_frames) * frame_dt
    ratio = frame_dt / dt
    exact = abs(ratio - round(ratio)) < 1e-9 and round(ratio) >= 1
    if progress:
        print(f"rotochute simulate: running {t_end:.3f} s at dt = {dt * 1e3:g} ms ...", file=sys.stderr)
    try:
        acted = through_radio(commands, float(t_frames[-1]) + 0.1) if radio else commands  # as the vehicle gets them
        tr = run_from(model, first, acted, t_frames[-1] + (0.0 if exact else dt), record_dt=frame_dt if exact else dt)
    except ModelDiverged as exc:  # pragma: no cover - run() catches it and sets meta
        raise SimulationError(f"the model diverged {exc}") from None
    if tr.meta.get("diverged"):
        raise SimulationError(
            f"the model diverged {tr.meta['diverged']} (effects: {model.effects or 'none'}); no trial written"
        )
    if progress and tr.meta.get("wall_s"):
        model_s, wall_s, cpu_s = tr.meta["model_s"], tr.meta["wall_s"], tr.meta["cpu_s"]
        print(
            f"rotochute simulate: model ran {model_s:.3f} s in {cpu_s:.4f} s of processor time"
            f" ({model_s / max(cpu_s, 1e-9):.0f}x real time on one core; {wall_s:.4f} s wall; stepping and recording)",
            file=sys.stderr,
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
            "dt_s": dt,
        }
    }
    return tr, Trial(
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
