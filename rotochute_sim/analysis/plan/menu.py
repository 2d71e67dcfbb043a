"""The menu of flights: single hops, two-step throttle profiles and drops (numbers in params/plan.yaml)."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rotochute_sim.model.frames import wrap_angle
from rotochute_sim.model.params import DEG, RPM, Params
from rotochute_sim.model.simulator import Commands
from rotochute_sim.model.vehicle import InitialCondition


@dataclass(frozen=True)
class Flight:
    """One flight of the menu: its kind, its settings (SI: rad/s, s, rad, m) and how to fly it."""

    kind: str  # "hop", "two_step", "drop" (menu) or "flown" (a trial already flown)
    settings: dict[str, float] = field(hash=False)
    commands: Commands = field(hash=False, repr=False)
    duration: float = 0.0
    init: InitialCondition | None = field(default=None, hash=False, repr=False)  # None: from rest on the ground

    def describe(self) -> str:
        """The flight in the lab's words (rpm, s, deg, m)."""
        s = self.settings
        if self.kind == "hop":
            return f"hop at {s['rpm'] / RPM:.0f} rpm for {s['pulse_s']:.2f} s, mass at {s['psi_im'] / DEG:.0f} deg"
        if self.kind == "two_step":
            return (
                f"two-step throttle: {s['rpm'] / RPM:.0f} rpm for {s['step_s']:.2f} s, then {s['rpm_low'] / RPM:.0f} rpm"
                f" to {s['pulse_s']:.2f} s, mass at {s['psi_im'] / DEG:.0f} deg"
            )
        if self.kind == "flown":
            return "a flown trial"
        return (
            f"drop from {s['drop_altitude_m']:.2f} m, roll {s['roll'] / DEG:.0f} deg, pitch {s['pitch'] / DEG:.0f} deg,"
            " rotor off"
        )

    def settings_display(self) -> dict[str, float]:
        """Settings in the lab's units: rpm, s, deg, m (the --json form)."""
        conv = {"rpm": 1 / RPM, "rpm_low": 1 / RPM, "psi_im": 1 / DEG, "roll": 1 / DEG, "pitch": 1 / DEG}
        names = {"rpm_low": "rpm_low", "psi_im": "psi_im_deg", "roll": "roll_deg", "pitch": "pitch_deg"}
        return {names.get(k, k): round(float(v) * conv.get(k, 1.0), 4) for k, v in self.settings.items()}

    def write_commands(self, path: str | Path) -> Path:
        """The flight's commands as the trial format's commands.csv (as sent: rpm, deg)."""
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        rows = ["time_s,rotor_speed_cmd_rpm,servo_cmd_deg"]
        c = self.commands
        for t, w, psi in zip(c.time_s, c.rotor, c.psi):
            rows.append(f"{t:.3f},{w / RPM:.1f},{np.degrees(psi) % 360.0:.1f}")
        p.write_text("\n".join(rows) + "\n")
        return p


def _hop(rpm: float, pulse: float, psi: float, tail: float) -> Flight:
    cmd = Commands(np.array([0.0, 0.5, 0.5 + pulse]), np.array([0.0, rpm, 0.0]), np.full(3, psi))
    return Flight("hop", {"rpm": rpm, "pulse_s": pulse, "psi_im": psi}, cmd, 0.5 + pulse + tail)


def _two_step(high: float, step: float, low: float, total: float, psi: float, tail: float) -> Flight:
    cmd = Commands(np.array([0.0, 0.5, 0.5 + step, 0.5 + total]), np.array([0.0, high, low, 0.0]), np.full(4, psi))
    s = {"rpm": high, "step_s": step, "rpm_low": low, "pulse_s": total, "psi_im": psi}
    return Flight("two_step", s, cmd, 0.5 + total + tail)


def _drop(alt: float, roll: float, pitch: float, psi: float, duration: float) -> Flight:
    init = InitialCondition(altitude=alt, roll=roll, pitch=pitch, psi_im=psi)
    s = {"drop_altitude_m": alt, "roll": roll, "pitch": pitch, "psi_im": psi}
    return Flight("drop", s, Commands.constant(0.0, psi), duration, init)


