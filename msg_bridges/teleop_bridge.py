"""Teleop bridge: drive the rotochute from ``/cmd_vel`` (keyboard) and ``/joy`` (transmitter).

Publishes ``/rotochute/rotor_cmd`` (std_msgs/Float64, rad/s) and
``/rotochute/servo_cmd`` (std_msgs/Float64, psi_IM in rad, (-pi, pi]) at
``publish_rate`` (50 Hz) from the first input message on, so that the Futaba link's
1 s failsafe never trips while the bridge runs. Numbers: ``teleop_*`` keys of
params/radio.yaml (ROS parameters of the same name without the prefix, in the
file's unit, e.g. ``hop_speed_rpm``, override them).

Keyboard (teleop_twist_keyboard, geometry_msgs/Twist or TwistStamped on /cmd_vel)
------------------------------------------------------------------
=============  ===================  ===========================================================
key            Twist                rotochute
=============  ===================  ===========================================================
i (u, o)       linear.x > 0         one hop: rotor at hop_speed (2800 rpm) x min(linear.x / 0.5, 1)
                                    for hop_pulse (1 s), then motor off; pressing again restarts it
, (m, .)       linear.x < 0         abort: pulse cancelled, motor off
t / b          linear.z > 0 / < 0   held throttle: rotor = hop_speed x min(linear.z / 0.5, 1)
                                    while the last message has linear.z > 0 (b, or any key
                                    without linear.z, releases it)
j / l          angular.z > 0 / < 0  turn the internal mass left / right: psi_IM -/+ 15 deg x
                                    min(|angular.z| / 1.0, 1) per key press (left = toward -J_B,
                                    counter-clockwise seen from above)
k              all zero             stop: pulse cancelled, held throttle 0 (psi_IM kept)
q/z, w/x, e/c  scale speeds         scale the above (values beyond full scale clamp, warned)
=============  ===================  ===========================================================
linear.y and angular.x/y are not used. /cmd_vel is taken as Twist or TwistStamped (what
teleop_twist_keyboard/joy publish with ``stamped:=true``): ROS parameter ``cmd_vel_type``
``auto`` (default: the type /cmd_vel's publishers use, checked every second), ``Twist`` or
``TwistStamped``.

Node ``rotochute_teleop_bridge`` in namespace ``/rotochute``: rotor_cmd and servo_cmd are
relative (``--ros-args -r __ns:=/r1`` drives vehicle r1), /cmd_vel and /joy global.

Joystick as a Futaba transmitter (sensor_msgs/Joy on /joy, mode 2; ROS joy signs: stick
up = +1, stick left = +1)
---------------------------------------------------------------------------------------
* throttle stick (axis 2): rotor = joy_rotor_speed_max (4000 rpm) x (axis + 1) / 2, full
  down = motor off; with ``joy_throttle_centred = 1`` (spring-centred gamepad stick) x
  max(axis, 0) instead.
* aileron / elevator stick (axes 0 / 1): when deflected beyond 0.5, the internal mass
  points where the stick points: psi_IM = atan2(-aileron, elevator) (stick forward ->
  psi_IM 0 = along I_B, stick right -> +90 deg = along J_B); centred: psi_IM holds.
* hop button (button 0): a press starts one hop pulse (hop_speed for hop_pulse).
* /joy silent for joy_timeout (0.5 s): joystick throttle goes to 0 (warned).
* enable (deadman) button ``joy_enable_button`` (button 4, as teleop_twist_joy's
  ``enable_button``): /joy acts only while it is held; released, the joystick throttle
  goes to 0 at once and sticks and the hop button are ignored. ``joy_require_enable 0``
  turns the requirement off.
A gamepad (e.g. joy_node with an Xbox pad) is used with ``joy_throttle_axis 1,
joy_aileron_axis 3, joy_elevator_axis 4, joy_throttle_centred 1``.

The rotor command is the largest of: the running hop pulse, the held keyboard throttle,
the joystick throttle. Non-finite inputs are refused (logged, throttled, counted); an
axis or button index the Joy message lacks is an error logged once.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from rotochute_sim.errors import UserError
from rotochute_sim.model.params import Params, load_params

__all__ = ["TeleopSettings", "TeleopMapper", "TeleopBridge", "configure_parser", "run", "main"]

# ROS parameter name -> (params/radio.yaml key, unit of the ROS parameter = unit of the yaml entry)
ROS_PARAMS: dict[str, tuple[str, str]] = {
    "hop_speed_rpm": ("teleop_hop_speed", "rpm"),
    "hop_pulse_s": ("teleop_hop_pulse", "s"),
    "cmd_vel_full_scale_m_s": ("teleop_cmd_vel_full_scale", "m/s"),
    "turn_full_scale_rad_s": ("teleop_turn_full_scale", "rad/s"),
    "psi_step_deg": ("teleop_psi_step", "deg"),
    "publish_rate_hz": ("teleop_publish_rate", "Hz"),
    "joy_throttle_axis": ("teleop_joy_throttle_axis", "-"),
    "joy_aileron_axis": ("teleop_joy_aileron_axis", "-"),
    "joy_elevator_axis": ("teleop_joy_elevator_axis", "-"),
    "joy_hop_button": ("teleop_joy_hop_button", "-"),
    "joy_rotor_speed_max_rpm": ("teleop_joy_rotor_speed_max", "rpm"),
    "joy_throttle_centred": ("teleop_joy_throttle_centred", "-"),
    "joy_direction_deadband": ("teleop_joy_direction_deadband", "-"),
    "joy_timeout_s": ("teleop_joy_timeout", "s"),
    "joy_enable_button": ("teleop_joy_enable_button", "-"),
    "joy_require_enable": ("teleop_joy_require_enable", "-"),
}
CMD_VEL_TYPES = {"Twist": "geometry_msgs/msg/Twist", "TwistStamped": "geometry_msgs/msg/TwistStamped"}


@dataclass
class TeleopSettings:
    """Mapping constants in SI (rad/s, s, m/s, rad, Hz) and joystick indices."""

    hop_speed: float  # rad/s
    hop_pulse: float  # s
    cmd_vel_full_scale: float  # m/s
    turn_full_scale: float  # rad/s
    psi_step: float  # rad
    publish_rate: float  # Hz
    joy_throttle_axis: int
    joy_aileron_axis: int
    joy_elevator_axis: int
    joy_hop_button: int
    joy_rotor_speed_max: float  # rad/s
    joy_throttle_centred: bool
    joy_direction_deadband: float  # - (stick deflection)
    joy_timeout: float  # s
    joy_enable_button: int
    joy_require_enable: bool
    psi_initial: float  # rad (radio servo_initial)

    @classmethod
    def from_params(cls, P: Params | None = None) -> TeleopSettings:
        """Settings from the ``teleop_*`` and ``servo_initial`` keys of params/radio.yaml."""
        P = P if P is not None else load_params()
        r = P["radio"]
        kw = {f: r[f"teleop_{f}"] for f in cls.__dataclass_fields__ if f != "psi_initial"}
        for f in ("joy_throttle_axis", "joy_aileron_axis", "joy_elevator_axis", "joy_hop_button", "joy_enable_button"):
            kw[f] = int(round(kw[f]))
        kw["joy_throttle_centred"] = bool(round(kw["joy_throttle_centred"]))
        kw["joy_require_enable"] = bool(round(kw["joy_require_enable"]))
        s = cls(**kw, psi_initial=r["servo_initial"])
        s.validate(P.entry("radio.teleop_hop_speed").file)
        return s

    def validate(self, where: str) -> None:
        """ParamError naming the key if a setting is impossible."""
        from rotochute_sim.errors import ParamError

        for name in (
            "hop_speed",
            "hop_pulse",
            "cmd_vel_full_scale",
            "turn_full_scale",
            "publish_rate",
            "joy_rotor_speed_max",
            "joy_timeout",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ParamError(f"{where}: 'teleop_{name}' must be > 0, got {v}")
        for name in (
            "joy_throttle_axis",
            "joy_aileron_axis",
            "joy_elevator_axis",
            "joy_hop_button",
            "joy_enable_button",
        ):
            if getattr(self, name) < 0:
                raise ParamError(f"{where}: 'teleop_{name}' must be an index >= 0, got {getattr(self, name)}")
        if not 0.0 <= self.joy_direction_deadband < 1.0:
            raise ParamError(
                f"{where}: 'teleop_joy_direction_deadband' must be in [0, 1), got {self.joy_direction_deadband}"
            )


def _wrap(a: float) -> float:
    """Angle in rad wrapped into (-pi, pi]."""
    w = math.remainder(a, 2.0 * math.pi)
    return math.pi if w == -math.pi else w


class TeleopMapper:
    """The bridge's state machine without ROS: inputs at times t (s) -> (rotor rad/s, psi_IM rad)."""

    def __init__(self, settings: TeleopSettings, warn: Callable[[str, str], None] | None = None) -> None:
        """Start with motor off and psi_IM at ``settings.psi_initial``; ``warn(key, message)`` gets every warning."""
        self.s = settings
        self._warn = warn or (lambda key, msg: None)
        self.psi = _wrap(settings.psi_initial)
        self.hold_throttle = 0.0  # rad/s, keyboard t/b
        self.joy_throttle = 0.0  # rad/s
        self.pulse_until = -math.inf  # s
        self.pulse_speed = 0.0  # rad/s
        self.active = False  # True after the first input message
        self.n_rejected = 0
        self._last_joy_t: float | None = None
        self._last_button = 0
        self._joy_timed_out = False
        self.enabled = False  # enable (deadman) button held in the last /joy message

    def _frac(self, x: float, full: float, what: str) -> float:
        f = x / full
        if f > 1.0:
            self._warn(f"clamp_{what}", f"teleop: {what} {x:.3g} beyond full scale {full:.3g}; clamped to full scale")
            f = 1.0
        return max(f, 0.0)

    def _hop(self, t: float, speed: float) -> None:
        self.pulse_speed = speed
        self.pulse_until = t + self.s.hop_pulse

    def on_cmd_vel(self, t: float, lx: float, lz: float, az: float) -> bool:
        """Apply a /cmd_vel Twist (linear.x m/s, linear.z m/s, angular.z rad/s) received at t (s); False if refused."""
        if not all(math.isfinite(v) for v in (lx, lz, az)):
            self.n_rejected += 1
            self._warn(
                "nonfinite_cmd_vel",
                f"teleop: /cmd_vel with non-finite values (linear.x={lx}, linear.z={lz}, angular.z={az}) refused",
            )
            return False
        self.active = True
        if lx == 0.0 and lz == 0.0 and az == 0.0:  # k: stop
            self.pulse_until, self.hold_throttle = -math.inf, 0.0
            return True
        if lx > 0.0:
            self._hop(t, self.s.hop_speed * self._frac(lx, self.s.cmd_vel_full_scale, "linear.x"))
        elif lx < 0.0:
            self.pulse_until = -math.inf
        self.hold_throttle = self.s.hop_speed * self._frac(lz, self.s.cmd_vel_full_scale, "linear.z") if lz > 0 else 0.0
        if az != 0.0:
            step = self.s.psi_step * min(abs(az) / self.s.turn_full_scale, 1.0)
            if abs(az) > self.s.turn_full_scale:
                self._warn(
                    "clamp_angular.z",
                    f"teleop: angular.z {az:.3g} beyond full scale {self.s.turn_full_scale:.3g}; one full step",
                )
            self.psi = _wrap(self.psi - math.copysign(step, az))  # left (az > 0) = counter-clockwise from above
        return True

    def on_joy(self, t: float, axes: list[float], buttons: list[int]) -> bool:
        """Apply a /joy message (axes -1..1, buttons 0/1) received at t (s); False if refused."""
        s = self.s
        need_axes = max(s.joy_throttle_axis, s.joy_aileron_axis, s.joy_elevator_axis)
        need_button = max(s.joy_hop_button, s.joy_enable_button if s.joy_require_enable else 0)
        if len(axes) <= need_axes or len(buttons) <= need_button:
            self.n_rejected += 1
            self._warn(
                "joy_layout",
                f"teleop: /joy has {len(axes)} axes and {len(buttons)} buttons; the mapping "
                f"needs axis {need_axes} and button {need_button} (set joy_*_axis / "
                f"joy_hop_button / joy_enable_button); message refused",
            )
            return False
        if s.joy_require_enable and not int(buttons[s.joy_enable_button]):
            if self.enabled:  # released: the stick lets go of the vehicle at once
                self._warn("joy_disabled", "teleop: enable button released; joystick throttle 0")
            self.enabled = False
            self.joy_throttle = 0.0
            self._last_joy_t = None
            self._last_button = int(buttons[s.joy_hop_button])  # a hop press while disabled never fires later
            return True
        self.enabled = True
        thr, ail, ele = (float(axes[i]) for i in (s.joy_throttle_axis, s.joy_aileron_axis, s.joy_elevator_axis))
        if not all(math.isfinite(v) for v in (thr, ail, ele)):
            self.n_rejected += 1
            self._warn("nonfinite_joy", f"teleop: /joy with non-finite axes {list(axes)} refused")
            return False
        if any(abs(v) > 1.0 + 1e-6 for v in (thr, ail, ele)):
            self._warn("clamp_joy", f"teleop: /joy axes beyond [-1, 1] ({thr:.3g}, {ail:.3g}, {ele:.3g}); clamped")
            thr, ail, ele = (min(max(v, -1.0), 1.0) for v in (thr, ail, ele))
        self.active = True
        self._last_joy_t = t
        self._joy_timed_out = False
        frac = max(thr, 0.0) if s.joy_throttle_centred else (thr + 1.0) / 2.0
        self.joy_throttle = s.joy_rotor_speed_max * frac
        if math.hypot(ail, ele) > s.joy_direction_deadband:
            self.psi = _wrap(math.atan2(-ail, ele))
        b = int(buttons[s.joy_hop_button])
        if b and not self._last_button:
            self._hop(t, s.hop_speed)
        self._last_button = b
        return True

    def output(self, t: float) -> tuple[float, float]:
        """(rotor speed command rad/s, internal-mass angle psi_IM rad) to publish at time t (s)."""
        if self._last_joy_t is not None and not self._joy_timed_out and t - self._last_joy_t > self.s.joy_timeout:
            self._joy_timed_out = True
            self.joy_throttle = 0.0
            self._warn("joy_timeout", f"teleop: no /joy for {t - self._last_joy_t:.2f} s; joystick throttle to 0")
        pulse = self.pulse_speed if t < self.pulse_until else 0.0
        return max(pulse, self.hold_throttle, self.joy_throttle), self.psi


