"""Model arrays <-> ROS messages: stamps, scalars, clock, pose, twist, Euler angles.

The only place (with :mod:`msg_bridges.pointcloud`) where frames, units and message
fields meet (CONVENTIONS.md sections 1 and 4):

* model positions are paper inertial (x range, y cross range, z **down**) in m;
  messages carry ``world`` (X = x, Y = -y, Z = -z, up) in m;
* model attitude is the paper Euler set (phi, theta, psi), rad, 3-2-1, ``T_IB``; pose
  messages carry the orientation of ``base_link`` (FLU) in ``world``;
* model body velocities are paper body (u, v, w) m/s and (p, q, r) rad/s (FRD); twist
  messages carry them in ``base_link`` (FLU): (u, -v, -w), (p, -q, -r);
* simulation time in s <-> ``builtin_interfaces/Time`` (sec, nanosec), >= 0.

Incoming messages are validated: a non-finite number or a malformed field raises
:class:`MessageError` naming the message and the field (``what`` says where it came
from, e.g. the topic).

The ``*_from_msg`` readers only read attributes, so they accept rclpy messages and the
ones rosbags deserializes alike; message types are imported inside the builders, so
that :mod:`rotochute_sim.trials.bags` can use the readers without ROS installed.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from rotochute_sim.errors import UserError
from rotochute_sim.model import frames

if TYPE_CHECKING:  # message types are imported lazily by the builders
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64

__all__ = [
    "MessageError",
    "WORLD_FRAME",
    "BODY_FRAME",
    "stamp_parts",
    "stamp_from_seconds",
    "seconds_from_stamp",
    "clock_msg",
    "seconds_from_clock",
    "float64_msg",
    "float_from_msg",
    "pose_msg",
    "pose_from_msg",
    "twist_msg",
    "twist_from_msg",
    "euler_msg",
    "euler_from_msg",
    "PAPER_FRAME",
    "world_rpy",
    "world_pose",
    "odometry_msg",
    "transform_msg",
    "diagnostic_array_msg",
]

WORLD_FRAME = "world"
BODY_FRAME = "base_link"
PAPER_FRAME = "paper_ned"  # frame id of the paper's Euler angles (FRD body in the NED-like paper inertial frame)
_QUAT_NORM_TOL = 1e-3  # -, accepted |‖q‖ - 1| of an incoming orientation


class MessageError(UserError):
    """An incoming ROS message is malformed or carries a non-finite number (names message and field)."""


def _finite_vec(v: np.ndarray, n: int, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, got {a}")
    return a


def _check_finite(values: tuple[float, ...], what: str, field: str) -> None:
    if not all(math.isfinite(x) for x in values):
        raise MessageError(f"{what}: field {field} is not finite: {values}")


# -- time -------------------------------------------------------------------------
def stamp_parts(t: float) -> tuple[int, int]:
    """(sec, nanosec) of a time t (s, finite, >= 0), rounded to 1 ns."""
    t = float(t)
    if not math.isfinite(t) or t < 0.0:
        raise ValueError(f"stamp time must be finite and >= 0 s, got {t}")
    ns = int(round(t * 1e9))
    sec, nsec = divmod(ns, 1_000_000_000)
    if sec > 2**31 - 1:
        raise ValueError(f"stamp time {t} s exceeds int32 seconds")
    return sec, nsec


def stamp_from_seconds(t: float) -> Time:
    """builtin_interfaces/Time of a simulation time t (s, finite, >= 0), rounded to 1 ns."""
    from builtin_interfaces.msg import Time

    sec, nsec = stamp_parts(t)
    return Time(sec=sec, nanosec=nsec)


def seconds_from_stamp(stamp: Any) -> float:
    """Time in s of a builtin_interfaces/Time (sec + nanosec * 1e-9)."""
    return stamp.sec + stamp.nanosec * 1e-9


def clock_msg(t: float) -> Clock:
    """rosgraph_msgs/Clock holding simulation time t (s)."""
    from rosgraph_msgs.msg import Clock

    return Clock(clock=stamp_from_seconds(t))


def seconds_from_clock(msg: Any) -> float:
    """Simulation time in s of a /clock message."""
    return seconds_from_stamp(msg.clock)


# -- scalars ----------------------------------------------------------------------
def float64_msg(x: float) -> Float64:
    """std_msgs/Float64 of a scalar in SI (rad/s, rad, ...); non-finite values are refused (ValueError)."""
    from std_msgs.msg import Float64

    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"refusing to publish a non-finite Float64 ({x})")
    return Float64(data=x)


def float_from_msg(msg: Any, what: str = "Float64", allow_nonfinite: bool = False) -> float:
    """The value of a std_msgs/Float64 (SI); non-finite raises MessageError unless ``allow_nonfinite``."""
    x = float(msg.data)
    if not allow_nonfinite:
        _check_finite((x,), what, "data")
    return x


# -- pose -------------------------------------------------------------------------
def pose_msg(
    t: float,
    position_paper: np.ndarray,
    euler: np.ndarray,
    frame_id: str = WORLD_FRAME,
    world: tuple[np.ndarray, np.ndarray] | None = None,
) -> PoseStamped:
    """PoseStamped in ``world`` of a mass-centre position (paper inertial, m) and paper Euler angles (rad).

    ``world``: the same pose as :func:`world_pose` gives it, when the caller has it already.
    """
    from geometry_msgs.msg import PoseStamped

    pos, q = world if world is not None else world_pose(position_paper, euler)
    msg = PoseStamped()
    msg.header.stamp = stamp_from_seconds(t)
    msg.header.frame_id = frame_id
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(c) for c in pos)
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = (float(c) for c in q)
    return msg


def pose_from_msg(msg: Any, what: str = "PoseStamped") -> tuple[float, np.ndarray, np.ndarray]:
    """(t s, mass-centre position paper inertial m, paper Euler angles rad) from a PoseStamped in ``world``."""
    p, o = msg.pose.position, msg.pose.orientation
    _check_finite((p.x, p.y, p.z), what, "pose.position")
    q = np.array([o.x, o.y, o.z, o.w], dtype=float)
    _check_finite(tuple(q), what, "pose.orientation")
    n = float(np.linalg.norm(q))
    if abs(n - 1.0) > _QUAT_NORM_TOL:
        raise MessageError(f"{what}: pose.orientation is not a unit quaternion (norm {n:.6g})")
    if msg.header.frame_id not in ("", WORLD_FRAME):
        raise MessageError(f"{what}: header.frame_id is '{msg.header.frame_id}', expected '{WORLD_FRAME}'")
    pos_paper = frames.world_to_paper(np.array([p.x, p.y, p.z]))
    euler = frames.euler_from_T_IB(frames.T_IB_from_quat_world(q))
    return seconds_from_stamp(msg.header.stamp), pos_paper, euler


# -- twist ------------------------------------------------------------------------
def twist_msg(t: float, uvw: np.ndarray, pqr: np.ndarray, frame_id: str = BODY_FRAME) -> TwistStamped:
    """TwistStamped in ``base_link`` (FLU) of paper body velocities (u, v, w) m/s and rates (p, q, r) rad/s."""
    from geometry_msgs.msg import TwistStamped

    lin = frames.paper_body_to_base_link(_finite_vec(uvw, 3, "uvw"))
    ang = frames.paper_body_to_base_link(_finite_vec(pqr, 3, "pqr"))
    msg = TwistStamped()
    msg.header.stamp = stamp_from_seconds(t)
    msg.header.frame_id = frame_id
    msg.twist.linear.x, msg.twist.linear.y, msg.twist.linear.z = (float(c) for c in lin)
    msg.twist.angular.x, msg.twist.angular.y, msg.twist.angular.z = (float(c) for c in ang)
    return msg


def twist_from_msg(msg: Any, what: str = "TwistStamped") -> tuple[float, np.ndarray, np.ndarray]:
    """(t s, paper body (u, v, w) m/s, paper body (p, q, r) rad/s) from a TwistStamped in ``base_link``."""
    lin, ang = msg.twist.linear, msg.twist.angular
    _check_finite((lin.x, lin.y, lin.z), what, "twist.linear")
    _check_finite((ang.x, ang.y, ang.z), what, "twist.angular")
    if msg.header.frame_id not in ("", BODY_FRAME):
        raise MessageError(f"{what}: header.frame_id is '{msg.header.frame_id}', expected '{BODY_FRAME}'")
    uvw = frames.base_link_to_paper_body(np.array([lin.x, lin.y, lin.z]))
    pqr = frames.base_link_to_paper_body(np.array([ang.x, ang.y, ang.z]))
    return seconds_from_stamp(msg.header.stamp), uvw, pqr


# -- Euler angles -----------------------------------------------------------------
def euler_msg(t: float, euler: np.ndarray, frame_id: str = WORLD_FRAME) -> Vector3Stamped:
    """Vector3Stamped (x, y, z) = three angles in rad as given, in ``frame_id``.

    The estimator publishes the world RPY (:func:`world_rpy`) with frame ``world`` and the
    paper's angles (phi, theta, psi, Eqs. 46-48) with frame :data:`PAPER_FRAME`.
    """
    from geometry_msgs.msg import Vector3Stamped

    e = _finite_vec(euler, 3, "euler")
    msg = Vector3Stamped()
    msg.header.stamp = stamp_from_seconds(t)
    msg.header.frame_id = frame_id
    msg.vector.x, msg.vector.y, msg.vector.z = (float(c) for c in e)
    return msg


def euler_from_msg(msg: Any, what: str = "Vector3Stamped") -> tuple[float, np.ndarray]:
    """(t s, the three angles rad) from a Vector3Stamped (their meaning is the header's frame; see :func:`euler_msg`)."""
    v = msg.vector
    _check_finite((v.x, v.y, v.z), what, "vector")
    return seconds_from_stamp(msg.header.stamp), np.array([v.x, v.y, v.z])


def world_rpy(euler: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (rad, Z-Y-X) of ``base_link`` in ``world`` for paper Euler angles (rad): the pose quaternion's RPY."""
    from scipy.spatial.transform import Rotation

    q = frames.quat_world_from_T_IB(frames.T_IB(_finite_vec(euler, 3, "euler")))
    yaw, pitch, roll = Rotation.from_quat(q).as_euler("ZYX")
    return np.array([roll, pitch, yaw])


# -- viewers: odometry, TF, path --------------------------------------------------
def world_pose(position_paper: np.ndarray, euler: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(position in world m, quaternion x, y, z, w of base_link in world) of a paper position and Euler angles."""
    pos = frames.paper_to_world(_finite_vec(position_paper, 3, "position_paper"))
    return pos, frames.quat_world_from_T_IB(frames.T_IB(_finite_vec(euler, 3, "euler")))


def odometry_msg(
    t: float,
    position_paper: np.ndarray,
    euler: np.ndarray,
    uvw: np.ndarray,
    pqr: np.ndarray,
    pose_var: tuple[float, float] = (0.0, 0.0),
    twist_var: tuple[float, float] = (0.0, 0.0),
    world: tuple[np.ndarray, np.ndarray] | None = None,
) -> Any:
    """nav_msgs/Odometry world -> base_link (pose in world, twist in base_link) with diagonal covariances.

    ``pose_var`` = (position m^2, angle rad^2) and ``twist_var`` = (velocity (m/s)^2, rate (rad/s)^2)
    fill the diagonals of the 6x6 covariances (0 = exact, e.g. the simulator's true state).
    """
    from nav_msgs.msg import Odometry

    pos, q = world if world is not None else world_pose(position_paper, euler)
    lin = frames.paper_body_to_base_link(_finite_vec(uvw, 3, "uvw"))
    ang = frames.paper_body_to_base_link(_finite_vec(pqr, 3, "pqr"))
    msg = Odometry()
    msg.header.stamp = stamp_from_seconds(t)
    msg.header.frame_id = WORLD_FRAME
    msg.child_frame_id = BODY_FRAME
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z = (float(c) for c in pos)
    o.x, o.y, o.z, o.w = (float(c) for c in q)
    tw = msg.twist.twist
    tw.linear.x, tw.linear.y, tw.linear.z = (float(c) for c in lin)
    tw.angular.x, tw.angular.y, tw.angular.z = (float(c) for c in ang)
    msg.pose.covariance = _diag6(*pose_var)
    msg.twist.covariance = _diag6(*twist_var)
    return msg


def _diag6(v_lin: float, v_ang: float) -> np.ndarray:
    if not (math.isfinite(v_lin) and math.isfinite(v_ang) and v_lin >= 0 and v_ang >= 0):
        raise ValueError(f"covariances must be finite and >= 0, got {v_lin}, {v_ang}")
    return np.diag([v_lin] * 3 + [v_ang] * 3).astype(float).ravel()


def transform_msg(
    t: float,
    position_paper: np.ndarray,
    euler: np.ndarray,
    parent: str = WORLD_FRAME,
    child: str = BODY_FRAME,
    world: tuple[np.ndarray, np.ndarray] | None = None,
) -> Any:
    """geometry_msgs/TransformStamped ``parent`` (world) -> ``child`` (base_link) of a mass-centre pose."""
    from geometry_msgs.msg import TransformStamped

    pos, q = world if world is not None else world_pose(position_paper, euler)
    msg = TransformStamped()
    msg.header.stamp = stamp_from_seconds(t)
    msg.header.frame_id = parent
    msg.child_frame_id = child
    tr, ro = msg.transform.translation, msg.transform.rotation
    tr.x, tr.y, tr.z = (float(c) for c in pos)
    ro.x, ro.y, ro.z, ro.w = (float(c) for c in q)
    return msg


def diagnostic_array_msg(
    t: float, name: str, level: int, message: str, values: dict[str, Any], hardware_id: str
) -> Any:
    """diagnostic_msgs/DiagnosticArray with one status (level 0 OK, 1 WARN, 2 ERROR) and its key/values as text."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    st = DiagnosticStatus(level=bytes([int(level)]), name=name, message=message, hardware_id=hardware_id)
    st.values = [
        KeyValue(key=str(k), value=(f"{v:.6g}" if isinstance(v, float) else str(v))) for k, v in values.items()
    ]
    msg = DiagnosticArray(status=[st])
    msg.header.stamp = stamp_from_seconds(t)
    return msg
