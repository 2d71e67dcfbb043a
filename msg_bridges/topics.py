"""Topic names and message types of the rotochute ROS 2 interface (CONVENTIONS.md section 4).

Pure python: types are ``pkg/msg/Type`` strings (the rosbag2 / rosbags spelling);
:func:`msg_class` imports the rclpy class on demand.

Added here beyond section 4 (allowed there: "more topics may be added"):

* ``/rotochute/trial_info`` (std_msgs/msg/String, **transient local**, latched): the
  trial metadata as YAML text with the keys of trial.yaml (name, description,
  frame_rate_hz, markers_cm, rotor_markers, internal_mass). A bag holding it loads with
  that marker layout and internal mass (see :mod:`rotochute_sim.trials.bags`).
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
    "TOPIC_TYPES",
    "LATCHED_TOPICS",
    "DEFAULT_RECORD_TOPICS",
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
}

#: topics published with transient-local durability (subscribe likewise to get the latched message).
LATCHED_TOPICS = frozenset({TRIAL_INFO})

#: what `rotochute record` records without TOPIC arguments: every /rotochute topic and /clock.
DEFAULT_RECORD_TOPICS: tuple[str, ...] = tuple(t for t in TOPIC_TYPES if t.startswith("/rotochute/")) + (CLOCK,)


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
