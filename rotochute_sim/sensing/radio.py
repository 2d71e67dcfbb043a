"""Futaba radio link emulation: what the micro-receiver outputs for commands sent to it.

Pure python/numpy, no ROS. Every default lives in ``params/radio.yaml``.

Model (deterministic given the command and query times):

* **Channels.** Throttle -> rotor speed command in rad/s over
  ``[rotor_speed_min, rotor_speed_max]``; servo -> internal-mass angle psi_IM in rad
  over ``[servo_min, servo_max]`` (-pi..pi).
* **Frames.** The transmitter samples the latest command of each channel at the
  frame times ``t_k = frame_phase + k * frame_period`` (14 ms); a command sent between
  two frames is first carried by the next frame (a command at exactly ``t_k`` is in
  frame k).
* **Quantization.** Each channel value is rounded to the nearest of
  ``quantization_steps`` (2048) steps over its span: step = (max - min) / 2048, so both
  ends and (for the servo) 0 are representable.
* **Latency.** Frame k reaches the receiver outputs at ``t_k + latency`` (28 ms = two
  frames, an assumption); ``output(t)`` returns the newest frame with
  ``t_k + latency <= t``.
* **Failsafe** (Futaba preset failsafe). When a frame is sampled more than
  ``failsafe_time`` (1 s) after the last accepted *throttle* command, the throttle
  output is 0 (motor off) and ``failsafe_active`` is True; the servo keeps its last
  value (servo commands that do still arrive still move it). So a command source that stops driving the throttle can never leave the
  motor running. Before the first throttle command the link is in failsafe (a
  receiver without a transmitter). It recovers at the first frame after throttle
  commands return. Command sources must therefore repeat their commands (the ROS
  publishers here do so at >= 10 Hz). With ``hold=True`` (used by
  :meth:`FutabaLink.from_commands` for piecewise-constant command tables such as
  commands.csv) the transmitter itself repeats the last command every frame, so the
  failsafe only covers the time before the first throttle command.
* **Bad commands.** NaN/inf are refused (the channel keeps its previous value; counted
  in ``n_rejected``; warning callback); finite values outside the channel range are
  clamped to it (counted in ``n_clamped``; warning callback). The callback gets
  ``(key, message)`` with key ``"rejected_rotor"``, ``"rejected_servo"``,
  ``"clamped_rotor"`` or ``"clamped_servo"`` so that the caller can throttle per key.
  A non-numeric value or a command time that is not finite or goes backwards raises
  :class:`rotochute_sim.errors.CommandError`.
"""

from __future__ import annotations

import logging
import math
from bisect import bisect_right
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from rotochute_sim.errors import CommandError, ParamError
from rotochute_sim.model.params import DEG, RPM, Params, load_params

__all__ = [
    "RadioParams",
    "load_radio_params",
    "FutabaLink",
]

_log = logging.getLogger(__name__)

_EPS_T = 1e-9  # s, tolerance of frame-time comparisons (float round-off of k * period)


@dataclass(frozen=True)
class RadioParams:
    """Futaba link parameters in SI units (s, rad/s, rad); see params/radio.yaml for meaning and source."""

    frame_period: float  # s
    frame_phase: float  # s
    quantization_steps: int  # -
    latency: float  # s
    failsafe_time: float  # s
    rotor_speed_min: float  # rad/s
    rotor_speed_max: float  # rad/s
    servo_min: float  # rad
    servo_max: float  # rad
    servo_initial: float  # rad
    source: str = "params/radio.yaml"

    def __post_init__(self) -> None:
        def bad(key: str, why: str) -> ParamError:
            return ParamError(f"{self.source}: key '{key}': {why}")

        for key in (
            "frame_period",
            "frame_phase",
            "latency",
            "failsafe_time",
            "rotor_speed_min",
            "rotor_speed_max",
            "servo_min",
            "servo_max",
            "servo_initial",
        ):
            if not math.isfinite(getattr(self, key)):
                raise bad(key, f"must be finite, got {getattr(self, key)}")
        if self.frame_period <= 0:
            raise bad("frame_period", f"must be > 0 s, got {self.frame_period}")
        if self.latency < 0:
            raise bad("latency", f"must be >= 0 s, got {self.latency}")
        if self.failsafe_time <= 0:
            raise bad("failsafe_time", f"must be > 0 s, got {self.failsafe_time}")
        if int(self.quantization_steps) != self.quantization_steps or self.quantization_steps < 1:
            raise bad("quantization_steps", f"must be a positive integer, got {self.quantization_steps}")
        if not 0.0 <= self.rotor_speed_min < self.rotor_speed_max:
            raise bad("rotor_speed_max", "need 0 <= rotor_speed_min < rotor_speed_max")
        if not self.servo_min < self.servo_max:
            raise bad("servo_max", "need servo_min < servo_max")
        if not self.servo_min <= self.servo_initial <= self.servo_max:
            raise bad("servo_initial", "must lie within [servo_min, servo_max]")