class TeleopBridge:
    """ROS node wrapper of :class:`TeleopMapper`: subscribes /cmd_vel and /joy, publishes the two commands."""

    def __init__(
        self,
        context: Any = None,
        node_name: str = "rotochute_teleop_bridge",
        parameter_overrides: list | None = None,
        namespace: str | None = None,
        P: Params | None = None,
    ) -> None:
        """Create the node on ``context``; ROS parameters (see module doc) override params/radio.yaml."""
        from rcl_interfaces.msg import ParameterDescriptor
        from rclpy.node import Node
        from sensor_msgs.msg import Joy
        from std_msgs.msg import Float64

        from msg_bridges import topics as T
        from rotochute_sim.model.params import UNITS
        from rotochute_sim.nodes.ros_env import NAMESPACE

        self.node = Node(
            node_name,
            context=context,
            namespace=NAMESPACE if namespace is None else namespace,
            parameter_overrides=parameter_overrides or [],
        )
        P = P if P is not None else load_params()
        settings = TeleopSettings.from_params(P)
        self._where = f"teleop bridge ROS parameters / {P.entry('radio.teleop_hop_speed').file}"
        for ros_name, (key, unit) in ROS_PARAMS.items():
            cur = getattr(settings, key[len("teleop_") :])
            default = float(cur) / UNITS[unit] if not isinstance(cur, (bool, int)) else int(cur)
            desc = ParameterDescriptor(
                description=f"{key} of params/radio.yaml, in {unit} (changes live)", dynamic_typing=True
            )
            self._apply_param(settings, ros_name, self.node.declare_parameter(ros_name, default, desc).value)
        settings.validate(self._where)
        self._last_warn: dict[str, float] = {}
        self.mapper = TeleopMapper(settings, warn=self._warn)
        self._Float64 = Float64
        self.pub_rotor = self.node.create_publisher(Float64, T.relative(T.ROTOR_CMD), 10)
        self.pub_servo = self.node.create_publisher(Float64, T.relative(T.SERVO_CMD), 10)
        self.cmd_vel_type = str(
            self.node.declare_parameter(
                "cmd_vel_type",
                "auto",
                ParameterDescriptor(description="/cmd_vel message: auto (from its publishers), Twist or TwistStamped"),
            ).value
        )
        if self.cmd_vel_type not in ("auto", *CMD_VEL_TYPES):
            raise UserError(
                f"teleop bridge: ROS parameter 'cmd_vel_type' must be auto, Twist or TwistStamped, got {self.cmd_vel_type!r}"
            )
        self._sub_twist = None
        self._twist_kind = ""
        self._subscribe_cmd_vel("Twist" if self.cmd_vel_type == "auto" else self.cmd_vel_type)
        self.node.create_subscription(Joy, T.JOY, self._on_joy, 10)
        self.timer = self.node.create_timer(1.0 / settings.publish_rate, self._tick)
        if self.cmd_vel_type == "auto":
            self.type_timer = self.node.create_timer(1.0, self._follow_cmd_vel_type)
        self.node.add_on_set_parameters_callback(self._on_set_parameters)

    @staticmethod
    def _apply_param(settings: TeleopSettings, ros_name: str, val: Any) -> None:
        """Set one ROS parameter (its yaml unit) on ``settings`` in SI; UserError naming it if not a number."""
        from rotochute_sim.model.params import UNITS

        key, unit = ROS_PARAMS[ros_name]
        field = key[len("teleop_") :]
        cur = getattr(settings, field)
        try:
            si = float(val) * UNITS[unit]
        except (TypeError, ValueError):
            raise UserError(f"teleop bridge: ROS parameter '{ros_name}' must be a number, got {val!r}") from None
        if isinstance(cur, bool):
            si = bool(round(si))
        elif isinstance(cur, int):
            si = int(round(si))
        setattr(settings, field, si)

    def _on_set_parameters(self, params: list) -> Any:
        """Apply mapping changes live (validated as at start); refuse an impossible one with the reason."""
        import copy

        from rcl_interfaces.msg import SetParametersResult

        from rotochute_sim.errors import ParamError

        new = copy.copy(self.mapper.s)
        for p in params:
            if p.name == "cmd_vel_type":
                return SetParametersResult(
                    successful=False, reason="cmd_vel_type is fixed at start (restart the bridge)"
                )
            if p.name in ROS_PARAMS:
                try:
                    self._apply_param(new, p.name, p.value)
                except UserError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
        try:
            new.validate(self._where)
        except ParamError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        if new.publish_rate != self.mapper.s.publish_rate:
            self.node.destroy_timer(self.timer)
            self.timer = self.node.create_timer(1.0 / new.publish_rate, self._tick)
        self.mapper.s = new
        return SetParametersResult(successful=True)

    def _subscribe_cmd_vel(self, kind: str) -> None:
        from geometry_msgs.msg import Twist, TwistStamped

        from msg_bridges import topics as T

        if self._sub_twist is not None:
            self.node.destroy_subscription(self._sub_twist)
        cls = TwistStamped if kind == "TwistStamped" else Twist
        self._sub_twist = self.node.create_subscription(cls, T.CMD_VEL, self._on_twist, 10)
        self._twist_kind = kind

    def _follow_cmd_vel_type(self) -> None:
        """cmd_vel_type auto: subscribe with the type /cmd_vel's publishers use (Twist or TwistStamped)."""
        from msg_bridges import topics as T

        types = {i.topic_type for i in self.node.get_publishers_info_by_topic(T.CMD_VEL)}
        for kind, full in CMD_VEL_TYPES.items():
            if kind != self._twist_kind and full in types and CMD_VEL_TYPES[self._twist_kind] not in types:
                self.node.get_logger().info(f"teleop bridge: /cmd_vel is published as {full}; following it")
                self._subscribe_cmd_vel(kind)
                return

    def _now(self) -> float:
        return self.node.get_clock().now().nanoseconds * 1e-9

    def _warn(self, key: str, msg: str) -> None:
        now = self._now()
        if now - self._last_warn.get(key, -math.inf) >= 2.0:  # throttle: one per key per 2 s
            self._last_warn[key] = now
            self.node.get_logger().warning(msg)

    def _on_twist(self, msg: Any) -> None:
        tw = getattr(msg, "twist", msg)  # TwistStamped or Twist
        self.mapper.on_cmd_vel(self._now(), tw.linear.x, tw.linear.z, tw.angular.z)

    def _on_joy(self, msg: Any) -> None:
        self.mapper.on_joy(self._now(), list(msg.axes), list(msg.buttons))

    def _tick(self) -> None:
        if not self.mapper.active:
            return
        rotor, psi = self.mapper.output(self._now())
        self.pub_rotor.publish(self._Float64(data=float(rotor)))
        self.pub_servo.publish(self._Float64(data=float(psi)))

    def destroy(self) -> None:
        """Destroy the node."""
        self.node.destroy_node()


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Options of `rotochute teleop-bridge`."""
    parser.add_argument("--use-sim-time", action="store_true", help="time pulses on /clock (simulation time)")
    parser.add_argument("--hop-speed-rpm", type=float, default=None, help="rotor speed of a hop pulse, rpm")
    parser.add_argument("--hop-pulse-s", type=float, default=None, help="duration of a hop pulse, s")


def run(args: argparse.Namespace, ros_args: list[str] | None = None) -> int:
    """Run the bridge until SIGINT/SIGTERM."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from rotochute_sim.nodes.ros_env import ros_session

    overrides = []
    if args.use_sim_time:
        overrides.append(Parameter("use_sim_time", Parameter.Type.BOOL, True))
    if args.hop_speed_rpm is not None:
        overrides.append(Parameter("hop_speed_rpm", Parameter.Type.DOUBLE, float(args.hop_speed_rpm)))
    if args.hop_pulse_s is not None:
        overrides.append(Parameter("hop_pulse_s", Parameter.Type.DOUBLE, float(args.hop_pulse_s)))
    ros_args = ros_args if ros_args is not None else getattr(args, "ros_argv", None)
    with ros_session(args=ros_args) as (ctx, stop):
        bridge = TeleopBridge(ctx, parameter_overrides=overrides)
        try:
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(bridge.node)
            bridge.node.get_logger().info(
                f"teleop bridge: /cmd_vel and /joy -> {bridge.pub_rotor.topic_name}, {bridge.pub_servo.topic_name}"
            )
            while not stop:
                ex.spin_once(timeout_sec=0.05)
            bridge.pub_rotor.publish(bridge._Float64(data=0.0))  # leaving: motor off
            ex.spin_once(timeout_sec=0.01)
            return 0
        finally:
            bridge.destroy()


def main(argv: list[str] | None = None) -> int:
    """Console entry point ``teleop_bridge [options] [--ros-args ...]``."""
    from rotochute_sim.nodes.ros_env import console_main

    return console_main("teleop_bridge", __doc__, configure_parser, run, argv)


if __name__ == "__main__":
    sys.exit(main())