def build_menu(P: Params, kinds: tuple[str, ...] = ("hop", "two_step", "drop")) -> list[Flight]:
    """Every flight of the menu of params/plan.yaml (before feasibility), hops first."""
    g = P.get
    vals = {
        k: np.atleast_1d(np.asarray(g(f"plan.{k}"), dtype=float))
        for k in (
            "hop_rpm",
            "hop_pulse",
            "hop_psi",
            "step_rpm_high",
            "step_time",
            "step_rpm_low",
            "step_total",
            "drop_altitude",
            "drop_roll",
            "drop_pitch",
        )
    }
    tail, psi0 = float(g("plan.tail")), float(g("plan.psi_default"))
    out: list[Flight] = []
    if "hop" in kinds:
        for rpm, pulse, psi in itertools.product(vals["hop_rpm"], vals["hop_pulse"], vals["hop_psi"]):
            out.append(_hop(float(rpm), float(pulse), float(wrap_angle(psi)), tail))
    if "two_step" in kinds:
        for hi, st, lo, tot in itertools.product(
            vals["step_rpm_high"], vals["step_time"], vals["step_rpm_low"], vals["step_total"]
        ):
            if st < tot:
                out.append(_two_step(float(hi), float(st), float(lo), float(tot), psi0, tail))
    if "drop" in kinds:
        for alt, roll, pitch in itertools.product(vals["drop_altitude"], vals["drop_roll"], vals["drop_pitch"]):
            out.append(_drop(float(alt), float(roll), float(pitch), psi0, float(g("plan.drop_duration"))))
    return out


@dataclass(frozen=True)
class Room:
    """The lab: floor length and width (m, the vehicle starts at the centre) and ceiling height (m)."""

    length: float
    width: float
    height: float

    @classmethod
    def from_params(cls, P: Params, text: str | None = None) -> Room:
        """From params/plan.yaml, or from ``--room LxWxH`` (m)."""
        if text:
            parts = text.lower().split("x")
            try:
                nums = [float(v) for v in parts]
            except ValueError:
                nums = []
            if len(nums) != 3 or not all(np.isfinite(nums)) or min(nums) <= 0:
                from rotochute_sim.errors import UserError

                raise UserError(f"--room '{text}': expected LENGTHxWIDTHxHEIGHT in m, e.g. 6x6x3.5")
            return cls(*nums)
        return cls(float(P.get("plan.room_length")), float(P.get("plan.room_width")), float(P.get("plan.room_height")))


def flight_of_trial(trial, rest_speed: float = 0.05) -> Flight:
    """A flown trial as a Flight: its commands as sent, from rest on the ground or from its measured start."""
    from rotochute_sim.sensing.estimator import estimate_trial

    t0 = float(trial.time[0])
    cmd = Commands(
        np.maximum(np.asarray(trial.cmd_time, float) - t0, 0.0),
        np.asarray(trial.rotor_cmd, float),
        np.asarray(trial.servo_cmd, float),
    )
    if len(cmd.time_s) == 0 or cmd.time_s[0] > 0:
        cmd = Commands(
            np.append(0.0, cmd.time_s), np.append(0.0, cmd.rotor), np.append(trial.internal_mass.psi_im, cmd.psi)
        )
    duration = float(trial.time[-1] - t0)
    est = estimate_trial(trial)
    k = int(np.flatnonzero(est.valid)[0]) if est.valid.any() else 0
    from rotochute_sim.model.frames import paper_to_world

    v_W = paper_to_world(est.T_IB[k] @ est.vel_B[k])
    psi = float(trial.internal_mass.psi_im)
    settings = {"psi_im": psi, "trial": 0.0}
    if np.linalg.norm(v_W) < rest_speed and -est.pos_I[k, 2] < 0.3:
        return Flight("flown", settings, cmd, duration)
    init = InitialCondition(
        altitude=float(-est.pos_I[k, 2]),
        x=float(est.pos_I[k, 0]),
        y=float(est.pos_I[k, 1]),
        roll=float(est.euler[k, 0]),
        pitch=float(est.euler[k, 1]),
        yaw=float(est.euler[k, 2]),
        vx=float(v_W[0]),
        vy=float(v_W[1]),
        vz=float(v_W[2]),
        p=float(est.omega_B[k, 0]),
        q=float(est.omega_B[k, 1]),
        r=float(est.omega_B[k, 2]),
        psi_im=psi,
    )
    return Flight("flown", settings, cmd, duration, init)
