"""The compared channels (paper units: mm, deg, m/s, deg/s, rpm) and the statistics of their errors.

One table for every command: compare prints it, diagnose and fit split their output error by
it, the reports plot it. x is range, y cross range (paper frame), altitude up; yaw wrapped to
+-180 deg. Errors are simulated - measured.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from rotochute_sim.model.frames import wrap_angle
from rotochute_sim.model.params import RPM

__all__ = [
    "ChannelInfo",
    "CHANNELS",
    "CHANNEL",
    "POSITION",
    "ATTITUDE",
    "ErrorStats",
    "pool",
    "channels_from_states",
    "match_euler_branch",
    "num",
]


@dataclass(frozen=True)
class ChannelInfo:
    """One compared quantity: key, label, unit (paper units), group."""

    key: str
    label: str
    unit: str
    group: str


#: compared channels, in report order
CHANNELS: tuple[ChannelInfo, ...] = (
    ChannelInfo("x_mm", "range x", "mm", "position"),
    ChannelInfo("y_mm", "cross range y", "mm", "position"),
    ChannelInfo("altitude_mm", "altitude", "mm", "position"),
    ChannelInfo("roll_deg", "roll", "deg", "attitude"),
    ChannelInfo("pitch_deg", "pitch", "deg", "attitude"),
    ChannelInfo("yaw_deg", "yaw", "deg", "attitude"),
    ChannelInfo("u_m_s", "body velocity u", "m/s", "velocity"),
    ChannelInfo("v_m_s", "body velocity v", "m/s", "velocity"),
    ChannelInfo("w_m_s", "body velocity w", "m/s", "velocity"),
    ChannelInfo("p_deg_s", "roll rate p", "deg/s", "rate"),
    ChannelInfo("q_deg_s", "pitch rate q", "deg/s", "rate"),
    ChannelInfo("r_deg_s", "yaw rate r", "deg/s", "rate"),
    ChannelInfo("rotor_speed_rpm", "rotor speed", "rpm", "rotor"),
)
CHANNEL = {c.key: c for c in CHANNELS}
#: the position and attitude channels (the output error of diagnose and fit)
LOAD_AXES = ("F_x", "F_y", "F_z", "M_x", "M_y", "M_z")  # force inertial (paper I), moment body
POSITION = ("x_mm", "y_mm", "altitude_mm")
ATTITUDE = ("roll_deg", "pitch_deg", "yaw_deg")


def num(x: float | None) -> float | None:
    """A JSON number: rounded to 6 decimals, None for NaN/inf/None."""
    return None if x is None or not math.isfinite(x) else round(float(x), 6)


@dataclass
class ErrorStats:
    """Error (simulated - measured) statistics of one channel over some samples, in the channel's unit."""

    n: int = 0
    sum: float = 0.0
    sum_sq: float = 0.0
    peak: float = 0.0  # largest |error|
    peak_time_s: float = math.nan
    peak_trial: str = ""

    @classmethod
    def of(cls, err: np.ndarray, t: np.ndarray, trial: str = "") -> ErrorStats:
        """Statistics of the finite entries of err (channel unit) at times t (s)."""
        ok = np.isfinite(err)
        e, tt = err[ok], t[ok]
        if e.size == 0:
            return cls()
        k = int(np.argmax(np.abs(e)))
        return cls(int(e.size), float(e.sum()), float(np.dot(e, e)), float(abs(e[k])), float(tt[k]), trial)

    def merged(self, other: ErrorStats) -> ErrorStats:
        """Pooled statistics of both sample sets."""
        big = self if self.peak >= other.peak else other
        return ErrorStats(
            self.n + other.n,
            self.sum + other.sum,
            self.sum_sq + other.sum_sq,
            big.peak,
            big.peak_time_s,
            big.peak_trial,
        )

    @property
    def rms(self) -> float:
        """Root mean square error (NaN without samples)."""
        return math.sqrt(self.sum_sq / self.n) if self.n else math.nan

    @property
    def mean(self) -> float:
        """Mean error, i.e. bias (NaN without samples)."""
        return self.sum / self.n if self.n else math.nan

    def to_json(self) -> dict:
        """{"n", "rms", "peak", "mean", "peak_time_s"} (+ "peak_trial" when pooled), NaN as null."""
        d = {
            "n": self.n,
            "rms": num(self.rms),
            "peak": num(self.peak if self.n else math.nan),
            "mean": num(self.mean),
            "peak_time_s": num(self.peak_time_s),
        }
        if self.peak_trial:
            d["peak_trial"] = self.peak_trial
        return d


def pool(stats: Iterable[ErrorStats]) -> ErrorStats:
    """Pooled statistics of several sample sets."""
    out = ErrorStats()
    for s in stats:
        out = out.merged(s)
    return out


def channels_from_states(
    pos_I: np.ndarray, euler: np.ndarray, vel_B: np.ndarray, omega_B: np.ndarray, rotor_speed: np.ndarray
) -> dict[str, np.ndarray]:
    """Channel series (CHANNELS units) from states: position (N,3) paper m, Euler (N,3) rad, body velocity m/s, rates rad/s, rotor rad/s."""
    pos = np.asarray(pos_I, dtype=float)
    eul = np.degrees(np.asarray(euler, dtype=float))
    w = np.degrees(np.asarray(omega_B, dtype=float))
    vel = np.asarray(vel_B, dtype=float)
    return {
        "x_mm": pos[:, 0] * 1e3,
        "y_mm": pos[:, 1] * 1e3,
        "altitude_mm": -pos[:, 2] * 1e3,
        "roll_deg": eul[:, 0],
        "pitch_deg": eul[:, 1],
        "yaw_deg": wrap_angle(eul[:, 2], 180.0),
        "u_m_s": vel[:, 0],
        "v_m_s": vel[:, 1],
        "w_m_s": vel[:, 2],
        "p_deg_s": w[:, 0],
        "q_deg_s": w[:, 1],
        "r_deg_s": w[:, 2],
        "rotor_speed_rpm": np.asarray(rotor_speed, dtype=float) / RPM,
    }


def match_euler_branch(sim: dict[str, np.ndarray], meas: dict[str, np.ndarray]) -> None:
    """Write the simulated Euler angles (deg) in whichever of their two equivalent forms is nearer the measured ones.

    (phi, theta, psi) and (phi + 180, 180 - theta, psi + 180) are the same attitude; near
    pitch +-90 deg a tiny attitude difference flips which one Eqs. 46-48 return, and an
    Euler error taken across the flip would be ~180 deg for no physical reason.
    """
    a = np.stack([sim[k] for k in ATTITUDE], axis=1)
    m = np.stack([meas[k] for k in ATTITUDE], axis=1)
    other = wrap_angle(np.column_stack([a[:, 0] + 180.0, 180.0 - a[:, 1], a[:, 2] + 180.0]), 180.0)
    e_a = np.linalg.norm(wrap_angle(a - m, 180.0), axis=1)
    e_b = np.linalg.norm(wrap_angle(other - m, 180.0), axis=1)
    use = np.isfinite(e_b) & (e_b < e_a)
    for j, k in enumerate(ATTITUDE):
        sim[k] = np.where(use, other[:, j], a[:, j])
