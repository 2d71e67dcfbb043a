"""Sim node: ROS parameters refused with the key named, bad commands, divergence without a crash, estimator accuracy."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import DISCOVERY_S

from rotochute_sim.effects import Effect

REPO = Path(__file__).resolve().parent.parent
RPM = 2 * math.pi / 60


class Explode(Effect):
    """Test-only: an absurd force (set after the node settled), so the integration runs away."""

    name = "explode"
    params = {"force": 0.0}

    def loads(self, s):
        return np.array([0.0, 0.0, -self.p["force"]]), np.zeros(3)


def test_divergence_stops_stepping_and_the_node_keeps_answering(ros_context, ros_executor):
    from geometry_msgs.msg import PoseStamped
    from rclpy.node import Node

    from msg_bridges.conversions import pose_from_msg
    from rotochute_sim.model.vehicle import build_model
    from rotochute_sim.nodes.sim_node import SimNode

    sim = SimNode(ros_context, build_model(effects=[Explode()]), seed=0)
    sim.model.effects[0].p["force"] = 1e9
    probe = Node("probe_div", context=ros_context)
    poses = []
    probe.create_subscription(PoseStamped, "/rotochute/pose", lambda m: poses.append(pose_from_msg(m)), 1000)
    ros_executor.add_node(sim.node)
    ros_executor.add_node(probe)
    sim.publish_state()
    try:
        for _ in range(300):
            sim.step_tick()
            ros_executor.spin_once(timeout_sec=0.0)
        assert sim.diverged and "ran away" in sim.diverged
        t_stop = sim.sim.t
        sim.step_tick()  # no exception, no step: it keeps answering
        assert sim.sim.t == t_stop
        for _ in range(50):
            ros_executor.spin_once(timeout_sec=0.01)
    finally:
        sim.destroy()
        probe.destroy_node()
    assert poses, "nothing published before the divergence"
    for _, pos, eul in poses:
        assert np.all(np.isfinite(pos)) and np.all(np.isfinite(eul))  # never NaN on a topic


def test_out_of_range_command_is_clamped_with_a_warning(ros_context):
    from std_msgs.msg import Float64

    from rotochute_sim.model.vehicle import build_model
    from rotochute_sim.nodes.sim_node import SimNode

    sim = SimNode(ros_context, build_model(), seed=0)
    try:
        sim._on_cmd("rotor", Float64(data=1e6))
        sim._on_cmd("servo", Float64(data=float("inf")))
        assert sim.link.n_clamped == 1 and sim.link.n_rejected == 1
        for _ in range(60):
            sim.step_tick()
        rotor, _, _ = sim.link.output(sim.sim.t)
        assert rotor == pytest.approx(4500 * RPM, rel=1e-3)  # clamped to the throttle range
    finally:
        sim.destroy()


@pytest.mark.parametrize(
    "ros_arg,key",
    [
        ("marker_rate_hz:=300.0", "marker_rate_hz"),
        ("physics_rate_hz:=-5.0", "physics_rate_hz"),
        ("occlusion_rate:=2.0", "occlusion_rate"),
    ],
)
def test_bad_ros_parameter_refused_at_start_with_key(ros_arg, key):
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "rotochute_sim.cli.main",
            "sim-node",
            "--duration",
            "0.1",
            "--real-time-factor",
            "0",
            "--ros-args",
            "-p",
            ros_arg,
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=80,
    )
    assert r.returncode == 2, r.stderr
    assert key in r.stderr and "Traceback" not in r.stderr


def test_estimated_euler_within_half_degree_rms_of_truth_through_the_nodes(ros_context, ros_executor, spin_until):
    """Commands in -> the vehicle hops -> markers (0.5 mm noise) -> estimator node Euler angles vs truth."""
    from geometry_msgs.msg import PoseStamped, Vector3Stamped
    from rclpy.node import Node
    from scipy.spatial.transform import Rotation
    from std_msgs.msg import Float64

    from msg_bridges.conversions import euler_from_msg, pose_from_msg
    from rotochute_sim.model.vehicle import build_model
    from rotochute_sim.nodes.estimator_node import EstimatorNode
    from rotochute_sim.nodes.sim_node import SimNode

    sim = SimNode(ros_context, build_model(), seed=3, noise_m=0.5e-3)
    est = EstimatorNode(ros_context)
    probe = Node("probe_euler", context=ros_context)
    truth, estimate, world, world_truth, frames_seen = {}, {}, {}, {}, set()

    def on_pose(m):
        truth.__setitem__(*_te(pose_from_msg(m)))
        o = m.pose.orientation  # the RPY a ROS user reads off the quaternion (scipy, not the project's code)
        yaw, pitch, roll = Rotation.from_quat([o.x, o.y, o.z, o.w]).as_euler("ZYX")
        world_truth[round(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, 4)] = np.array([roll, pitch, yaw])

    def on_euler(store):
        def cb(m):
            frames_seen.add((store is world, m.header.frame_id))
            store.__setitem__(*_te2(euler_from_msg(m)))

        return cb

    probe.create_subscription(PoseStamped, "/rotochute/pose", on_pose, 2000)
    probe.create_subscription(Vector3Stamped, "/rotochute/estimate/euler_paper", on_euler(estimate), 2000)
    probe.create_subscription(Vector3Stamped, "/rotochute/estimate/euler", on_euler(world), 2000)
    pub = probe.create_publisher(Float64, "/rotochute/rotor_cmd", 10)
    for n in (sim.node, est.node, probe):
        ros_executor.add_node(n)
    try:
        assert spin_until(
            ros_executor,
            lambda: sim.pub_markers.get_subscription_count() > 0 and pub.get_subscription_count() > 0,
            DISCOVERY_S,
        )
        for k in range(2500):  # 2.5 s at 1 kHz
            if k % 20 == 0 and sim.sim.t < 1.2:
                pub.publish(Float64(data=3200 * RPM))
            if k % 2 == 0:
                for _ in range(3):
                    ros_executor.spin_once(timeout_sec=0.0)
            sim.step_tick()
        for _ in range(300):
            ros_executor.spin_once(timeout_sec=0.0)
    finally:
        for n in (sim, est):
            n.destroy()
        probe.destroy_node()
    common = sorted(set(truth) & set(estimate))
    assert len(common) > 150
    alts = np.array([truth[k][1] for k in common])
    assert alts.max() > 0.3  # it hopped
    err = np.array([_wrap(estimate[k] - truth[k][0]) for k in common])
    rms = np.degrees(np.sqrt(np.mean(err**2, axis=0)))
    assert np.all(rms < 0.5), rms
    assert np.degrees(np.abs(err).max()) < 3.0
    # /estimate/euler: the world RPY of base_link, in the frame its header names, same accuracy
    assert frames_seen == {(True, "world"), (False, "paper_ned")}
    common_w = sorted(set(world_truth) & set(world))
    assert len(common_w) > 150
    err_w = np.array([_wrap(world[k] - world_truth[k]) for k in common_w])
    rms_w = np.degrees(np.sqrt(np.mean(err_w**2, axis=0)))
    assert np.all(rms_w < 0.5), rms_w
    # pitch and yaw have the opposite sign in the paper frame (FRD in NED vs FLU in world), frame by frame: on the
    # frames both topics delivered (under load the last of one can still be in flight when the test stops; a
    # fresh-clone suite once had /estimate/euler_paper at 2.45 s and not /estimate/euler)
    both = sorted(set(world) & set(estimate))
    assert len(both) > 150
    for k in both[:: max(len(both) // 20, 1)]:
        assert np.allclose(_wrap(world[k] * [1, -1, -1] - estimate[k]), 0.0, atol=1e-6)


def _te(res):
    t, pos_paper, euler = res
    return round(t, 4), (euler, -pos_paper[2])


def _te2(res):
    t, euler = res
    return round(t, 4), np.asarray(euler)


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def test_occluded_markers_through_the_nodes_never_give_nan_or_a_jump(ros_context, ros_executor, spin_until):
    """30 % of markers occluded at random (NaN in the cloud): the estimator node holds and recovers, no NaN out."""
    from geometry_msgs.msg import PoseStamped, Vector3Stamped
    from rclpy.node import Node
    from sensor_msgs.msg import PointCloud2

    from msg_bridges.conversions import euler_from_msg, pose_from_msg
    from msg_bridges.pointcloud import markers_from_msg
    from rotochute_sim.model.vehicle import build_model
    from rotochute_sim.nodes.estimator_node import EstimatorNode
    from rotochute_sim.nodes.sim_node import SimNode

    sim = SimNode(ros_context, build_model(), seed=5, overrides={"occlusion_rate": 0.3})
    est = EstimatorNode(ros_context)
    probe = Node("probe_occ", context=ros_context)
    eulers, poses, n_nan = [], [], [0]
    probe.create_subscription(
        Vector3Stamped, "/rotochute/estimate/euler", lambda m: eulers.append(euler_from_msg(m)[1]), 2000
    )
    probe.create_subscription(
        PoseStamped, "/rotochute/estimate/pose", lambda m: poses.append(pose_from_msg(m)[1]), 2000
    )
    probe.create_subscription(
        PointCloud2,
        "/rotochute/markers",
        lambda m: n_nan.__setitem__(0, n_nan[0] + int(np.isnan(markers_from_msg(m)[1]).any())),
        2000,
    )
    for n in (sim.node, est.node, probe):
        ros_executor.add_node(n)
    try:
        assert spin_until(ros_executor, lambda: sim.pub_markers.get_subscription_count() > 1, DISCOVERY_S)
        for k in range(1000):
            sim.step_tick()
            if k % 2 == 0:
                for _ in range(3):
                    ros_executor.spin_once(timeout_sec=0.0)
        for _ in range(200):
            ros_executor.spin_once(timeout_sec=0.0)
    finally:
        for n in (sim, est):
            n.destroy()
        probe.destroy_node()
    assert n_nan[0] > 100  # the cloud really had occluded markers
    e = np.array(eulers)
    p = np.array(poses)
    assert len(e) > 300 and np.all(np.isfinite(e)) and np.all(np.isfinite(p))
    assert np.degrees(np.abs(e[:, :2]).max()) < 5.0  # resting upright: no jump
    assert np.abs(np.diff(p, axis=0)).max() < 0.01  # m between frames: no jump


def test_a_stall_is_caught_up_for_a_bounded_time_and_the_rest_counted():
    """After a 0.3 s stall at 1000 Hz the pacer gives at most MAX_CATCH_UP_S of ticks back to back, then waits."""
    import time

    from rotochute_sim.nodes.sim_node import MAX_CATCH_UP_S, TickPacer

    pace = TickPacer(1000.0, 1.0)
    time.sleep(0.3)
    burst = 0
    while pace.wait() <= 0.0 and burst < 10000:
        pace.ticked()
        burst += 1
    # the ticks due at once: MAX_CATCH_UP_S of them (+ the few that fall due while counting), not the 300 owed
    assert MAX_CATCH_UP_S * 1000 <= burst < MAX_CATCH_UP_S * 1000 + 30, burst
    assert pace.dropped_s == pytest.approx(0.3 - MAX_CATCH_UP_S, abs=0.05)
    unpaced = TickPacer(1000.0, 0.0)  # real-time factor 0: nothing is due later, nothing dropped
    time.sleep(0.01)
    assert unpaced.wait() == 0.0 and unpaced.dropped_s == 0.0
