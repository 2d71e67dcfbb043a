"""Bags as a ROS user meets them: /tf and QoS in every bag, mcap by default, a SIGKILLed recorder recovered.

The recorder runs as users run it (``rotochute record`` in a subprocess); the messages
come from an outside node in the test (plain rclpy), and the bags are read back with
rosbags' own reader, not the project's.
"""

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent


def _env():
    return dict(os.environ, PYTHONPATH=str(REPO), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")


def _cli(*args):
    return [sys.executable, "-m", "rotochute_sim.cli.main", *args]


def _read(bag):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    got, types = {}, {}
    with AnyReader([Path(bag)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for c in reader.connections:
            types[c.topic] = c.msgtype
        for conn, t_ns, raw in reader.messages():
            got.setdefault(conn.topic, []).append((t_ns, reader.deserialize(raw, conn.msgtype)))
    return got, types


def _pose(k):
    from geometry_msgs.msg import PoseStamped

    m = PoseStamped()
    m.header.frame_id = "world"
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 10_000_000, 1_000_000_000)
    m.pose.position.x, m.pose.position.y, m.pose.position.z = 0.01 * k, -0.02 * k, 0.2
    a = 0.01 * k  # yaw
    m.pose.orientation.z, m.pose.orientation.w = math.sin(a / 2), math.cos(a / 2)
    return m


def _stop(proc, sig=signal.SIGINT):
    proc.send_signal(sig)
    try:
        return proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise


@pytest.mark.timeout(120)
def test_default_bag_is_mcap_with_tf_from_the_pose_and_publisher_qos(tmp_path, ros_context, ros_executor, spin_until):
    from geometry_msgs.msg import PoseStamped, Twist
    from rclpy.duration import Duration
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Joy

    out = tmp_path / "bag"
    proc = subprocess.Popen(
        _cli("record", "-o", str(out)), env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    node = Node("outside_pub", context=ros_context)
    qos = QoSProfile(depth=7, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub_pose = node.create_publisher(PoseStamped, "/rotochute/pose", qos)
    pub_cmd = node.create_publisher(Twist, "/cmd_vel", 10)
    pub_joy = node.create_publisher(Joy, "/joy", 10)
    ros_executor.add_node(node)
    try:
        assert spin_until(
            ros_executor,
            lambda: (
                all(p.get_subscription_count() > 0 for p in (pub_pose, pub_cmd, pub_joy)) or proc.poll() is not None
            ),
            45.0,
        ), "the recorder did not subscribe to /rotochute/pose, /cmd_vel and /joy"
        assert proc.poll() is None
        for k in range(50):
            pub_pose.publish(_pose(k))
        tw = Twist()
        tw.linear.x = 0.5
        pub_cmd.publish(tw)
        pub_joy.publish(Joy(axes=[0.0, 0.0, 1.0], buttons=[0, 0, 0, 0, 1]))
        for p in (pub_pose, pub_cmd, pub_joy):
            assert p.wait_for_all_acked(Duration(seconds=10))
        time.sleep(0.3)
    finally:
        _, err = _stop(proc)
        node.destroy_node()
    assert proc.returncode == 0, err
    import yaml

    meta = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap"  # rosbag2's default since Iron
    topics = {t["topic_metadata"]["name"]: t["topic_metadata"] for t in meta["topics_with_message_count"]}
    offered = topics["/rotochute/pose"]["offered_qos_profiles"]
    # what the publisher offers, as discovery reports it (DDS does not carry the history depth)
    assert offered and offered[0]["reliability"] == "reliable" and offered[0]["durability"] == "transient_local"
    assert offered[0]["deadline"] == {"sec": 2**31 - 1, "nsec": 2**32 - 1}  # infinite, as rosbag2 writes it
    got, types = _read(out)
    assert types["/tf"] == "tf2_msgs/msg/TFMessage"
    assert [m.linear.x for _, m in got["/cmd_vel"]] == [0.5]
    assert list(got["/joy"][0][1].buttons) == [0, 0, 0, 0, 1]
    tf = [m.transforms[0] for _, m in got["/tf"]]
    assert len(tf) == 50
    for k, tr in enumerate(tf):  # world -> base_link, the pose's stamp, position and orientation
        p = _pose(k)
        assert (tr.header.frame_id, tr.child_frame_id) == ("world", "base_link")
        assert (tr.header.stamp.sec, tr.header.stamp.nanosec) == (p.header.stamp.sec, p.header.stamp.nanosec)
        assert tr.transform.translation.x == pytest.approx(p.pose.position.x)
        assert tr.transform.translation.y == pytest.approx(p.pose.position.y)
        assert tr.transform.rotation.z == pytest.approx(p.pose.orientation.z)
        assert tr.transform.rotation.w == pytest.approx(p.pose.orientation.w)


@pytest.mark.slow
@pytest.mark.timeout(180)
@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_sigkilled_recorder_is_named_and_recovered_but_for_the_last_second(
    tmp_path, ros_context, ros_executor, spin_until, storage
):
    """Record 5 s of 100 Hz messages, SIGKILL the recorder; compare names the bag; --recover keeps all but <= 1 s."""
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64

    out = tmp_path / "killed"
    proc = subprocess.Popen(
        _cli("record", "-o", str(out), "--storage", storage),
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    node = Node("outside_counter", context=ros_context)
    pub = node.create_publisher(Float64, "/rotochute/rotor_cmd", 100)
    clk = node.create_publisher(Clock, "/clock", 100)
    ros_executor.add_node(node)
    sent = []  # (wall s, value)
    try:
        assert spin_until(
            ros_executor, lambda: pub.get_subscription_count() > 0 and clk.get_subscription_count() > 0, 45
        )
        t0 = time.monotonic()
        k = 0
        while time.monotonic() - t0 < 5.0:
            c = Clock()
            c.clock.sec, c.clock.nanosec = divmod(k * 10_000_000, 1_000_000_000)
            clk.publish(c)
            pub.publish(Float64(data=float(k)))
            sent.append((time.monotonic(), float(k)))
            k += 1
            time.sleep(0.01)
        t_kill = time.monotonic()
        proc.kill()  # SIGKILL: no chance to close the bag
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
        node.destroy_node()
    assert not (out / "metadata.yaml").exists()
    # every command that reads it names it and gives the recover command
    r = subprocess.run(_cli("compare", str(out)), env=_env(), capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert "without metadata.yaml" in r.stderr and f"rotochute record --recover {out}" in r.stderr
    assert "trial.yaml" not in r.stderr
    r = subprocess.run(_cli("record", "--recover", str(out)), env=_env(), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert (out / "metadata.yaml").exists() and list(out.glob("*.partial"))
    got, _ = _read(out)
    values = {m.data for _, m in got["/rotochute/rotor_cmd"]}
    old = [v for w, v in sent if w < t_kill - 1.0]  # sent more than 1 s before the kill
    missing = [v for v in old if v not in values]
    share = len(values) / len(sent)
    print(
        f"{storage}: recovered {len(values)} of {len(sent)} messages ({share:.1%}); missing older than 1 s: {missing}"
    )
    assert not missing
    assert len(got["/clock"]) >= len(old)
    assert np.all(np.diff([t for t, _ in got["/rotochute/rotor_cmd"]]) >= 0)  # in log-time order


@pytest.mark.timeout(120)
def test_record_all_topics_as_they_appear(tmp_path, ros_context, ros_executor, spin_until):
    """-a / --all: a topic the project does not know, appearing after the start, is recorded with its type."""
    from rclpy.duration import Duration
    from rclpy.node import Node
    from std_msgs.msg import String

    out = tmp_path / "all"
    proc = subprocess.Popen(
        _cli("record", "-o", str(out), "-a"), env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    node = Node("outside_other", context=ros_context)
    try:
        time.sleep(1.0)  # the recorder is up before the topic exists
        pub = node.create_publisher(String, "/someone/else/status", 10)
        ros_executor.add_node(node)
        assert spin_until(ros_executor, lambda: pub.get_subscription_count() > 0 or proc.poll() is not None, 45.0)
        for k in range(5):
            pub.publish(String(data=f"s{k}"))
        assert pub.wait_for_all_acked(Duration(seconds=10))
        time.sleep(0.3)
    finally:
        _, err = _stop(proc)
        node.destroy_node()
    assert proc.returncode == 0, err
    got, types = _read(out)
    assert types["/someone/else/status"] == "std_msgs/msg/String"
    assert [m.data for _, m in got["/someone/else/status"]] == [f"s{k}" for k in range(5)]
