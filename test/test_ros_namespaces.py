"""The nodes started the ROS way (``--ros-args``): two vehicles side by side in their namespaces, as an outside node sees them.

``rotochute sim-node --ros-args -r __ns:=/r1`` and ``... __ns:=/r2 -p marker_rate_hz:=250.0``,
``rotochute estimator-node --ros-args -r __ns:=/r1`` and ``rotochute record -o BAG --ros-args
-r __ns:=/r1`` run as subprocesses; the probe lists the graph, reads both vehicles'
topics, pauses r2 through its service, and the bag of r1 loads as a trial with its /tf.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent


def _start(*args):
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.Popen(
        [sys.executable, "-m", "rotochute_sim.cli.main", *args],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def _heard(seen: dict, stamps: dict, topic: str, msg) -> None:
    """A message on topic: its arrival (monotonic s) and its stamp (s)."""
    seen[topic].append(time.monotonic())
    stamps[topic].append(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_two_vehicles_side_by_side_in_their_namespaces(tmp_path, ros_context, ros_executor, spin_until):
    from geometry_msgs.msg import PoseStamped, Vector3Stamped
    from rclpy.node import Node
    from sensor_msgs.msg import PointCloud2
    from std_srvs.srv import SetBool

    bag = tmp_path / "r1_bag"
    procs = {
        "r1": _start("sim-node", "--name", "r1", "--ros-args", "-r", "__ns:=/r1"),
        "r2": _start("sim-node", "--name", "r2", "--ros-args", "-r", "__ns:=/r2", "-p", "marker_rate_hz:=250.0"),
        "est": _start("estimator-node", "--ros-args", "-r", "__ns:=/r1"),
        "rec": _start("record", "-o", str(bag), "--ros-args", "-r", "__ns:=/r1"),
    }
    probe = Node("outside_graph_probe", context=ros_context)
    seen = {"/r1/markers": [], "/r2/markers": [], "/r1/pose": [], "/r2/pose": [], "/r1/estimate/euler": []}
    stamps: dict[str, list[float]] = {t: [] for t in seen}
    for topic, cls in (
        ("/r1/markers", PointCloud2),
        ("/r2/markers", PointCloud2),
        ("/r1/pose", PoseStamped),
        ("/r2/pose", PoseStamped),
        ("/r1/estimate/euler", Vector3Stamped),
    ):
        probe.create_subscription(cls, topic, lambda m, t=topic: _heard(seen, stamps, t, m), 1000)
    pause = probe.create_client(SetBool, "/r2/rotochute_sim/pause")
    ros_executor.add_node(probe)
    try:
        assert spin_until(
            ros_executor,
            lambda: all(len(v) > 20 for v in seen.values()) or any(p.poll() is not None for p in procs.values()),
            120,
        ), {k: (p.poll(), p.stderr.read()[-500:] if p.poll() is not None else "") for k, p in procs.items()}
        # a node that publishes nothing the probe hears (the recorder) may join the graph a little later under load
        expected = {("rotochute_sim", "/r1"), ("rotochute_sim", "/r2")}
        expected |= {("rotochute_estimator", "/r1"), ("rotochute_recorder", "/r1")}
        spin_until(ros_executor, lambda: expected <= set(probe.get_node_names_and_namespaces()), 30)
        names = dict(probe.get_topic_names_and_types())
        nodes = set(probe.get_node_names_and_namespaces())
        services = dict(probe.get_service_names_and_types())
        # rates: r2 publishes its markers at 250 Hz, r1 at 500 Hz: the spacing of their stamps (simulated time, so
        # a loaded machine that delivers fewer of them per wall second does not change it)
        spin_until(ros_executor, lambda: False, 2.0)
        dt1 = float(np.median(np.diff(stamps["/r1/markers"])))
        dt2 = float(np.median(np.diff(stamps["/r2/markers"])))
        assert pause.wait_for_service(timeout_sec=10)
        fut = pause.call_async(SetBool.Request(data=True))
        assert spin_until(ros_executor, fut.done, 10) and fut.result().success
        spin_until(ros_executor, lambda: False, 0.5)
        k2 = len(seen["/r2/pose"])
        spin_until(ros_executor, lambda: False, 1.0)
        paused_poses = len(seen["/r2/pose"]) - k2
        k1 = len(seen["/r1/pose"])
        spin_until(ros_executor, lambda: False, 0.5)
        assert len(seen["/r1/pose"]) > k1  # r1 runs on
    finally:
        for p in procs.values():
            p.send_signal(signal.SIGINT)
        for p in procs.values():
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
        probe.destroy_node()
    for ns in ("/r1", "/r2"):
        assert names[f"{ns}/pose"] == ["geometry_msgs/msg/PoseStamped"]
        assert names[f"{ns}/markers"] == ["sensor_msgs/msg/PointCloud2"]
        assert names[f"{ns}/odom"] == ["nav_msgs/msg/Odometry"]
        assert names[f"{ns}/rotor_cmd"] == ["std_msgs/msg/Float64"]
        assert ("rotochute_sim", ns) in nodes
        assert services[f"{ns}/rotochute_sim/reset"] == ["std_srvs/srv/Trigger"]
    assert names["/r1/estimate/euler_paper"] == ["geometry_msgs/msg/Vector3Stamped"]
    assert ("rotochute_estimator", "/r1") in nodes and ("rotochute_recorder", "/r1") in nodes
    assert names["/clock"] == ["rosgraph_msgs/msg/Clock"] and "/diagnostics" in names
    assert not [t for t in names if t.startswith("/rotochute/")]  # nothing left at the default names
    assert dt1 == pytest.approx(1.0 / 500.0, rel=1e-3) and dt2 == pytest.approx(1.0 / 250.0, rel=1e-3)
    assert paused_poses == 0
    # the bag of r1 (recorded under /r1) holds r1's topics and /tf, and loads as a trial
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
    assert topics["/r1/markers"] == "sensor_msgs/msg/PointCloud2" and "/r2/markers" not in topics
    assert topics["/tf"] == "tf2_msgs/msg/TFMessage"
    from rotochute_sim.trials.load import load_trial

    trial = load_trial(bag)
    assert trial.name == "r1" and len(trial.time) > 100 and trial.truth is not None
