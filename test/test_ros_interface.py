"""What a ROS user sees of the simulator node, checked by an outside node (plain rclpy, not the project's code).

The simulator runs in-process (``SimNode`` stepped by the test or by ``run_paced``); the
probe reads topics, calls the node's parameter services and its ~/reset and ~/pause
services exactly as ``ros2 param`` / ``ros2 service call`` would.
"""

import math
import threading
import time

import numpy as np
import pytest
from conftest import DISCOVERY_S

RPM = 2 * math.pi / 60
NODE = "/rotochute/rotochute_sim"


def _call(ex, client, request, spin_until, timeout=10.0):
    assert client.wait_for_service(timeout_sec=timeout)
    fut = client.call_async(request)
    assert spin_until(ex, fut.done, timeout)
    return fut.result()


def _make_sim(ctx, **kw):
    from rotochute_sim.model.vehicle import build_model
    from rotochute_sim.nodes.sim_node import SimNode

    return SimNode(ctx, build_model(), seed=0, **kw)


@pytest.mark.timeout(90)
def test_viewer_topics_frames_and_shapes(ros_context, ros_executor, spin_until):
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Odometry, Path
    from rclpy.node import Node
    from visualization_msgs.msg import MarkerArray

    sim = _make_sim(ros_context)
    probe = Node("probe_viewer", context=ros_context)
    got = {"odom": [], "pose": [], "vm": [], "path": []}
    probe.create_subscription(Odometry, "/rotochute/odom", got["odom"].append, 100)
    probe.create_subscription(PoseStamped, "/rotochute/pose", got["pose"].append, 100)
    probe.create_subscription(MarkerArray, "/rotochute/vehicle_markers", got["vm"].append, 100)
    probe.create_subscription(Path, "/rotochute/path", got["path"].append, 100)
    for n in (sim.node, probe):
        ros_executor.add_node(n)
    try:
        assert spin_until(ros_executor, lambda: sim.pub_path.get_subscription_count() > 0, DISCOVERY_S)
        for k in range(600):  # 0.6 s
            sim.step_tick()
            if k % 5 == 0:
                ros_executor.spin_once(timeout_sec=0.0)
        spin_until(
            ros_executor,
            lambda: len(got["path"]) >= 6 and len(got["odom"]) >= 60 and len(got["pose"]) >= 60 and len(got["vm"]) >= 6,
            10.0,
        )
        names = dict(probe.get_topic_names_and_types())
    finally:
        sim.destroy()
        probe.destroy_node()
    assert names["/rotochute/odom"] == ["nav_msgs/msg/Odometry"]
    assert names["/rotochute/vehicle_markers"] == ["visualization_msgs/msg/MarkerArray"]
    assert names["/rotochute/path"] == ["nav_msgs/msg/Path"]
    # odometry: world -> base_link, the same pose as /pose at the same stamps, truth covariance 0
    poses = {(p.header.stamp.sec, p.header.stamp.nanosec): p for p in got["pose"]}
    o = [o for o in got["odom"] if (o.header.stamp.sec, o.header.stamp.nanosec) in poses][-1]
    assert (o.header.frame_id, o.child_frame_id) == ("world", "base_link")
    p = poses[(o.header.stamp.sec, o.header.stamp.nanosec)]
    assert o.pose.pose.position == p.pose.position and o.pose.pose.orientation == p.pose.orientation
    assert np.all(np.asarray(o.pose.covariance) == 0.0) and np.all(np.asarray(o.twist.covariance) == 0.0)
    # markers: cage, cushion, rotor disk, internal mass, in world; their distances from the mass centre
    # are those of the body geometry (rotation-invariant: independent of how the pose is composed)
    from rotochute_sim.model.params import load_params

    P = load_params()
    vm = got["vm"][-1]
    assert [m.ns for m in vm.markers] == ["cage", "cushion", "rotor_disk", "internal_mass"]
    assert all(m.header.frame_id == "world" for m in vm.markers)
    cg = np.array(P.get("vehicle.cg_F"))  # Table 1 (internal mass at its reference place, as here)
    pos = np.array([o.pose.pose.position.x, o.pose.pose.position.y, o.pose.pose.position.z])
    last_pose = [p for p in got["pose"] if p.header.stamp == vm.markers[0].header.stamp]
    if last_pose:
        q = last_pose[0].pose.position
        pos = np.array([q.x, q.y, q.z])
    im_F = np.array(P.get("vehicle.P_F")) + P.get("vehicle.internal_mass_d_ref") * np.array([-1.0, 0.0, 0.0])
    for m, point_F in ((vm.markers[0], [0, 0, P.get("hull.cushion_bottom_wl") / 2]), (vm.markers[3], im_F)):
        d = np.linalg.norm([m.pose.position.x - pos[0], m.pose.position.y - pos[1], m.pose.position.z - pos[2]])
        assert d == pytest.approx(np.linalg.norm(np.asarray(point_F) - cg), abs=2e-3)  # cg_F of Table 1 vs model
    assert vm.markers[2].scale.x == pytest.approx(2 * P.get("vehicle.rotor_radius"))
    # the path grows with the flight, in world
    assert got["path"][-1].header.frame_id == "world"
    assert len(got["path"][-1].poses) > len(got["path"][0].poses)


