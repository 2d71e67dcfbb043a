"""Teleop bridge: the key/stick mapping (pure, explicit times) and the node driven in-process."""

import math

import pytest
from conftest import DISCOVERY_S

from msg_bridges.teleop_bridge import TeleopMapper, TeleopSettings

RPM = 2 * math.pi / 60
EN = 4  # the enable (deadman) button of params/radio.yaml


def _b(hop=0, enable=1):
    """Joy buttons: hop button 0, enable button EN held (1) or not."""
    b = [0] * (EN + 1)
    b[0], b[EN] = hop, enable
    return b


@pytest.fixture
def mapper():
    warnings = []
    m = TeleopMapper(TeleopSettings.from_params(), warn=lambda k, msg: warnings.append(k))
    m.warnings = warnings
    return m


def test_keyboard_hop_pulse_and_abort(mapper):
    assert not mapper.active
    assert mapper.output(0.0) == (0.0, pytest.approx(math.pi))  # servo_initial 180 deg
    mapper.on_cmd_vel(1.0, 0.5, 0.0, 0.0)  # i
    assert mapper.output(1.5)[0] == pytest.approx(2800 * RPM)
    assert mapper.output(2.01)[0] == 0.0  # 1 s pulse over
    mapper.on_cmd_vel(3.0, 0.25, 0.0, 0.0)  # half speed key
    assert mapper.output(3.1)[0] == pytest.approx(1400 * RPM)
    mapper.on_cmd_vel(3.2, -0.5, 0.0, 0.0)  # , aborts
    assert mapper.output(3.3)[0] == 0.0
    mapper.on_cmd_vel(4.0, 0.55, 0.0, 0.0)  # beyond full scale: clamp, warned
    assert mapper.output(4.1)[0] == pytest.approx(2800 * RPM)
    assert "clamp_linear.x" in mapper.warnings
    mapper.on_cmd_vel(4.2, 0.0, 0.0, 0.0)  # k stops
    assert mapper.output(4.3)[0] == 0.0


def test_keyboard_held_throttle_and_turns(mapper):
    mapper.on_cmd_vel(0.0, 0.0, 0.5, 0.0)  # t
    assert mapper.output(10.0)[0] == pytest.approx(2800 * RPM)  # held, no pulse limit
    mapper.on_cmd_vel(10.0, 0.0, -0.5, 0.0)  # b
    assert mapper.output(10.1)[0] == 0.0
    mapper.on_cmd_vel(11.0, 0.0, 0.0, 1.0)  # j: left, psi 180 -> 165 deg
    assert mapper.psi == pytest.approx(math.radians(165))
    mapper.on_cmd_vel(11.1, 0.0, 0.0, -1.0)  # l twice: 165 -> 195 = -165 deg
    mapper.on_cmd_vel(11.2, 0.0, 0.0, -1.0)
    assert mapper.psi == pytest.approx(math.radians(-165))
    mapper.on_cmd_vel(11.3, 0.0, 0.0, -0.5)  # half turn speed: half a step
    assert mapper.psi == pytest.approx(math.radians(-157.5))


def test_nonfinite_inputs_refused(mapper):
    assert not mapper.on_cmd_vel(0.0, float("nan"), 0.0, 0.0)
    assert not mapper.active and mapper.n_rejected == 1
    assert not mapper.on_joy(0.0, [0.0, 0.0, float("inf")], _b())
    assert mapper.n_rejected == 2 and mapper.warnings == ["nonfinite_cmd_vel", "nonfinite_joy"]
    assert not mapper.on_joy(0.0, [0.0, 0.0], _b())  # too few axes: layout error
    assert "joy_layout" in mapper.warnings


