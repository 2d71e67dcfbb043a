"""One way to run the model from a start: settled on the ground at a place and yaw, or at a given state.

Every model run through a trial goes through :func:`run_from`: the replay of measured trials
(rotochute_sim.analysis.replay), the synthetic-trial writer (rotochute_sim.trials.synthetic)
and ``simulator.simulate``. A ``settled`` start is the simulator's own settling
(Simulator.reset_on_ground, integrator.settle_time), moved to x, y and turned to the yaw;
a ``measured`` start is the initial condition as given, optionally with the actuator states
(rotor speed, phase, charge, servo) carried over from an earlier run of the model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rotochute_sim.model import dynamics as dyn
from rotochute_sim.model.params import RPM
from rotochute_sim.model.simulator import Commands, Simulator, Trajectory
from rotochute_sim.model.vehicle import InitialCondition, Model

__all__ = ["Start", "settled_state", "run_from"]


@dataclass
class Start:
    """How a run starts: mode 'settled' (at init.x, y, yaw) or 'measured' (init as given), at trial time t0 (s).

    ``kind`` says why the run starts there ('trial', 'hop', 'landing'); ``actuators`` (4,), if
    given, replaces the actuator state of a measured start (the model's own, from the run before).
    """

    mode: str
    t0: float
    init: InitialCondition
    kind: str = "trial"
    actuators: np.ndarray | None = None

    def to_json(self) -> dict:
        """Start in the CLI's units (m, deg, m/s world, deg/s, rpm)."""
        ic = self.init
        d = {
            "mode": self.mode,
            "kind": self.kind,
            "t0_s": round(self.t0, 6),
            "altitude_m": round(ic.altitude, 6),
            "x_m": round(ic.x, 6),
            "y_m": round(ic.y, 6),
        }
        for k in ("roll", "pitch", "yaw"):
            d[f"{k}_deg"] = round(math.degrees(getattr(ic, k)), 4)
        for k in ("p", "q", "r"):
            d[f"{k}_deg_s"] = round(math.degrees(getattr(ic, k)), 4)
        for k in ("vx", "vy", "vz"):
            d[f"{k}_m_s"] = round(getattr(ic, k), 6)
        d["rotor_speed_rpm"] = round(ic.rotor_speed / RPM, 3)
        return d


_SETTLED: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
_ROTOR_ONLY = np.array([dyn.PRM[n] for n in dyn.ROTOR_ONLY_PRM])


def _rest_key(model: Model, psi_im: float) -> tuple:
    """What the model's rest pose on the cushion depends on: its parameters but the rotor's, its effects but those
    driven by the rotor, the internal mass angle (rad), the step (s) and the hull."""
    prm = model.prm.copy()
    prm[_ROTOR_ONLY] = 0.0
    effects = tuple(repr(e) for e in model.effects if not getattr(e, "rotor_driven", False))
    return (prm.tobytes(), effects, float(psi_im), float(model.dt), model.verts.tobytes())


def settled_state(
    model: Model, psi_im: float, x: float = 0.0, y: float = 0.0, yaw: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Paper state and actuator state of the model settled on its cushion (internal mass at psi_im rad), moved to x, y (m) and turned to yaw (rad).

    The settling (Simulator.reset_on_ground) is cached per model parameters, effects and psi_im, leaving out
    what cannot act with the rotor stopped (dynamics.ROTOR_ONLY_PRM, effects declared ``rotor_driven``): the
    models of a search that differ in thrust, motor or a rotor effect share one rest pose.
    The contact springs are inertial displacements per vertex: free to translate, turned with the yaw.
    """
    key = _rest_key(model, psi_im)
    if key not in _SETTLED:
        if len(_SETTLED) > 256:
            _SETTLED.clear()
        sim = Simulator(model, settle=False)
        sim.reset_on_ground(psi_im=psi_im, settle=True)
        _SETTLED[key] = sim.state()
    xs, a = _SETTLED[key]
    xs, a = xs.copy(), a.copy()
    dpsi = yaw - xs[5]
    xs[0], xs[1], xs[5] = x, y, yaw
    if dpsi != 0.0:
        c, s = math.cos(dpsi), math.sin(dpsi)
        springs = xs[dyn.N_RIGID :].reshape(-1, 3)
        sx, sy = springs[:, 0].copy(), springs[:, 1].copy()
        springs[:, 0], springs[:, 1] = c * sx - s * sy, s * sx + c * sy
    return xs, a


def run_from(
    model: Model, start: Start, commands: Commands, t_end: float, record_dt: float | None = None
) -> Trajectory:
    """Run the model from a Start under commands on the trial clock (s) until trial time t_end (s); trajectory time is trial time."""
    sim = Simulator(model, settle=False)
    ic = start.init
    if start.mode == "settled":
        psi = model.psi_im_ref if ic.psi_im is None else ic.psi_im
        sim.set_state(*settled_state(model, psi, ic.x, ic.y, ic.yaw))
    elif start.mode == "measured":
        sim.reset(ic)
        if start.actuators is not None:
            x, _ = sim.state()
            sim.set_state(x, np.asarray(start.actuators, dtype=float))
    else:
        raise ValueError(f"start mode must be 'settled' or 'measured', got {start.mode!r}")
    shifted = Commands(np.maximum(np.asarray(commands.time_s, float) - start.t0, 0.0), commands.rotor, commands.psi)
    tr = sim.run(shifted, t_end - start.t0, record_dt=record_dt or sim.dt)
    tr.t = tr.t + start.t0
    return tr
