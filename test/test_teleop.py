"""Teleop bridge: the key/stick mapping (pure, explicit times) and the node driven in-process."""

import math

import pytest

from msg_bridges.teleop_bridge import TeleopMapper, TeleopSettings

RPM = 2 * math.pi / 60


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
    assert not mapper.on_joy(0.0, [0.0, 0.0, float("inf")], [0])
    assert mapper.n_rejected == 2 and mapper.warnings == ["nonfinite_cmd_vel", "nonfinite_joy"]
    assert not mapper.on_joy(0.0, [0.0, 0.0], [0])  # too few axes: layout error
    assert "joy_layout" in mapper.warnings


def test_joystick_throttle_direction_button_timeout(mapper):
    mapper.on_joy(0.0, [0.0, 0.0, -1.0, 0.0], [0])  # throttle full down
    assert mapper.output(0.0)[0] == 0.0
    mapper.on_joy(0.1, [0.0, 0.0, 0.0, 0.0], [0])  # centre = half of 4000 rpm
    assert mapper.output(0.1)[0] == pytest.approx(2000 * RPM)
    mapper.on_joy(0.2, [0.0, 1.0, 1.0, 0.0], [0])  # full throttle, stick forward
    assert mapper.output(0.2) == (pytest.approx(4000 * RPM), pytest.approx(0.0))
    mapper.on_joy(0.3, [-1.0, 0.0, -1.0, 0.0], [0])  # stick right (aileron -1): +90 deg
    assert mapper.psi == pytest.approx(math.pi / 2)
    mapper.on_joy(0.4, [0.1, -0.1, -1.0, 0.0], [0])  # inside deadband: holds
    assert mapper.psi == pytest.approx(math.pi / 2)
    mapper.on_joy(0.5, [0.0, -1.0, -1.0, 0.0], [1])  # stick back (180) + hop button
    assert mapper.psi == pytest.approx(math.pi)
    assert mapper.output(0.6)[0] == pytest.approx(2800 * RPM)
    mapper.on_joy(0.7, [0.0, 0.0, -1.0, 0.0], [1])  # held button: no new pulse
    assert mapper.output(1.55)[0] == 0.0
    mapper.on_joy(1.6, [0.0, 0.0, 1.0, 0.0], [0])
    assert mapper.output(1.7)[0] == pytest.approx(4000 * RPM)
    assert mapper.output(2.2)[0] == 0.0  # /joy silent 0.6 s: timeout
    assert "joy_timeout" in mapper.warnings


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
        assert spin_until(ros_executor, lambda: pub_tw.get_subscription_count() > 0 and len(rotor) == 0, 10.0)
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
        joy = Joy(axes=[-1.0, 0.0, -1.0, 0.0], buttons=[0])  # stick right, throttle off -> psi +90 deg
        pub_joy.publish(joy)
        assert spin_until(ros_executor, lambda: servo and servo[-1] == pytest.approx(math.pi / 2), 10.0)
        assert len(servo) == len(rotor) or abs(len(servo) - len(rotor)) <= 1
    finally:
        bridge.destroy()
        probe.destroy_node()