@pytest.mark.timeout(90)
def test_parameters_live_refused_and_described(ros_context, ros_executor, spin_until):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters
    from rclpy.node import Node
    from sensor_msgs.msg import PointCloud2

    sim = _make_sim(ros_context)
    probe = Node("probe_params", context=ros_context)
    clouds = []
    probe.create_subscription(PointCloud2, "/rotochute/markers", clouds.append, 1000)
    set_cli = probe.create_client(SetParameters, f"{NODE}/set_parameters")
    get_cli = probe.create_client(GetParameters, f"{NODE}/get_parameters")
    desc_cli = probe.create_client(DescribeParameters, f"{NODE}/describe_parameters")
    for n in (sim.node, probe):
        ros_executor.add_node(n)

    def dbl(name, v):
        return Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=v))

    def frames_in(ticks):
        n0 = len(clouds)
        for _ in range(ticks):
            sim.step_tick()
            ros_executor.spin_once(timeout_sec=0.0)
        spin_until(ros_executor, lambda: False, 0.3)
        return len(clouds) - n0

    try:
        assert spin_until(ros_executor, lambda: sim.pub_markers.get_subscription_count() > 0, DISCOVERY_S)
        res = _call(
            ros_executor,
            set_cli,
            SetParameters.Request(
                parameters=[
                    dbl("real_time_factor", 2.0),
                    dbl("marker_rate_hz", 300.0),  # does not divide 1000 Hz
                    dbl("physics_rate_hz", 500.0),  # read only
                    dbl("occlusion_rate", 2.0),  # out of its range
                    dbl("marker_rate_hz", 250.0),  # divides: applied live
                ]
            ),
            spin_until,
        ).results
        assert res[0].successful and sim.real_time_factor == 2.0
        assert not res[1].successful and "divide" in res[1].reason
        assert not res[2].successful and "read-only" in res[2].reason.lower().replace("read only", "read-only")
        assert not res[3].successful and res[3].reason
        assert res[4].successful
        got = _call(
            ros_executor, get_cli, GetParameters.Request(names=["marker_rate_hz", "physics_rate_hz"]), spin_until
        )
        assert [v.double_value for v in got.values] == [250.0, 1000.0]
        assert frames_in(200) == pytest.approx(50, abs=2)  # 250 Hz over 0.2 s of simulation
        d = _call(
            ros_executor,
            desc_cli,
            DescribeParameters.Request(names=["physics_rate_hz", "occlusion_rate"]),
            spin_until,
        ).descriptors
        assert d[0].read_only and not d[1].read_only
        assert (d[1].floating_point_range[0].from_value, d[1].floating_point_range[0].to_value) == (0.0, 1.0)
        assert d[0].description
    finally:
        sim.destroy()
        probe.destroy_node()


@pytest.mark.timeout(120)
def test_reset_and_pause_services(ros_context, ros_executor, spin_until):
    from geometry_msgs.msg import PoseStamped
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64
    from std_srvs.srv import SetBool, Trigger

    from rotochute_sim.nodes.ros_env import StopFlag
    from rotochute_sim.nodes.sim_node import run_paced

    sim = _make_sim(ros_context)
    rest = sim.sim.state()
    probe = Node("probe_services", context=ros_context)
    poses, clock = [], []
    probe.create_subscription(PoseStamped, "/rotochute/pose", poses.append, 1000)
    probe.create_subscription(Clock, "/clock", lambda m: clock.append(m.clock.sec + m.clock.nanosec * 1e-9), 1000)
    pub = probe.create_publisher(Float64, "/rotochute/rotor_cmd", 10)
    reset_cli = probe.create_client(Trigger, f"{NODE}/reset")
    pause_cli = probe.create_client(SetBool, f"{NODE}/pause")
    for n in (sim.node, probe):
        ros_executor.add_node(n)

    def run_for(wall_s):
        stop = StopFlag()
        timer = threading.Timer(wall_s, stop.set)
        timer.start()
        run_paced(sim, ros_executor, None, stop)
        timer.join()

    try:
        assert spin_until(ros_executor, lambda: pub.get_subscription_count() > 0, DISCOVERY_S)
        for k in range(1500):  # rotor on for 1.2 s: it lifts off
            if k % 20 == 0 and k < 1200:
                pub.publish(Float64(data=3200 * RPM))
                ros_executor.spin_once(timeout_sec=0.0)
            sim.step_tick()
        assert -sim.sim.x[2] > rest[0][2] * -1 + 0.05  # above its resting height
        t_before = sim.now()
        r = _call(ros_executor, reset_cli, Trigger.Request(), spin_until)
        assert r.success and "reset" in r.message
        assert np.allclose(sim.sim.x, rest[0]) and sim.sim.t == 0.0  # back at rest, springs settled
        assert sim.now() == pytest.approx(t_before)  # published time runs on: no jump back
        z_rest = -rest[0][2]

        def at_rest_now():  # the pose published at once by the reset: stamp t_before, resting height
            return any(
                abs(p.header.stamp.sec + p.header.stamp.nanosec * 1e-9 - t_before) < 1e-6
                and abs(p.pose.position.z - z_rest) < 1e-9
                for p in poses
            )

        assert spin_until(ros_executor, at_rest_now, 10.0)
        # pause: no physics, no /clock; resume: time runs again at the real-time factor
        fut = pause_cli.call_async(SetBool.Request(data=True))
        run_for(0.6)
        assert fut.done() and fut.result().success and sim.paused
        t_paused, n_clock = sim.now(), len(clock)
        run_for(0.6)
        spin_until(ros_executor, lambda: False, 0.1)
        assert sim.now() == t_paused and all(c <= t_paused + 1e-9 for c in clock[n_clock:])
        fut = pause_cli.call_async(SetBool.Request(data=False))
        run_for(1.0)
        assert fut.done() and not sim.paused
        assert sim.now() - t_paused > 0.1  # runs again (~1 s at real time; its rate is the diagnostics test's)
        assert clock[-1] > t_paused and all(b >= a for a, b in zip(clock, clock[1:]))  # monotonic throughout
    finally:
        sim.destroy()
        probe.destroy_node()


