"""``simulate``: the model run under commands from a start, as ``rotochute simulate`` runs it, for a notebook.

    run = rs.simulate(model, [(0, 0, 180), (0.3, 2800, 180), (1.3, 0, 180)], duration=4.0)
    run.to_dataframe()          # time_s, phase, x_mm ... rotor_speed_rpm, commands
    run.plot()
    trial = rs.simulate(model, "commands.csv", trial=True, noise_mm=0.5).trial   # as a Vicon records it

The run is rotochute_sim.trials.synthetic.simulate_run (the command's own path): commands as
sent, through the Futaba link unless ``radio=False``; recorded at the frame times.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rotochute_sim.errors import CommandError
from rotochute_sim.model.simulator import Commands, Trajectory
from rotochute_sim.model.vehicle import InitialCondition, Model
from rotochute_sim.trials.format import Trial

__all__ = ["Simulation", "simulate", "as_commands", "as_init"]

CommandsLike = Commands | str | Path | Sequence[Sequence[float]] | Any
InitLike = InitialCondition | str | Mapping[str, float] | None


def as_commands(commands: CommandsLike) -> Commands:
    """Commands (rad/s, rad) from a Commands, a commands.csv path, or rows / a table of (time_s, rpm, deg) as sent.

    A pandas DataFrame needs the columns of commands.csv (time_s, rotor_speed_cmd_rpm, servo_cmd_deg)
    or exactly three columns in that order; rows are checked as the file's are.
    """
    from rotochute_sim.trials.commands import commands_from_columns, read_commands

    if isinstance(commands, Commands):
        return commands
    if isinstance(commands, (str, Path)):
        return read_commands(commands)
    if hasattr(commands, "columns") and hasattr(commands, "to_numpy"):  # a DataFrame
        cols = ["time_s", "rotor_speed_cmd_rpm", "servo_cmd_deg"]
        commands = commands[cols] if all(c in commands.columns for c in cols) else commands
    rows = np.asarray(commands, dtype=float)
    if rows.ndim != 2 or rows.shape[1] != 3 or len(rows) == 0:
        raise CommandError(f"commands: expected rows of (time_s, rpm, deg), got an array of shape {rows.shape}")
    if not np.all(np.isfinite(rows)):
        raise CommandError(f"commands: row {int(np.flatnonzero(~np.isfinite(rows).all(axis=1))[0])}: not finite")
    return commands_from_columns(rows[:, 0], rows[:, 1], rows[:, 2])


def as_init(init: InitLike) -> InitialCondition | None:
    """An initial condition from an InitialCondition (SI), or ``"altitude=1.2,roll=4"`` / ``{"altitude": 1.2, "roll": 4}``
    in the CLI's units (m, deg, world m/s, body deg/s, rpm); None = at rest on the ground, settled."""
    if init is None or isinstance(init, InitialCondition):
        return init
    if isinstance(init, Mapping):
        init = ",".join(f"{k}={float(v)!r}" for k, v in init.items())
    return InitialCondition.parse(str(init))