def test_joystick_throttle_direction_button_timeout(mapper):
    mapper.on_joy(0.0, [0.0, 0.0, -1.0, 0.0], _b())  # throttle full down
    assert mapper.output(0.0)[0] == 0.0
    mapper.on_joy(0.1, [0.0, 0.0, 0.0, 0.0], _b())  # centre = half of 4000 rpm
    assert mapper.output(0.1)[0] == pytest.approx(2000 * RPM)
    mapper.on_joy(0.2, [0.0, 1.0, 1.0, 0.0], _b())  # full throttle, stick forward
    assert mapper.output(0.2) == (pytest.approx(4000 * RPM), pytest.approx(0.0))
    mapper.on_joy(0.3, [-1.0, 0.0, -1.0, 0.0], _b())  # stick right (aileron -1): +90 deg
    assert mapper.psi == pytest.approx(math.pi / 2)
    mapper.on_joy(0.4, [0.1, -0.1, -1.0, 0.0], _b())  # inside deadband: holds
    assert mapper.psi == pytest.approx(math.pi / 2)
    mapper.on_joy(0.5, [0.0, -1.0, -1.0, 0.0], _b(hop=1))  # stick back (180) + hop button
    assert mapper.psi == pytest.approx(math.pi)
    assert mapper.output(0.6)[0] == pytest.approx(2800 * RPM)
    mapper.on_joy(0.7, [0.0, 0.0, -1.0, 0.0], _b(hop=1))  # held button: no new pulse
    assert mapper.output(1.55)[0] == 0.0
    mapper.on_joy(1.6, [0.0, 0.0, 1.0, 0.0], _b())
    assert mapper.output(1.7)[0] == pytest.approx(4000 * RPM)
    assert mapper.output(2.2)[0] == 0.0  # /joy silent 0.6 s: timeout
    assert "joy_timeout" in mapper.warnings


def test_joystick_acts_only_while_the_enable_button_is_held(mapper):
    assert mapper.s.joy_enable_button == EN and mapper.s.joy_require_enable
    mapper.on_joy(0.0, [0.0, 1.0, 1.0, 0.0], _b(hop=1, enable=0))  # full throttle, hop, stick: not enabled
    assert mapper.output(0.1) == (0.0, pytest.approx(math.pi))  # nothing moved, no pulse
    assert not mapper.active
    mapper.on_joy(0.2, [0.0, 1.0, 1.0, 0.0], _b(hop=1, enable=1))  # enabled; hop still held: no new press
    assert mapper.output(0.3) == (pytest.approx(4000 * RPM), pytest.approx(0.0))
    mapper.on_joy(0.4, [0.0, 1.0, 1.0, 0.0], _b(enable=0))  # released: throttle 0 at once
    assert mapper.output(0.4)[0] == 0.0 and "joy_disabled" in mapper.warnings
    assert not mapper.on_joy(0.5, [0.0, 0.0, 0.0], [0])  # fewer buttons than the enable index: refused
    mapper.s.joy_require_enable = False  # requirement off: /joy acts without the button
    mapper.on_joy(0.6, [0.0, 0.0, 1.0, 0.0], [0])
    assert mapper.output(0.6)[0] == pytest.approx(4000 * RPM)


@pytest.mark.timeout(60)
def test_bridge_node_in_process(ros_context, ros_executor, spin_until):
    from geometry_msgs.msg import Twist
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import Joy
    from std_msgs.msg import Float64

    from msg_bridges.teleop_bridge import TeleopBridge

    bridge = TeleopBridge(
        ros_context,
        parameter_overrides=[
            Parameter("hop_pulse_s", Parameter.Type.DOUBLE, 0.4),
            Parameter("hop_speed_rpm", Parameter.Type.INTEGER, 3000),
        ],
    )
    probe = Node("teleop_probe", context=ros_context)
    rotor, servo = [], []
    probe.create_subscription(Float64, "/rotochute/rotor_cmd", lambda m: rotor.append(m.data), 100)
    probe.create_subscription(Float64, "/rotochute/servo_cmd", lambda m: servo.append(m.data), 100)
    pub_tw = probe.create_publisher(Twist, "/cmd_vel", 10)
    pub_joy = probe.create_publisher(Joy, "/joy", 10)
    ros_executor.add_node(bridge.node)
    ros_executor.add_node(probe)
    try:
        assert spin_until(ros_executor, lambda: pub_tw.get_subscription_count() > 0 and len(rotor) == 0, DISCOVERY_S)
        spin_until(ros_executor, lambda: False, 0.2)
        assert rotor == []  # silent until the first input
        tw = Twist()
        tw.linear.x = 0.5
        pub_tw.publish(tw)
        assert spin_until(ros_executor, lambda: any(v > 0 for v in rotor), 10.0)
        assert max(rotor) == pytest.approx(3000 * RPM)
        n0 = len(rotor)
        assert spin_until(
            ros_executor, lambda: len(rotor) > n0 + 5 and rotor[-1] == 0.0, 10.0
        )  # pulse ended, still publishing
        joy = Joy(axes=[-1.0, 0.0, -1.0, 0.0], buttons=_b())  # stick right, throttle off -> psi +90 deg
        pub_joy.publish(joy)
        assert spin_until(ros_executor, lambda: servo and servo[-1] == pytest.approx(math.pi / 2), 10.0)
        assert len(servo) == len(rotor) or abs(len(servo) - len(rotor)) <= 1
    finally:
        bridge.destroy()
        probe.destroy_node()


