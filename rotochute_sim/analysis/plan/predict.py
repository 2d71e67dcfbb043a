"""One flight predicted by one model: the Vicon marker tracks a lab would record, and what makes it feasible."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from rotochute_sim.analysis.plan.menu import Flight, Room
from rotochute_sim.analysis.replay import TOUCHDOWN_MARGIN_M, landing_ends
from rotochute_sim.model import dynamics as dyn
from rotochute_sim.model.frames import T_IB
from rotochute_sim.model.frames import tilt as body_tilt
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
    rotor: np.ndarray | None = None  # (N,) rad/s, the lower rotor's speed (as the rotor markers measure it)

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


def _start(sim: Simulator, model: Model, flight: Flight, roll_offset: float) -> None:
    """Put the simulator at the flight's start (settled on the ground, or its initial condition), tilted by roll_offset."""
    if flight.init is None:
        x, a = settled_state(model, float(flight.settings["psi_im"]))
        x[3] += roll_offset
        x[12] += roll_offset
        sim.set_state(x, a, 0.0)
    else:
        sim.reset(dataclasses.replace(flight.init, roll=flight.init.roll + roll_offset))


def _markers(tr: Trajectory, layout: MarkerLayout) -> np.ndarray:
    return marker_positions_world_batch(tr.pos_I, T_IB(tr.euler), tr.cg_F(), tr.a[:, dyn.A_PHASE], layout)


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
    _start(sim, model, flight, roll_offset)
    acted = through_radio(flight.commands, flight.duration + 0.1)
    tr = sim.run(acted, flight.duration, record_dt=record_dt)
    markers = _markers(tr, layout)
    powered = tr.rotor_cmd > 0
    tilt = np.degrees(body_tilt(tr.euler[:, 0], tr.euler[:, 1]))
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
        rotor=np.asarray(tr.rotor_speed, dtype=float),
    )


@dataclass
class Track:
    """Marker tracks of a flight run in pieces (restarted from a reference's states): samples (s), markers (m),
    rotor speed (rad/s)."""

    t: np.ndarray
    markers: np.ndarray  # (N, M, 3) world, m
    rotor: np.ndarray | None = None  # (N,) rad/s


def landing_restarts(model: Model, reference: Prediction) -> list[int]:
    """Sample indices at which diagnose's replay (restart policy 'landings') would start a new run on this flight.

    As analysis.replay does on a measured trial: the last sample more than TOUCHDOWN_MARGIN_M
    above the resting altitude after TOUCHDOWN_FLIGHT_S or more of flight, so each landing is
    judged from where the vehicle really came down, not from where an error in flight took it.
    """
    tr = reference.trajectory
    psi = np.asarray(tr.psi_cmd, dtype=float)
    uniq = np.unique(psi)
    rest = np.array([model.resting_altitude(float(p)) for p in uniq])[np.searchsorted(uniq, psi)]
    return landing_ends(tr.t, tr.altitude - rest > TOUCHDOWN_MARGIN_M)


def predict_restarted(
    model: Model,
    flight: Flight,
    reference: Prediction,
    starts: Sequence[int],
    record_dt: float = 0.01,
    layout: MarkerLayout | None = None,
    roll_offset: float = 0.0,
) -> Track:
    """Fly ``flight`` with ``model`` from its start, and again from the reference's state at each of ``starts`` (sample
    indices, landing_restarts), ``roll_offset`` (rad) added at each start: the flight as diagnose's replay would judge
    it were ``reference`` what the Vicon recorded."""
    if not starts:
        p = predict(model, flight, record_dt, layout, roll_offset)
        return Track(p.t, p.markers, p.rotor)
    layout = layout or MarkerLayout.default()
    acted = through_radio(flight.commands, flight.duration + 0.1)
    ref = reference.trajectory
    ends = [float(ref.t[k]) for k in starts] + [flight.duration]
    ts, ms, rs = [], [], []
    sim = Simulator(model, settle=False)
    _start(sim, model, flight, roll_offset)
    for i, t_end in enumerate(ends):
        if i > 0:  # in free flight just before a touchdown: the rigid states and actuators, no spring loaded
            k = starts[i - 1]
            x = np.zeros(model.n_states)
            x[: dyn.N_RIGID] = ref.x[k]
            x[3] += roll_offset
            x[12] += roll_offset
            sim.set_state(x, ref.a[k].copy(), float(ref.t[k]))
        tr = sim.run(acted, t_end, record_dt=record_dt)
        keep = slice(0, -1) if i < len(ends) - 1 else slice(None)  # the next piece starts at this one's last sample
        ts.append(tr.t[keep])
        ms.append(_markers(tr, layout)[keep])
        rs.append(np.asarray(tr.rotor_speed, dtype=float)[keep])
    return Track(np.concatenate(ts), np.concatenate(ms), np.concatenate(rs))


def marker_separation(a: Prediction | Track, b: Prediction | Track) -> np.ndarray:
    """Mean distance between the two predictions' markers at each sample (m), over the common samples."""
    n = min(len(a.t), len(b.t))
    return np.linalg.norm(a.markers[:n] - b.markers[:n], axis=2).mean(axis=1)


def chaos_floor(
    model: Model,
    flight: Flight,
    reference: Prediction,
    roll: float,
    record_dt: float,
    starts: Sequence[int] | None = None,
) -> np.ndarray:
    """How far the same flight parts from itself when the start tilts by ``roll`` rad (m, per sample).

    Small in flight, large after a landing whose outcome is chaotic: a difference between two
    explanations below this floor cannot be told from the scatter of repeated flights. With
    ``starts`` (landing_restarts) the flight is restarted there, tilted again, as diagnose judges it.
    """
    if starts:
        other = predict_restarted(model, flight, reference, starts, record_dt, roll_offset=roll)
    else:
        other = predict(model, flight, record_dt=record_dt, roll_offset=roll)
    floor = marker_separation(reference, other)
    out = np.full(len(reference.t), floor[-1] if len(floor) else 0.0)
    out[: len(floor)] = floor
    edges = [0, *(starts or []), len(out)]
    for i0, i1 in zip(edges[:-1], edges[1:]):  # once a landing has scattered a run it stays scattered
        out[i0:i1] = np.maximum.accumulate(out[i0:i1]) if i1 > i0 else out[i0:i1]
    return out


def phases(model: Model, pred: Prediction) -> np.ndarray:
    """Phase code of each sample of a prediction (analysis.phases: resting, contact, powered or unpowered flight)."""
    from rotochute_sim.analysis.phases import lowest_point_altitude, phase_labels

    tr = pred.trajectory
    low = lowest_point_altitude(model, tr.pos_I, tr.euler, tr.psi_cmd)
    return phase_labels(tr.t, low, tr.vel_B, tr.omega_B, tr.rotor_cmd)