@dataclass(eq=False)
class Simulation:
    """A model run: the trajectory (trial clock, s; paper frames, SI), its phases, and the Trial a Vicon would record (if asked)."""

    model: Model
    trajectory: Trajectory
    phase: np.ndarray  # (N,) codes into rotochute_sim.analysis.phases.PHASES
    trial: Trial | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        """Length of the run, s."""
        t = self.trajectory.t
        return float(t[-1] - t[0]) if len(t) else 0.0

    def to_dict(self) -> dict[str, Any]:
        """Key figures: duration (s), apex altitude and range at the end (m), peak rotor speed (rpm), phase durations (s)."""
        from rotochute_sim.analysis.phases import PHASES
        from rotochute_sim.model.params import RPM

        tr = self.trajectory
        dt = np.diff(tr.t, append=tr.t[-1])
        k = int(np.argmax(tr.altitude))
        return {
            "duration_s": round(self.duration, 6),
            "apex_altitude_m": round(float(tr.altitude[k]), 6),
            "apex_time_s": round(float(tr.t[k]), 6),
            "final_x_m": round(float(tr.pos_I[-1, 0]), 6),
            "final_y_m": round(float(tr.pos_I[-1, 1]), 6),
            "range_m": round(float(math.hypot(*(tr.pos_I[-1, :2] - tr.pos_I[0, :2]))), 6),
            "peak_rotor_speed_rpm": round(float(np.max(tr.rotor_speed)) / RPM, 3),
            "phase_durations_s": {p: round(float(dt[self.phase == i].sum()), 4) for i, p in enumerate(PHASES)},
            "effects": [repr(e) for e in self.model.effects],
            "diverged": tr.meta.get("diverged"),
            "trial": None if self.trial is None else {"name": self.trial.name, "frames": self.trial.n_frames},
        }

    def summary(self) -> str:
        """A few lines: what ran, the apex, the range, the peak rotor speed, time in each phase."""
        d = self.to_dict()
        ph = ", ".join(f"{p.replace('_', ' ')} {v:.2f} s" for p, v in d["phase_durations_s"].items() if v > 0)
        return "\n".join(
            [
                f"model: paper model + {', '.join(d['effects']) or 'no effects'}; {d['duration_s']:.3f} s",
                f"apex {d['apex_altitude_m']:.3f} m at {d['apex_time_s']:.3f} s; range {d['range_m']:.3f} m; "
                f"peak rotor speed {d['peak_rotor_speed_rpm']:.0f} rpm",
                f"phases: {ph}",
            ]
            + ([f"DIVERGED {d['diverged']}"] if d["diverged"] else [])
        )

    def to_dataframe(self) -> Any:
        """The run's samples as a pandas DataFrame: time_s, phase, channels (mm, deg, m/s, deg/s, rpm), commands (rpm, deg)."""
        from rotochute_sim.analysis.tables import trajectory_frame

        return trajectory_frame(self.trajectory, self.phase)

    def plot(self) -> Any:
        """A matplotlib Figure of altitude and range, roll and pitch, rotor speed and command against time, phases shaded."""
        from rotochute_sim.analysis.plots import trajectory_figure

        return trajectory_figure(self.to_dataframe(), self.phase, self.summary().splitlines()[0])


def _phases(model: Model, tr: Trajectory) -> np.ndarray:
    """Phase codes of a model run from its own states, as the replay labels measured motion (analysis.phases)."""
    from rotochute_sim.analysis.phases import lowest_point_altitude, phase_labels
    from rotochute_sim.model import dynamics as dyn

    psi = tr.a[:, dyn.A_PSI]
    d_im = float(model.params.get("vehicle.internal_mass_d_ref"))
    low = lowest_point_altitude(model, tr.pos_I, tr.euler, psi, d_im)
    return phase_labels(tr.t, low, tr.vel_B, tr.omega_B, np.asarray(tr.rotor_cmd, float))


def simulate(
    model: Model,
    commands: CommandsLike,
    init: InitLike = None,
    duration: float | None = None,
    trial: bool = False,
    rate_hz: float = 500.0,
    noise_mm: float = 0.5,
    occlusion: float = 0.0,
    seed: int = 0,
    name: str = "simulated",
    radio: bool = True,
) -> Simulation:
    """Run the model under ``commands`` (a Commands, a commands.csv path, or (time_s, rpm, deg) rows as sent) from ``init``
    (default: at rest, settled) for ``duration`` s (default: last command + 2 s), recorded at ``rate_hz``.

    With ``trial=True`` the result also carries the Trial a Vicon would record (markers with
    ``noise_mm`` mm noise per axis and ``occlusion`` rate, ``seed``), as ``rotochute simulate`` writes it.
    """
    from rotochute_sim.trials.synthetic import SimulationError, simulate_run

    if not (math.isfinite(noise_mm) and noise_mm >= 0):
        raise SimulationError(f"noise_mm: expected a standard deviation >= 0 mm, got {noise_mm:g}")
    if not 0.0 <= occlusion <= 1.0:
        raise SimulationError(f"occlusion: expected a probability in [0, 1], got {occlusion:g}")
    cmd = as_commands(commands)
    tr, tri = simulate_run(
        model,
        cmd,
        init=as_init(init),
        rate_hz=rate_hz,
        noise_m=noise_mm * 1e-3,
        occlusion=occlusion,
        seed=seed,
        name=name,
        duration=duration,
        radio=radio,
    )
    return Simulation(model, tr, _phases(model, tr), tri if trial else None)