def load_radio_params(P: Params | None = None, **overrides: float) -> RadioParams:
    """Link parameters in SI (s, rad/s, rad) from the ``radio`` section (params/radio.yaml), with SI overrides."""
    P = P if P is not None else load_params()
    vals = dict(P["radio"])
    source = P.entry("radio.frame_period").file
    names = [f for f in RadioParams.__dataclass_fields__ if f != "source"]
    unknown = sorted(set(overrides) - set(names))
    if unknown:
        raise ParamError(f"load_radio_params: unknown override(s) {', '.join(unknown)} (known: {', '.join(names)})")
    vals.update(overrides)
    missing = [n for n in names if n not in vals]
    if missing:
        raise ParamError(f"{source}: missing key(s) {', '.join(missing)}")
    kw = {n: float(vals[n]) for n in names}
    kw["quantization_steps"] = int(round(kw["quantization_steps"]))
    return RadioParams(**kw, source=source)


class FutabaLink:
    """Transmitter frames + quantization + latency + failsafe between commands and the receiver outputs."""

    def __init__(
        self,
        params: RadioParams | None = None,
        *,
        servo_initial: float | None = None,
        on_warning: Callable[[str, str], None] | None = None,
        hold: bool = False,
    ) -> None:
        """Link with ``params`` (default params/radio.yaml); ``servo_initial`` (rad) = servo before any command."""
        self.params = params if params is not None else load_radio_params()
        p = self.params
        s0 = p.servo_initial if servo_initial is None else float(servo_initial)
        if not (math.isfinite(s0) and p.servo_min <= s0 <= p.servo_max):
            raise CommandError(
                f"FutabaLink: servo_initial {s0!r} rad is outside "
                f"[{p.servo_min:.4f}, {p.servo_max:.4f}] rad or not finite"
            )
        self.servo_initial = s0
        self.hold = bool(hold)
        self._warn = on_warning if on_warning is not None else (lambda key, msg: _log.warning(msg))
        self._rotor_t: list[float] = []
        self._rotor_v: list[float] = []
        self._servo_t: list[float] = []
        self._servo_v: list[float] = []
        self._last_t = -math.inf
        self.n_rejected = 0  # NaN/inf commands refused
        self.n_clamped = 0  # out-of-range commands clamped

    # -- helpers -----------------------------------------------------------------
    @property
    def rotor_step(self) -> float:
        """Throttle quantization step, rad/s."""
        p = self.params
        return (p.rotor_speed_max - p.rotor_speed_min) / p.quantization_steps

    @property
    def servo_step(self) -> float:
        """Servo quantization step, rad."""
        p = self.params
        return (p.servo_max - p.servo_min) / p.quantization_steps

    @property
    def has_command(self) -> bool:
        """True once a throttle command has been accepted."""
        return bool(self._rotor_t)

    def _quantize(self, x: float, lo: float, hi: float) -> float:
        step = (hi - lo) / self.params.quantization_steps
        q = lo + math.floor((x - lo) / step + 0.5) * step
        return min(max(q, lo), hi)

    def _accept(self, name: str, value: Any, lo: float, hi: float, unit: str, t: float) -> float | None:
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise CommandError(f"FutabaLink: {name} command {value!r} at t={t:.6f} s is not a number") from None
        if not math.isfinite(v):
            self.n_rejected += 1
            self._warn(
                f"rejected_{name}",
                f"FutabaLink: {name} command {v} {unit} at t={t:.6f} s refused "
                f"(not finite); keeping the previous value",
            )
            return None
        if v < lo or v > hi:
            self.n_clamped += 1
            c = min(max(v, lo), hi)
            # also in the units commands are written in (commands.csv: rpm, deg)
            k, u = {"rad/s": (1.0 / RPM, "rpm"), "rad": (1.0 / DEG, "deg")}.get(unit, (1.0, unit))
            self._warn(
                f"clamped_{name}",
                f"FutabaLink: {name} command {v:.6g} {unit} ({v * k:.6g} {u}) at t={t:.6f} s outside "
                f"[{lo:.6g}, {hi:.6g}] {unit} ([{lo * k:.6g}, {hi * k:.6g}] {u}); clamped to {c:.6g} ({c * k:.6g} {u})",
            )
            v = c
        return v

    # -- API ---------------------------------------------------------------------
    def command(self, t: float, rotor: float | None = None, servo: float | None = None) -> None:
        """Record commands sent at time t (s): rotor speed (rad/s) and/or internal-mass angle psi_IM (rad)."""
        try:
            t = float(t)
        except (TypeError, ValueError):
            raise CommandError(f"FutabaLink: command time {t!r} is not a number") from None
        if not math.isfinite(t):
            raise CommandError(f"FutabaLink: command time {t} s is not finite")
        if t < self._last_t:
            raise CommandError(
                f"FutabaLink: command time {t:.6f} s is before the previous command "
                f"time {self._last_t:.6f} s (times must not go backwards)"
            )
        self._last_t = t
        p = self.params
        if rotor is not None:
            v = self._accept("rotor", rotor, p.rotor_speed_min, p.rotor_speed_max, "rad/s", t)
            if v is not None:
                self._rotor_t.append(t)
                self._rotor_v.append(v)
        if servo is not None:
            v = self._accept("servo", servo, p.servo_min, p.servo_max, "rad", t)
            if v is not None:
                self._servo_t.append(t)
                self._servo_v.append(v)

    def frame_time(self, t: float) -> float | None:
        """Sampling time (s) of the frame the receiver outputs at time t (s); None before the first frame arrives."""
        p = self.params
        k = math.floor((t - p.latency - p.frame_phase) / p.frame_period + _EPS_T)
        if k < 0:
            return None
        return p.frame_phase + k * p.frame_period

    def output(self, t: float) -> tuple[float, float, bool]:
        """Receiver output at time t (s): (rotor speed command rad/s, servo angle rad, failsafe_active)."""
        t = float(t)
        if not math.isfinite(t):
            raise CommandError(f"FutabaLink: output time {t} s is not finite")
        p = self.params
        tk = self.frame_time(t)
        if tk is None:
            return 0.0, self._quantize(self.servo_initial, p.servo_min, p.servo_max), True
        i = bisect_right(self._rotor_t, tk + _EPS_T) - 1
        failsafe = i < 0 or (not self.hold and tk - self._rotor_t[i] > p.failsafe_time + _EPS_T)
        rotor = 0.0 if failsafe else self._quantize(self._rotor_v[i], p.rotor_speed_min, p.rotor_speed_max)
        j = bisect_right(self._servo_t, tk + _EPS_T) - 1
        servo = self._servo_v[j] if j >= 0 else self.servo_initial
        return rotor, self._quantize(servo, p.servo_min, p.servo_max), failsafe

    def outputs(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Receiver outputs at each of ``times`` (s): arrays of rotor rad/s, servo rad, failsafe bool."""
        times = np.asarray(times, dtype=float).ravel()
        out = [self.output(t) for t in times]
        if not out:
            return np.zeros(0), np.zeros(0), np.zeros(0, dtype=bool)
        r, s, f = zip(*out)
        return np.asarray(r), np.asarray(s), np.asarray(f, dtype=bool)

    def forget_before(self, t: float) -> None:
        """Drop command history no longer needed for outputs at times >= t (s); bounds memory in long runs."""
        p = self.params
        horizon = t - p.latency - p.frame_period - p.failsafe_time - 1.0
        for ts, vs in ((self._rotor_t, self._rotor_v), (self._servo_t, self._servo_v)):
            i = bisect_right(ts, horizon) - 1  # keep the last command before the horizon
            if i > 0:
                del ts[:i]
                del vs[:i]

    @classmethod
    def from_commands(
        cls,
        cmd_time: np.ndarray,
        rotor_cmd: np.ndarray,
        servo_cmd: np.ndarray,
        params: RadioParams | None = None,
        hold: bool = True,
        **kw: Any,
    ) -> FutabaLink:
        """A link fed with piecewise-constant commands: times (s), rotor (rad/s), servo (rad); NaN = channel not sent in that row."""
        link = cls(params, hold=hold, **kw)
        t = np.asarray(cmd_time, dtype=float)
        r = np.asarray(rotor_cmd, dtype=float)
        s = np.asarray(servo_cmd, dtype=float)
        if not (t.shape == r.shape == s.shape and t.ndim == 1):
            raise CommandError(
                f"FutabaLink.from_commands: cmd_time, rotor_cmd, servo_cmd need one shape (N,), "
                f"got {t.shape}, {r.shape}, {s.shape}"
            )
        for ti, ri, si in zip(t, r, s):
            link.command(ti, rotor=None if np.isnan(ri) else ri, servo=None if np.isnan(si) else si)
        return link
