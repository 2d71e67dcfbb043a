"""Recording (rotochute record in a subprocess) and reading bags back (rosbags, mcap, load_bag_trial)."""

import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent
N = 20


def _markers(k):
    m = np.array(
        [
            [0.0, -0.06, 0.04],
            [0.06, 0.0, 0.04],
            [0.0, 0.06, 0.04],
            [0.02, 0.0, 0.11],
            [-0.02, 0.0, 0.11],
            [0.0, 0.0, 0.245],
        ]
    ) + [0.01 * k, 0.0, 0.0]
    if k % 5 == 0:
        m[3] = np.nan  # g4 occluded every 5th frame
    return m


def _start_recorder(out, storage, sig_via_cli):
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    mod = ["-m", "rotochute_sim.cli.main", "record"] if sig_via_cli else ["-m", "rotochute_sim.nodes.recorder"]
    return subprocess.Popen(
        [sys.executable, *mod, "-o", str(out), "--storage", storage],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


@pytest.mark.timeout(90)
@pytest.mark.parametrize("storage,sig,via_cli", [("sqlite3", signal.SIGINT, True), ("mcap", signal.SIGTERM, False)])
def test_record_subprocess_and_read_back(tmp_path, ros_context, ros_executor, spin_until, storage, sig, via_cli):
    from rclpy.duration import Duration
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import Float64

    from msg_bridges.conversions import clock_msg, float64_msg
    from msg_bridges.pointcloud import markers_msg

    out = tmp_path / "bag"
    proc = _start_recorder(out, storage, via_cli)
    node = Node("bag_test_pub", context=ros_context)
    try:
        pubs = {
            "/rotochute/rotor_cmd": node.create_publisher(Float64, "/rotochute/rotor_cmd", 100),
            "/rotochute/servo_cmd": node.create_publisher(Float64, "/rotochute/servo_cmd", 100),
            "/rotochute/markers": node.create_publisher(PointCloud2, "/rotochute/markers", 100),
            "/clock": node.create_publisher(Clock, "/clock", 100),
        }
        ros_executor.add_node(node)
        matched = spin_until(
            ros_executor,
            lambda: all(p.get_subscription_count() > 0 for p in pubs.values()) or proc.poll() is not None,
            timeout_s=30.0,
        )
        assert matched and proc.poll() is None, proc.communicate(timeout=5) if proc.poll() is not None else "no match"
        for k in range(N):
            t = 0.1 * k
            pubs["/clock"].publish(clock_msg(t))
            pubs["/rotochute/rotor_cmd"].publish(float64_msg(100.0 + k))
            pubs["/rotochute/servo_cmd"].publish(float64_msg(-1.0 + 0.1 * k))
            pubs["/rotochute/markers"].publish(markers_msg(t, _markers(k), input_frame="world"))
        for p in pubs.values():
            assert p.wait_for_all_acked(Duration(seconds=10))
    finally:
        proc.send_signal(sig)
        try:
            _, err = proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            raise
        node.destroy_node()
    assert proc.returncode == 0, err
    assert "closed" in err

    # every message back with rosbags' own reader
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    got = {}
    with Reader(out) as reader:
        for conn, _t_ns, raw in reader.messages():
            got.setdefault(conn.topic, []).append(ts.deserialize_cdr(raw, conn.msgtype))
    assert [m.data for m in got["/rotochute/rotor_cmd"]] == [100.0 + k for k in range(N)]
    assert [m.data for m in got["/rotochute/servo_cmd"]] == pytest.approx([-1.0 + 0.1 * k for k in range(N)])
    assert len(got["/rotochute/markers"]) == N and len(got["/clock"]) == N
    import yaml

    meta = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == storage and meta["version"] == 9
    assert set(got) <= {"/rotochute/rotor_cmd", "/rotochute/servo_cmd", "/rotochute/markers", "/clock"}

    if storage == "mcap":  # an independent reader: the mcap library
        from mcap.reader import make_reader

        mcap_file = next(out.glob("*.mcap"))
        counts = {}
        with open(mcap_file, "rb") as f:
            reader = make_reader(f)
            for schema, channel, _message in reader.iter_messages():
                assert channel.message_encoding == "cdr" and schema.encoding == "ros2msg"
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
                if channel.topic == "/rotochute/markers":
                    assert schema.name == "sensor_msgs/msg/PointCloud2"
        assert counts == {"/rotochute/rotor_cmd": N, "/rotochute/servo_cmd": N, "/rotochute/markers": N, "/clock": N}

    # and the recording loads as a trial (via the shared load_trial dispatch)
    import warnings

    from rotochute_sim.trials.load import load_trial

    with warnings.catch_warnings():  # commands may beat the first /clock to the recorder: warned, by design
        warnings.simplefilter("ignore", UserWarning)
        tr = load_trial(out)
    assert tr.markers.shape == (N, 6, 3)
    np.testing.assert_allclose(tr.time, 0.1 * np.arange(N), atol=1e-9)
    np.testing.assert_allclose(tr.markers[7], _markers(7), atol=1e-6)
    assert np.isnan(tr.markers[5, 3]).all() and not np.isnan(tr.markers[5, 2]).any()
    assert tr.rotor_cmd[-1] == 100.0 + N - 1
    assert tr.extra["bag_time_base"] == "sim (/clock)"
    assert 0.0 <= tr.cmd_time.min() and tr.cmd_time.max() <= 0.1 * (N - 1) + 1e-9


def _write_bag(path, messages, storage="sqlite3"):
    """Write (topic, log time ns, rclpy message) tuples with rosbags' Writer (controlled log times)."""
    from rclpy.serialization import serialize_message
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from msg_bridges.topics import TOPIC_TYPES

    ts = get_typestore(Stores.ROS2_JAZZY)
    w = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3)
    w.open()
    conns = {}
    for topic, t_ns, msg in messages:
        if topic not in conns:
            conns[topic] = w.add_connection(topic, TOPIC_TYPES[topic], typestore=ts)
        w.write(conns[topic], t_ns, serialize_message(msg))
    w.close()


