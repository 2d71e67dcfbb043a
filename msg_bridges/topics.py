"""Topic names and message types of the rotochute ROS 2 interface (CONVENTIONS.md section 4).

Pure python: types are ``pkg/msg/Type`` strings (the rosbag2 / rosbags spelling);
:func:`msg_class` imports the rclpy class on demand.

Added here beyond section 4 (allowed there: "more topics may be added"):

* ``/rotochute/trial_info`` (std_msgs/msg/String, **transient local**, latched): the
  trial metadata as YAML text with the keys of trial.yaml (name, description,
  frame_rate_hz, markers_cm, rotor_markers, internal_mass). A bag holding it loads with
  that marker layout and internal mass (see :mod:`rotochute_sim.trials.bags`).
* for viewers (RViz, Foxglove, PlotJuggler): ``/rotochute/odom`` (nav_msgs/Odometry,
  ``world`` -> ``base_link``), ``/rotochute/vehicle_markers`` (visualization_msgs/MarkerArray:
  cage, cushion, rotor disk, internal mass), ``/rotochute/path`` (nav_msgs/Path of the
  flight), ``/tf`` (tf2_msgs/TFMessage, where tf2_msgs is installed; the recorder writes it
  into every bag), ``/diagnostics`` (diagnostic_msgs/DiagnosticArray).
* ``/rotochute/estimate/euler`` holds roll, pitch, yaw of ``base_link`` in ``world``
  (RPY of the estimated pose's quaternion, frame ``world``); the paper's angles (phi,
  theta, psi of FRD in NED, Eqs. 46-48) are on ``/rotochute/estimate/euler_paper``
  (frame ``paper_ned``).

Names: the constants are the resolved names in the default namespace ``rotochute``;
nodes create their endpoints with :func:`relative` names (``pose``), so a node started
with ``--ros-args -r __ns:=/r1`` publishes ``/r1/pose``. ``/clock``, ``/cmd_vel``, ``/joy``,
``/tf`` and ``/diagnostics`` are global.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "ROTOR_CMD",
    "SERVO_CMD",
    "CMD_VEL",
    "JOY",
    "CLOCK",
    "POSE",
    "TWIST",
    "MARKERS",
    "ROTOR_SPEED",
    "EST_EULER",
    "EST_POSE",
    "EST_TWIST",
    "EST_ROTOR_SPEED",
    "TRIAL_INFO",
    "EST_EULER_PAPER",
    "ODOM",
    "VEHICLE_MARKERS",
    "PATH",
    "TF",
    "DIAGNOSTICS",
    "NAMESPACE",
    "relative",
    "TOPIC_TYPES",
    "LATCHED_TOPICS",
    "DEFAULT_RECORD_TOPICS",
    "GRAPH_TYPED_TOPICS",
    "msg_class",
]

ROTOR_CMD = "/rotochute/rotor_cmd"
SERVO_CMD = "/rotochute/servo_cmd"
CMD_VEL = "/cmd_vel"
JOY = "/joy"
CLOCK = "/clock"
POSE = "/rotochute/pose"
TWIST = "/rotochute/twist"
MARKERS = "/rotochute/markers"
ROTOR_SPEED = "/rotochute/rotor_speed"
EST_EULER = "/rotochute/estimate/euler"
EST_POSE = "/rotochute/estimate/pose"
EST_TWIST = "/rotochute/estimate/twist"
EST_ROTOR_SPEED = "/rotochute/estimate/rotor_speed"
TRIAL_INFO = "/rotochute/trial_info"
EST_EULER_PAPER = "/rotochute/estimate/euler_paper"
ODOM = "/rotochute/odom"
VEHICLE_MARKERS = "/rotochute/vehicle_markers"
PATH = "/rotochute/path"
TF = "/tf"
DIAGNOSTICS = "/diagnostics"
NAMESPACE = "rotochute"


def relative(topic: str) -> str:
    """The name a node in the default namespace uses for ``topic``: '/rotochute/pose' -> 'pose'; global names as is."""
    prefix = f"/{NAMESPACE}/"
    return topic[len(prefix) :] if topic.startswith(prefix) else topic


#: topic -> message type, every topic the project knows.
TOPIC_TYPES: dict[str, str] = {
    ROTOR_CMD: "std_msgs/msg/Float64",
    SERVO_CMD: "std_msgs/msg/Float64",
    CMD_VEL: "geometry_msgs/msg/Twist",
    JOY: "sensor_msgs/msg/Joy",
    CLOCK: "rosgraph_msgs/msg/Clock",
    POSE: "geometry_msgs/msg/PoseStamped",
    TWIST: "geometry_msgs/msg/TwistStamped",
    MARKERS: "sensor_msgs/msg/PointCloud2",
    ROTOR_SPEED: "std_msgs/msg/Float64",
    EST_EULER: "geometry_msgs/msg/Vector3Stamped",
    EST_POSE: "geometry_msgs/msg/PoseStamped",
    EST_TWIST: "geometry_msgs/msg/TwistStamped",
    EST_ROTOR_SPEED: "std_msgs/msg/Float64",
    TRIAL_INFO: "std_msgs/msg/String",
    EST_EULER_PAPER: "geometry_msgs/msg/Vector3Stamped",
    ODOM: "nav_msgs/msg/Odometry",
    VEHICLE_MARKERS: "visualization_msgs/msg/MarkerArray",
    PATH: "nav_msgs/msg/Path",
    TF: "tf2_msgs/msg/TFMessage",
    DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
}

#: topics whose message type is taken from the publishers found on the graph (/cmd_vel: Twist or TwistStamped).
GRAPH_TYPED_TOPICS = frozenset({CMD_VEL})

#: topics published with transient-local durability (subscribe likewise to get the latched message).
LATCHED_TOPICS = frozenset({TRIAL_INFO})

#: what `rotochute record` records without TOPIC arguments: every /rotochute topic, /clock, /cmd_vel, /joy
#: and /diagnostics (/tf is always written: live, or computed from the recorded pose).
#: (not /rotochute/path: it grows with the flight and is the recorded pose again).
DEFAULT_RECORD_TOPICS: tuple[str, ...] = tuple(t for t in TOPIC_TYPES if t.startswith("/rotochute/") and t != PATH) + (
    CLOCK,
    CMD_VEL,
    JOY,
    DIAGNOSTICS,
)


def msg_class(msgtype: str) -> Any:
    """The rclpy message class of a ``pkg/msg/Type`` string (imports the package on demand)."""
    parts = msgtype.split("/")
    if len(parts) != 3 or parts[1] != "msg" or not all(parts):
        raise ValueError(f"message type must look like pkg/msg/Type, got {msgtype!r}")
    try:
        return getattr(importlib.import_module(f"{parts[0]}.msg"), parts[2])
    except (ImportError, AttributeError):
        raise ValueError(
            f"unknown message type {msgtype!r} (package {parts[0]} not installed or has no message {parts[2]})"
        ) from None