@pytest.mark.timeout(90)
def test_diagnostics_report_rate_lateness_and_refused_commands(ros_context, ros_executor, spin_until):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node
    from std_msgs.msg import Float64

    from rotochute_sim.nodes.ros_env import StopFlag
    from rotochute_sim.nodes.sim_node import run_paced

    sim = _make_sim(ros_context)
    probe = Node("probe_diag", context=ros_context)
    diags = []
    probe.create_subscription(DiagnosticArray, "/diagnostics", lambda m: diags.append((time.monotonic(), m)), 100)
    pub = probe.create_publisher(Float64, "/rotochute/rotor_cmd", 10)
    for n in (sim.node, probe):
        ros_executor.add_node(n)
    try:
        assert spin_until(ros_executor, lambda: pub.get_subscription_count() > 0, DISCOVERY_S)
        for v in (math.nan, 1000 * RPM, math.inf):
            pub.publish(Float64(data=v))
        stop = StopFlag()
        timer = threading.Timer(4.5, stop.set)
        timer.start()
        run_paced(sim, ros_executor, None, stop)
        timer.join()
        spin_until(ros_executor, lambda: False, 0.2)
    finally:
        sim.destroy()
        probe.destroy_node()
    assert len(diags) >= 2
    (w0, d0), (w1, d1) = diags[-2], diags[-1]
    st = d1.status[0]
    values = {kv.key: kv.value for kv in st.values}
    prev = {kv.key: kv.value for kv in d0.status[0].values}
    assert st.name.startswith(NODE) and st.hardware_id == "rotochute_sim"
    assert float(values["physics rate target (Hz)"]) == 1000.0
    # achieved over the last window (1 s of wall time): what the probe measures itself from the
    # simulated time the two reports carry and its own clock; 25 % for the delivery jitter of a
    # loaded machine. Real time (1000 Hz) on an idle machine, never faster than asked.
    rtf = float(values["real-time factor achieved"])
    rtf_probe = (float(values["simulation time (s)"]) - float(prev["simulation time (s)"])) / (w1 - w0)
    assert rtf == pytest.approx(rtf_probe, rel=0.25)
    assert float(values["physics rate achieved (Hz)"]) == pytest.approx(1000.0 * rtf, rel=1e-3)
    assert 100.0 < float(values["physics rate achieved (Hz)"]) < 1100.0
    assert float(values["tick lateness p99 (ms)"]) >= 0.0
    assert int(values["commands refused"]) == 2 and int(values["commands received"]) == 3


@pytest.mark.timeout(60)
def test_live_tf_where_tf2_msgs_is_installed(ros_context, ros_executor, spin_until):
    """/tf world -> base_link at the state rate, with the pose's stamp (skipped where tf2_msgs is absent)."""
    tf2 = pytest.importorskip("tf2_msgs.msg")
    from geometry_msgs.msg import PoseStamped
    from rclpy.node import Node

    sim = _make_sim(ros_context)
    probe = Node("probe_tf", context=ros_context)
    tfs, poses = [], []
    probe.create_subscription(tf2.TFMessage, "/tf", tfs.append, 100)
    probe.create_subscription(PoseStamped, "/rotochute/pose", poses.append, 100)
    for n in (sim.node, probe):
        ros_executor.add_node(n)
    try:
        assert spin_until(ros_executor, lambda: sim.pub_tf.get_subscription_count() > 0, DISCOVERY_S)
        for _ in range(100):
            sim.step_tick()
            ros_executor.spin_once(timeout_sec=0.0)
        assert spin_until(ros_executor, lambda: len(tfs) >= 10 and len(poses) >= 10, 10.0)
    finally:
        sim.destroy()
        probe.destroy_node()
    tr = tfs[-1].transforms[0]
    assert (tr.header.frame_id, tr.child_frame_id) == ("world", "base_link")
    p = next(p for p in poses if p.header.stamp == tr.header.stamp)
    assert tr.transform.translation.z == pytest.approx(p.pose.position.z)