WALL0 = 1_700_000_000_000_000_000  # ns, an arbitrary wall-clock start


def test_load_bag_trial_sim_time_metadata_and_truth(tmp_path):
    from std_msgs.msg import String

    from msg_bridges.conversions import clock_msg, float64_msg, pose_msg
    from msg_bridges.pointcloud import markers_msg
    from rotochute_sim.sensing.markers import MarkerLayout
    from rotochute_sim.trials.bags import load_bag_trial, trial_info_yaml
    from rotochute_sim.trials.format import InternalMass

    info = trial_info_yaml("bag-hop", "a test hop", 100.0, MarkerLayout.default(), InternalMass(0.05, math.pi / 2))
    msgs = [("/rotochute/trial_info", WALL0, String(data=info))]
    for k in range(30):  # sim time 0.01 k, log time 2 ms apart
        tl = WALL0 + 2_000_000 * k
        msgs.append(("/clock", tl, clock_msg(0.01 * k)))
        msgs.append(("/rotochute/markers", tl + 500_000, markers_msg(0.01 * k, _markers(k), input_frame="world")))
        msgs.append(
            (
                "/rotochute/pose",
                tl + 600_000,
                pose_msg(0.01 * k, np.array([0.0, 0.0, -0.01 * k]), np.array([0.0, 0.1, 0.0])),
            )
        )
        msgs.append(("/rotochute/rotor_speed", tl + 700_000, float64_msg(2 * math.pi * 10 * k / 60)))
    # commands: rotor at sim 0.05 (log just after clock 5), servo at sim 0.12, a NaN rotor command at sim 0.2
    msgs.append(("/rotochute/rotor_cmd", WALL0 + 2_000_000 * 5 + 100, float64_msg(266.0)))
    msgs.append(("/rotochute/servo_cmd", WALL0 + 2_000_000 * 12 + 100, float64_msg(-1.5)))
    from std_msgs.msg import Float64

    msgs.append(("/rotochute/rotor_cmd", WALL0 + 2_000_000 * 20 + 100, Float64(data=float("nan"))))
    msgs.sort(key=lambda m: m[1])
    _write_bag(tmp_path / "bag", msgs, storage="mcap")
    with pytest.warns(UserWarning, match="non-finite"):
        tr = load_bag_trial(tmp_path / "bag")
    assert tr.name == "bag-hop" and tr.description == "a test hop" and tr.frame_rate_hz == 100.0
    assert tr.internal_mass == pytest.approx((0.05, math.pi / 2))
    assert tr.marker_names == ("g1", "g2", "g3", "g4", "g5", "g6")
    np.testing.assert_allclose(tr.time, 0.01 * np.arange(30), atol=1e-9)
    assert list(tr.frame) == list(range(30))
    np.testing.assert_allclose(tr.cmd_time, [0.05, 0.12])
    np.testing.assert_allclose(tr.rotor_cmd, [266.0, 266.0])
    np.testing.assert_allclose(tr.servo_cmd, [math.pi / 2, -1.5])  # before the first servo command: psi_im
    assert tr.extra["bag_rejected_commands"] == 1
    assert tr.command_at(0.1) == pytest.approx((266.0, math.pi / 2))
    assert tr.truth is not None
    np.testing.assert_allclose(tr.truth["z_m"], 0.01 * np.arange(30), atol=1e-12)  # paper z down -> world up
    np.testing.assert_allclose(tr.truth["pitch_deg"], math.degrees(0.1), atol=1e-9)
    assert math.isnan(tr.truth["rotor_speed_rpm"][0]) or tr.truth["rotor_speed_rpm"][0] == 0.0
    assert tr.truth["rotor_speed_rpm"][10] == pytest.approx(100.0)  # 10 k rpm, sent after clock k


