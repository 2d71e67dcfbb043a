"""msg_bridges conversions: round trips, frame conventions, PointCloud2 layout (no DDS needed)."""

import math

import numpy as np
import pytest

from msg_bridges.conversions import (
    MessageError,
    clock_msg,
    euler_from_msg,
    euler_msg,
    float64_msg,
    float_from_msg,
    pose_from_msg,
    pose_msg,
    seconds_from_clock,
    seconds_from_stamp,
    stamp_from_seconds,
    twist_from_msg,
    twist_msg,
)
from msg_bridges.pointcloud import markers_by_id, markers_from_msg, markers_msg


def _rot_world(msg):
    from rotochute_sim.model.frames import matrix_from_quat

    o = msg.pose.orientation
    return matrix_from_quat(np.array([o.x, o.y, o.z, o.w]))


def test_stamps_and_clock():
    s = stamp_from_seconds(12.3456789012)
    assert (s.sec, s.nanosec) == (12, 345678901)
    assert seconds_from_stamp(s) == pytest.approx(12.345678901, abs=1e-9)
    assert seconds_from_clock(clock_msg(3.5)) == 3.5
    s = stamp_from_seconds(0.9999999999)  # rounds up across the second
    assert (s.sec, s.nanosec) == (1, 0)
    for bad in (-0.1, float("nan"), float("inf")):
        with pytest.raises(ValueError):
            stamp_from_seconds(bad)


def test_float64_validation():
    assert float_from_msg(float64_msg(418.9)) == 418.9
    with pytest.raises(ValueError):
        float64_msg(float("nan"))
    from std_msgs.msg import Float64

    with pytest.raises(MessageError, match="/rotochute/rotor_cmd.*data"):
        float_from_msg(Float64(data=float("inf")), "/rotochute/rotor_cmd")
    assert math.isnan(float_from_msg(Float64(data=float("nan")), allow_nonfinite=True))


def test_pose_round_trip_and_conventions():
    rng = np.random.default_rng(1)
    for _ in range(20):
        pos = rng.normal(size=3)
        eul = np.array([rng.uniform(-3, 3), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3)])
        t, p2, e2 = pose_from_msg(pose_msg(1.25, pos, eul))
        assert t == 1.25
        np.testing.assert_allclose(p2, pos, atol=1e-12)
        np.testing.assert_allclose(e2, eul, atol=1e-9)
    # paper z-down altitude 1 m -> world Z = +1; cross range y -> world -Y
    m = pose_msg(0.0, np.array([2.0, 0.5, -1.0]), np.zeros(3))
    assert (m.pose.position.x, m.pose.position.y, m.pose.position.z) == (2.0, -0.5, 1.0)
    assert m.header.frame_id == "world"
    assert m.pose.orientation.w == pytest.approx(1.0)
    # yaw +90 deg in paper (nose toward +y, cross range) -> base_link x points along world -Y
    R = _rot_world(pose_msg(0.0, np.zeros(3), np.array([0.0, 0.0, math.pi / 2])))
    np.testing.assert_allclose(R[:, 0], [0, -1, 0], atol=1e-12)
    # pitch up (theta > 0) -> nose climbs: base_link x has +Z in world; body K_B (down) is -z_FLU
    R = _rot_world(pose_msg(0.0, np.zeros(3), np.array([0.0, 0.3, 0.0])))
    assert R[2, 0] == pytest.approx(math.sin(0.3))


def test_pose_validation():
    m = pose_msg(0.0, np.zeros(3), np.zeros(3))
    m.pose.position.z = float("nan")
    with pytest.raises(MessageError, match="pose.position"):
        pose_from_msg(m, "/rotochute/pose")
    m = pose_msg(0.0, np.zeros(3), np.zeros(3))
    m.pose.orientation.w = 0.5
    with pytest.raises(MessageError, match="unit quaternion"):
        pose_from_msg(m)
    m = pose_msg(0.0, np.zeros(3), np.zeros(3), frame_id="map")
    with pytest.raises(MessageError, match="frame_id"):
        pose_from_msg(m)
    with pytest.raises(ValueError):
        pose_msg(0.0, np.array([0, 0, np.nan]), np.zeros(3))


def test_twist_round_trip_and_conventions():
    uvw, pqr = np.array([1.0, 0.2, -0.3]), np.array([0.1, 0.2, 0.3])
    m = twist_msg(0.5, uvw, pqr)
    assert m.header.frame_id == "base_link"
    # forward in paper body -> +x in base_link; right (v) -> -y; down (w) -> -z
    assert (m.twist.linear.x, m.twist.linear.y, m.twist.linear.z) == (1.0, -0.2, 0.3)
    assert (m.twist.angular.x, m.twist.angular.y, m.twist.angular.z) == (0.1, -0.2, -0.3)
    t, u2, p2 = twist_from_msg(m)
    assert t == 0.5
    np.testing.assert_array_equal(u2, uvw)
    np.testing.assert_array_equal(p2, pqr)
    m.twist.angular.z = float("inf")
    with pytest.raises(MessageError, match="twist.angular"):
        twist_from_msg(m)


def test_euler_round_trip():
    e = np.array([0.1, -0.2, 3.0])
    t, e2 = euler_from_msg(euler_msg(2.0, e))
    assert t == 2.0
    np.testing.assert_array_equal(e2, e)


def _six_markers():
    m = np.array(
        [
            [0.0, -0.06, 0.04],
            [0.06, 0.0, 0.04],
            [0.0, 0.06, 0.04],
            [0.02, 0.0, 0.11],
            [-0.02, 0.0, 0.11],
            [0.0, 0.0, 0.245],
        ]
    )
    m[3] = np.nan  # g4 occluded
    return m