@pytest.mark.timeout(60)
def test_bridge_follows_twiststamped_on_cmd_vel_and_its_namespace(ros_context, ros_executor, spin_until):
    """An outside node publishes TwistStamped on /cmd_vel (teleop_twist_keyboard stamped:=true); bridge under /r7."""
    import rclpy
    from geometry_msgs.msg import TwistStamped
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from std_msgs.msg import Float64

    from msg_bridges.teleop_bridge import TeleopBridge

    ctx = Context()  # the bridge in a context of its own, started the ROS way: --ros-args -r __ns:=/r7
    rclpy.init(args=["teleop_bridge", "--ros-args", "-r", "__ns:=/r7"], context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    bridge = TeleopBridge(ctx)
    ex.add_node(bridge.node)
    probe = Node("teleop_probe_stamped", context=ros_context)
    rotor = []
    probe.create_subscription(Float64, "/r7/rotor_cmd", lambda m: rotor.append(m.data), 100)
    pub = probe.create_publisher(TwistStamped, "/cmd_vel", 10)
    ros_executor.add_node(probe)

    def spin_both():
        ex.spin_once(timeout_sec=0.01)
        return False

    try:
        assert bridge.pub_rotor.topic_name == "/r7/rotor_cmd"
        assert spin_until(ros_executor, lambda: spin_both() or pub.get_subscription_count() > 0, DISCOVERY_S)
        assert bridge._twist_kind == "TwistStamped"
        msg = TwistStamped()
        msg.twist.linear.x = 0.5  # key i: one hop at full speed
        pub.publish(msg)
        assert spin_until(ros_executor, lambda: spin_both() or any(v > 0 for v in rotor), 10.0)
        assert max(rotor) == pytest.approx(2800 * RPM)
    finally:
        bridge.destroy()
        probe.destroy_node()
        ex.shutdown(timeout_sec=1.0)
        rclpy.shutdown(context=ctx)


@pytest.mark.timeout(60)
def test_bridge_parameters_change_live_or_are_refused_with_the_reason(ros_context, ros_executor, spin_until):
    """`ros2 param set` on the bridge: a new hop speed is used by the next hop; an impossible timeout is refused."""
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    from msg_bridges.teleop_bridge import TeleopBridge

    bridge = TeleopBridge(ros_context)
    from rclpy.node import Node

    probe = Node("teleop_param_probe", context=ros_context)
    cli = probe.create_client(SetParameters, "/rotochute/rotochute_teleop_bridge/set_parameters")
    for n in (bridge.node, probe):
        ros_executor.add_node(n)

    def dbl(name, v):
        return Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=v))

    try:
        assert cli.wait_for_service(timeout_sec=10)
        fut = cli.call_async(
            SetParameters.Request(parameters=[dbl("hop_speed_rpm", 3300.0), dbl("joy_timeout_s", -1.0)])
        )
        assert spin_until(ros_executor, fut.done, 10.0)
        ok, bad = fut.result().results
        assert ok.successful and not bad.successful and "teleop_joy_timeout" in bad.reason
        assert bridge.mapper.s.hop_speed == pytest.approx(3300 * RPM)
        assert bridge.mapper.s.joy_timeout == pytest.approx(0.5)  # the refused value left it as it was
        bridge.mapper.on_cmd_vel(0.0, 0.5, 0.0, 0.0)
        assert bridge.mapper.output(0.1)[0] == pytest.approx(3300 * RPM)
    finally:
        bridge.destroy()
        probe.destroy_node()