def test_load_bag_trial_wall_time_and_defaults(tmp_path):
    from msg_bridges.conversions import float64_msg
    from msg_bridges.pointcloud import markers_msg
    from rotochute_sim.trials.bags import load_bag_trial

    msgs = []
    for k in range(10):
        tl = WALL0 + 2_000_000 * k
        msgs.append(
            (
                "/rotochute/markers",
                tl,
                markers_msg(tl * 1e-9, _markers(k)[[5, 0, 1, 2]], input_frame="world", ids=np.array([6, 1, 2, 3])),
            )
        )
    msgs.append(("/rotochute/rotor_cmd", WALL0 + 4_000_000, float64_msg(300.0)))
    _write_bag(tmp_path / "wall", msgs)
    tr = load_bag_trial(tmp_path / "wall")
    assert tr.extra["bag_time_base"] == "wall"
    np.testing.assert_allclose(tr.time, 0.002 * np.arange(10), atol=1e-6)
    assert tr.frame_rate_hz == pytest.approx(500.0, rel=1e-3)
    np.testing.assert_allclose(tr.cmd_time, [0.004], atol=1e-6)
    assert np.isnan(tr.markers[:, 3:5]).all()  # g4, g5 not in the clouds: occluded
    np.testing.assert_allclose(tr.markers[3, 5], _markers(3)[5], atol=1e-6)
    assert tr.internal_mass == pytest.approx((0.06, math.pi))  # Table 1 defaults


def test_load_bag_trial_errors(tmp_path):
    from msg_bridges.conversions import float64_msg
    from msg_bridges.pointcloud import markers_msg
    from rotochute_sim.errors import TrialError
    from rotochute_sim.trials.bags import load_bag_trial

    _write_bag(tmp_path / "nomk", [("/rotochute/rotor_cmd", WALL0, float64_msg(1.0))])
    with pytest.raises(TrialError, match="no /rotochute/markers"):
        load_bag_trial(tmp_path / "nomk")
    _write_bag(
        tmp_path / "simnoclock", [("/rotochute/markers", WALL0, markers_msg(0.5, _markers(1), input_frame="world"))]
    )
    with pytest.raises(TrialError, match="record /clock"):
        load_bag_trial(tmp_path / "simnoclock")
    with pytest.raises(TrialError, match="no such bag"):
        load_bag_trial(tmp_path / "missing")


def test_recorder_topic_arguments():
    from msg_bridges.topics import DEFAULT_RECORD_TOPICS
    from rotochute_sim.nodes.recorder import RecordError, parse_topics

    default = parse_topics([])  # relative to the recorder's namespace (/rotochute by default)
    assert "/clock" in default and "markers" in default and "/rotochute/markers" not in default
    assert "/cmd_vel" in default and default["/cmd_vel"] is None  # typed by its publishers (Twist/TwistStamped)
    assert default["/joy"] == "sensor_msgs/msg/Joy"
    assert {t if t.startswith("/") else "/rotochute/" + t for t in default} == set(DEFAULT_RECORD_TOPICS)
    assert parse_topics(["rotochute/pose", "/foo:std_msgs/msg/String"]) == {
        "/rotochute/pose": "geometry_msgs/msg/PoseStamped",
        "/foo": "std_msgs/msg/String",
    }
    with pytest.raises(RecordError, match="unknown topic"):
        parse_topics(["/foo"])
    with pytest.raises(RecordError, match="nope"):
        parse_topics(["/foo:std_msgs/msg/nope"])