def test_pointcloud_round_trip_world_and_paper():
    m = _six_markers()
    msg = markers_msg(1.5, m, input_frame="world")
    assert (msg.height, msg.width, msg.point_step, msg.row_step) == (1, 6, 16, 96)
    assert not msg.is_dense and msg.header.frame_id == "world"
    t, xyz, ids = markers_from_msg(msg)
    assert t == 1.5
    assert list(ids) == [1, 2, 3, 4, 5, 6]
    np.testing.assert_allclose(xyz, m, atol=1e-7, equal_nan=True)  # float32 on the wire
    # paper input is flipped to world: paper z = -0.245 (up) -> world Z = +0.245
    paper = m * [1, -1, -1]
    _, xyz2, _ = markers_from_msg(markers_msg(1.5, paper, input_frame="paper"))
    np.testing.assert_allclose(xyz2, m, atol=1e-7, equal_nan=True)
    # reordered / partial cloud -> (6,3) by id
    sub = markers_msg(0.0, m[[5, 0]], input_frame="world", ids=np.array([6, 1]))
    _, xs, idx = markers_from_msg(sub)
    full = markers_by_id(xs, idx)
    np.testing.assert_allclose(full[[0, 5]], m[[0, 5]], atol=1e-7)
    assert np.isnan(full[1:5]).all()
    with pytest.raises(MessageError, match="duplicate"):
        markers_by_id(xs, np.array([1, 1]))


def test_pointcloud_layout_independent_numpy_decode():
    """Serialize with rclpy (CDR), deserialize with rosbags' typestore and decode bytes by hand."""
    from rclpy.serialization import serialize_message
    from rosbags.typesys import Stores, get_typestore

    m = _six_markers()
    cdr = serialize_message(markers_msg(2.0, m, input_frame="world"))
    ts = get_typestore(Stores.ROS2_JAZZY)
    dec = ts.deserialize_cdr(cdr, "sensor_msgs/msg/PointCloud2")
    assert [(f.name, f.offset, f.datatype, f.count) for f in dec.fields] == [
        ("x", 0, 7, 1),
        ("y", 4, 7, 1),
        ("z", 8, 7, 1),
        ("id", 12, 2, 1),
    ]
    raw = np.asarray(dec.data, dtype=np.uint8).tobytes()
    rows = np.frombuffer(raw, dtype=np.uint8).reshape(dec.width, dec.point_step)
    xyz = rows[:, :12].copy().view("<f4").reshape(-1, 3)
    np.testing.assert_allclose(xyz, m, atol=1e-7, equal_nan=True)
    assert rows[:, 12].tolist() == [1, 2, 3, 4, 5, 6]
    assert dec.header.stamp.sec == 2 and dec.header.frame_id == "world"


def test_readers_accept_rosbags_messages_and_need_no_ros_import():
    """The readers work on rosbags-deserialized messages; importing them pulls in no ROS message package."""
    import subprocess
    import sys

    code = (
        "import sys; import msg_bridges.conversions, msg_bridges.pointcloud; "
        "bad = [m for m in sys.modules if m.split('.')[0] in "
        "('rclpy', 'sensor_msgs', 'geometry_msgs', 'std_msgs', 'builtin_interfaces', 'rosgraph_msgs')]; "
        "sys.exit(1 if bad else 0)"
    )
    assert subprocess.run([sys.executable, "-c", code], timeout=60).returncode == 0
    from rclpy.serialization import serialize_message
    from rosbags.typesys import Stores, get_typestore
    from sensor_msgs.msg import PointField

    assert (PointField.FLOAT32, PointField.UINT8) == (7, 2)
    ts = get_typestore(Stores.ROS2_JAZZY)
    m = _six_markers()
    dec = ts.deserialize_cdr(serialize_message(markers_msg(2.0, m, input_frame="world")), "sensor_msgs/msg/PointCloud2")
    t, xyz, ids = markers_from_msg(dec)
    assert t == 2.0 and list(ids) == [1, 2, 3, 4, 5, 6]
    np.testing.assert_allclose(xyz, m, atol=1e-7, equal_nan=True)
    pose = ts.deserialize_cdr(
        serialize_message(pose_msg(1.0, np.array([1.0, 2.0, -3.0]), np.array([0.1, 0.2, 0.3]))),
        "geometry_msgs/msg/PoseStamped",
    )
    t, p, e = pose_from_msg(pose)
    np.testing.assert_allclose(p, [1.0, 2.0, -3.0])
    np.testing.assert_allclose(e, [0.1, 0.2, 0.3], atol=1e-9)


def test_pointcloud_validation():
    m = _six_markers()
    with pytest.raises(ValueError, match="inf"):
        markers_msg(0.0, np.full((6, 3), np.inf), input_frame="world")
    with pytest.raises(ValueError, match="input_frame"):
        markers_msg(0.0, m, input_frame="vicon")
    msg = markers_msg(0.0, m, input_frame="world")
    msg.fields[3].datatype = 7
    with pytest.raises(MessageError, match="field 'id'"):
        markers_from_msg(msg)
    msg = markers_msg(0.0, m, input_frame="world")
    msg.data = bytes(msg.data)[:-1]
    with pytest.raises(MessageError, match="bytes"):
        markers_from_msg(msg)
    # a marker with a single NaN coordinate is occluded as a whole
    part = m.copy()
    part[0, 2] = np.nan
    _, xyz, _ = markers_from_msg(markers_msg(0.0, part, input_frame="world"))
    assert np.isnan(xyz[0]).all()
