"""One flight predicted by one model: the Vicon marker tracks a lab would record, and what makes it feasible."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from rotochute_sim.analysis.plan.menu import Flight, Room
from rotochute_sim.model import dynamics as dyn
from rotochute_sim.model.frames import T_IB
from rotochute_sim.model.run import settled_state
from rotochute_sim.model.simulator import Simulator, Trajectory
from rotochute_sim.model.vehicle import Model
from rotochute_sim.sensing.markers import MarkerLayout, marker_positions_world_batch
from rotochute_sim.trials.commands import through_radio


@dataclass
class Prediction:
    """A flight as one model predicts it: samples (s), marker tracks (world, m), the run and its feasibility."""

    t: np.ndarray
    markers: np.ndarray  # (N, M, 3) world, m
    trajectory: Trajectory
    apex_m: float
    charge_mAh: float
    max_launch_tilt_deg: float
    max_offset_m: float
    diverged: str | None = None

    def feasible(
        self, room: Room, ceiling_margin: float, wall_margin: float, charge_mAh: float, tilt_deg: float
    ) -> str:
        """'' if the flight fits the room, the battery and the launch limit, else why not."""
        if self.diverged:
            return f"the model diverged ({self.diverged})"
        if self.apex_m > room.height - ceiling_margin:
            return f"apex {self.apex_m:.2f} m: over the ceiling ({room.height:.2f} m less {ceiling_margin:.2f} m)"
        reach = min(room.length, room.width) / 2 - wall_margin
        if self.max_offset_m > reach:
            return f"goes {self.max_offset_m:.2f} m from the start: out of the room ({reach:.2f} m)"
        if self.charge_mAh > charge_mAh:
            return f"uses {self.charge_mAh:.2f} mAh (more than {charge_mAh:.2f} mAh for one flight)"
        if self.max_launch_tilt_deg > tilt_deg:
            return f"tips over on launch ({self.max_launch_tilt_deg:.0f} deg while powered)"
        return ""


def settle(model: Model, psis: Iterable[float]) -> None:
    """Settle the model on its cushion once for each internal-mass angle (rad), before runs are spread out."""
    for psi in psis:
        settled_state(model, float(psi))


def predict(
    model: Model,
    flight: Flight,
    record_dt: float = 0.01,
    layout: MarkerLayout | None = None,
    roll_offset: float = 0.0,
) -> Prediction:
    """Fly ``flight`` with ``model`` (commands as sent, through the radio link); ``roll_offset`` (rad) tilts the start."""
    layout = layout or MarkerLayout.default()
    sim = Simulator(model, settle=False)
    if flight.init is None:
        x, a = settled_state(model, float(flight.settings["psi_im"]))
        x[3] += roll_offset
        x[12] += roll_offset
        sim.set_state(x, a, 0.0)
    else:
        sim.reset(dataclasses.replace(flight.init, roll=flight.init.roll + roll_offset))
    acted = through_radio(flight.commands, flight.duration + 0.1)
    tr = sim.run(acted, flight.duration, record_dt=record_dt)
    markers = marker_positions_world_batch(tr.pos_I, T_IB(tr.euler), tr.cg_F(), tr.a[:, dyn.A_PHASE], layout)
    powered = tr.rotor_cmd > 0
    tilt = np.degrees(np.arccos(np.clip(np.cos(tr.euler[:, 0]) * np.cos(tr.euler[:, 1]), -1.0, 1.0)))
    offset = np.hypot(tr.pos_I[:, 0] - tr.pos_I[0, 0], tr.pos_I[:, 1] - tr.pos_I[0, 1])
    return Prediction(
        t=tr.t,
        markers=markers,
        trajectory=tr,
        apex_m=float(tr.altitude.max()),
        charge_mAh=float(tr.a[-1, dyn.A_CHARGE] - tr.a[0, dyn.A_CHARGE]) / 3.6,
        max_launch_tilt_deg=float(tilt[powered].max()) if powered.any() else 0.0,
        max_offset_m=float(offset.max()),
        diverged=tr.meta.get("diverged"),
    )


def marker_separation(a: Prediction, b: Prediction) -> np.ndarray:
    """Mean distance between the two predictions' markers at each sample (m), over the common samples."""
    n = min(len(a.t), len(b.t))
    return np.linalg.norm(a.markers[:n] - b.markers[:n], axis=2).mean(axis=1)


def chaos_floor(model: Model, flight: Flight, reference: Prediction, roll: float, record_dt: float) -> np.ndarray:
    """How far the same flight parts from itself when the start tilts by ``roll`` rad (m, per sample).

    Small in flight, large after a landing whose outcome is chaotic: a difference between two
    explanations below this floor cannot be told from the scatter of repeated flights.
    """
    other = predict(model, flight, record_dt=record_dt, roll_offset=roll)
    floor = marker_separation(reference, other)
    out = np.full(len(reference.t), floor[-1] if len(floor) else 0.0)
    out[: len(floor)] = floor
    return np.maximum.accumulate(out)  # once a landing has scattered the flight it stays scattered