def test_record_refuses_existing_output(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    r = subprocess.run(
        [sys.executable, "-m", "rotochute_sim.cli.main", "record", "-o", str(tmp_path)],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "already exists" in r.stderr


@pytest.mark.slow
@pytest.mark.timeout(120)
def test_pipeline_sim_node_hop_sequence_record_load(tmp_path):
    """sim-node + hop-sequence (on /clock) + record, all subprocesses; the bag loads as a trial."""
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    csv = tmp_path / "commands.csv"
    csv.write_text("time_s,rotor_speed_cmd_rpm,servo_cmd_deg\n0.0,0,180\n0.3,2800,180\n0.8,0,180\n")
    out = tmp_path / "run"
    py = [sys.executable, "-m", "rotochute_sim.cli.main"]
    rec = subprocess.Popen(
        py + ["record", "-o", str(out), "--storage", "mcap"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    procs = [rec]
    try:
        sim = subprocess.Popen(
            py + ["sim-node", "--name", "pipeline"], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        procs.append(sim)
        lines = []  # wait until the recorder hears the simulator's clock
        reader = threading.Thread(target=lambda: lines.extend(iter(rec.stderr.readline, "")), daemon=True)
        reader.start()
        deadline = time.monotonic() + 30
        while not any("first message on /clock" in ln for ln in lines) and time.monotonic() < deadline:
            assert sim.poll() is None and rec.poll() is None
            time.sleep(0.05)
        assert any("first message on /clock" in ln for ln in lines), lines
        seq = subprocess.Popen(
            py + ["hop-sequence", "--profile", str(csv), "--clock", "sim", "--wait-subscribers", "2"],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        procs.append(seq)
        _, seq_err = seq.communicate(timeout=60)
        assert seq.returncode == 0, seq_err
        for p in (sim, rec):
            p.send_signal(signal.SIGINT)
        _, sim_err = sim.communicate(timeout=30)
        assert sim.returncode == 0, sim_err
        rec.wait(timeout=30)
        reader.join(timeout=5)
        assert rec.returncode == 0, "".join(lines)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    from rotochute_sim.trials.load import load_trial

    tr = load_trial(out)
    assert tr.name == "pipeline" and tr.extra["bag_time_base"] == "sim (/clock)"
    assert tr.markers.shape[1:] == (6, 3) and tr.n_frames > 1500  # 500 Hz for > 3.8 s
    assert tr.frame_rate_hz == 500.0
    on = tr.cmd_time[tr.rotor_cmd > 0]
    assert on.size and np.all(np.isclose(tr.rotor_cmd[tr.rotor_cmd > 0], 2800 * 2 * math.pi / 60))
    # the 0.5 s pulse, on sim time; each row is published when hop-sequence handles the clock past it, which lags
    # by up to ~0.1 s of sim time while the other test worker runs a search (0.606 s measured, 2026-12-22)
    assert 0.3 <= on[-1] - on[0] <= 0.7
    assert tr.truth is not None and tr.truth["z_m"].max() > tr.truth["z_m"][0] + 0.02  # it left the ground
    # the bag and its CSV twin load as the same trial (issue 5)
    from rotochute_sim.trials.format import write_trial

    twin = load_trial(write_trial(tr, tmp_path / "csv_twin"))
    assert twin.name == tr.name and twin.frame_rate_hz == tr.frame_rate_hz
    np.testing.assert_array_equal(twin.frame, tr.frame)
    np.testing.assert_allclose(twin.time, tr.time, atol=1e-6)
    np.testing.assert_array_equal(np.isnan(twin.markers), np.isnan(tr.markers))
    np.testing.assert_allclose(twin.markers, tr.markers, atol=1e-6, equal_nan=True)  # mm with 3 decimals
    np.testing.assert_allclose(twin.cmd_time, tr.cmd_time, atol=1e-6)
    np.testing.assert_allclose(twin.rotor_cmd, tr.rotor_cmd, rtol=1e-6)
    np.testing.assert_allclose(twin.servo_cmd, tr.servo_cmd, atol=1e-6)
    np.testing.assert_allclose(twin.layout.base_F, tr.layout.base_F, atol=1e-9)
    assert twin.internal_mass == pytest.approx(tr.internal_mass)
