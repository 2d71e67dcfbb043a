"""Simulator and estimator nodes in-process: radio link in the loop, true and estimated state agree."""

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import DISCOVERY_S

REPO = Path(__file__).resolve().parent.parent
RPM = 2 * math.pi / 60


def _drain(ex, n=30):
    for _ in range(n):
        ex.spin_once(timeout_sec=0.0)


@pytest.mark.timeout(120)
def test_sim_and_estimator_nodes_hop(ros_context, ros_executor, spin_until):
    from geometry_msgs.msg import PoseStamped
    from rclpy.node import Node
    from std_msgs.msg import Float64

    from msg_bridges.conversions import pose_from_msg
    from rotochute_sim.model.vehicle import build_model
    from rotochute_sim.nodes.estimator_node import EstimatorNode
    from rotochute_sim.nodes.sim_node import SimNode

    sim = SimNode(ros_context, build_model(), seed=1)
    est = EstimatorNode(ros_context)
    probe = Node("sim_probe", context=ros_context)
    truth, estimate, est_speed = {}, {}, {}
    probe.create_subscription(
        PoseStamped, "/rotochute/pose", lambda m: truth.__setitem__(*_pose(pose_from_msg(m))), 1000
    )
    probe.create_subscription(
        PoseStamped, "/rotochute/estimate/pose", lambda m: estimate.__setitem__(*_pose(pose_from_msg(m))), 1000
    )
    probe.create_subscription(
        Float64, "/rotochute/estimate/rotor_speed", lambda m: est_speed.__setitem__(round(sim.sim.t, 4), m.data), 1000
    )
    pub_r = probe.create_publisher(Float64, "/rotochute/rotor_cmd", 10)
    pub_s = probe.create_publisher(Float64, "/rotochute/servo_cmd", 10)
    for n in (sim.node, est.node, probe):
        ros_executor.add_node(n)
    try:
        assert spin_until(
            ros_executor,
            lambda: pub_r.get_subscription_count() > 0 and sim.pub_markers.get_subscription_count() > 0,
            DISCOVERY_S,
        )
        speeds = []
        for k in range(1250):  # 2.5 s of simulated time
            if k % 10 == 0 and sim.sim.t < 1.0:  # 50 Hz commands for 1 s
                pub_r.publish(Float64(data=2800 * RPM))
                pub_s.publish(Float64(data=math.pi))
            if k == 100:
                pub_r.publish(Float64(data=float("nan")))  # refused by the link
            _drain(ros_executor, 6)
            sim.step_frame()
            speeds.append((sim.sim.t, float(sim.sim.a[0])))
        _drain(ros_executor, 200)
    finally:
        for n in (sim, est):
            n.destroy()
        probe.destroy_node()
    t = np.array([s[0] for s in speeds])
    w = np.array([s[1] for s in speeds])
    assert sim.link.n_rejected == 1
    assert np.all(w[t < 0.028 - 1e-9] == 0.0)  # nothing before the link latency
    assert w.max() == pytest.approx(2800 * RPM, rel=0.05)
    # commands stop at ~1 s; the throttle failsafe cuts 1 s later, then the rotor spins down
    assert w[np.searchsorted(t, 1.9)] > 0.9 * 2800 * RPM
    assert w[-1] < 0.8 * w[np.searchsorted(t, 2.05)]
    ts = sorted(truth)
    z = np.array([truth[k][0][2] for k in ts])
    assert z.max() > 0.5  # it hopped (world Z up)
    common = sorted(set(truth) & set(estimate))
    assert len(common) > 100
    dpos = np.array([np.linalg.norm(truth[k][0] - estimate[k][0]) for k in common])
    deul = np.array([np.abs(truth[k][1] - estimate[k][1]).max() for k in common])
    assert np.median(dpos) < 3e-3 and dpos.max() < 2e-2  # m
    assert np.median(deul) < math.radians(1.0)
    late = [v for k, v in est_speed.items() if 0.8 < k < 1.8]
    assert late and np.median(late) == pytest.approx(2800 * RPM, rel=0.1)


def _pose(res):
    t, pos_paper, euler = res
    return round(t, 4), (pos_paper * [1, -1, -1], euler)


@pytest.mark.timeout(90)
def test_sim_node_cli_runs_and_stops():
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    r = subprocess.run(
        [sys.executable, "-m", "rotochute_sim.cli.main", "sim-node", "--duration", "0.2", "--real-time-factor", "0"],
        env=env,
        capture_output=True,
        text=True,
        timeout=80,
    )
    assert r.returncode == 0, r.stderr
    assert "stopped at t=0.2" in r.stderr
    r = subprocess.run(
        [sys.executable, "-m", "rotochute_sim.cli.main", "sim-node", "--duration", "-1"],
        env=env,
        capture_output=True,
        text=True,
        timeout=80,
    )
    assert r.returncode == 2 and "--duration" in r.stderr
