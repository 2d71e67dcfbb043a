"""`rotochute estimator-node`: state estimates from the Vicon markers (paper Eqs. 41-48) as a ROS 2 node.

Node ``rotochute_estimator`` in namespace ``/rotochute`` (relative topics: ``--ros-args -r
__ns:=/r1`` moves them).

In:  /rotochute/markers (PointCloud2, world; ids 1..M in the layout's marker order),
     /rotochute/servo_cmd (Float64, rad: the internal-mass angle used for the mass
     centre; the commanded angle, so while the servo moves the mass centre lags by up
     to ~1 cm), /rotochute/trial_info (latched YAML: marker layout and internal mass at
     the start; without it the default layout and Table 1 internal mass are used).
Out: /rotochute/estimate/euler (Vector3Stamped, frame ``world``: roll, pitch, yaw rad of
     base_link in world, the RPY of the estimated pose's quaternion),
     /rotochute/estimate/euler_paper (Vector3Stamped, frame ``paper_ned``: the paper's
     phi, theta, psi rad of the FRD body in the paper inertial frame, Eqs. 46-48; pitch and
     yaw have the opposite sign of the world RPY), /rotochute/estimate/pose
     (PoseStamped, world), /rotochute/estimate/twist (TwistStamped, base_link: differenced
     markers), /rotochute/estimate/rotor_speed (Float64, rad/s, from g4 and g5). Stamps
     are the marker stamps.

The estimator is :class:`rotochute_sim.sensing.estimator.StreamingEstimator` (causal: backward
second-order differences and a trailing 10-sample average). Nothing is published
before the first frame with a usable pose; an occluded frame republishes the held
estimate. A marker stamp that goes backwards (a restarted simulator) resets the
estimator (warned); malformed clouds are refused (warned, throttled, counted).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from typing import Any

__all__ = ["EstimatorNode", "configure_parser", "run", "main"]


class EstimatorNode:
    """Subscribes to the markers, runs a StreamingEstimator, publishes the estimate topics."""

    def __init__(
        self, context: Any, attitude: str = "lsq", node_name: str = "rotochute_estimator", namespace: str | None = None
    ) -> None:
        """Create the node; ``attitude`` 'lsq' (all body markers) or 'paper' (Eqs. 41-43 from g1, g2, g3)."""
        from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import PointCloud2
        from std_msgs.msg import Float64, String

        from msg_bridges import topics as T
        from rotochute_sim.model.params import load_params
        from rotochute_sim.nodes.ros_env import NAMESPACE
        from rotochute_sim.sensing.markers import MarkerLayout

        P = load_params()
        self.warn_throttle = float(P.get("ros.warn_throttle"))
        self.attitude = attitude
        self.layout = MarkerLayout.default()
        self.d_im = float(P.get("vehicle.internal_mass_d_ref"))
        self.psi_im = float(P.get("vehicle.internal_mass_psi_ref"))
        self._cg_fn = None
        self._new_estimator()
        self.n_rejected = 0
        self.n_published = 0
        self._last_warn: dict[str, float] = {}
        self.node = Node(node_name, context=context, namespace=NAMESPACE if namespace is None else namespace)
        rel = T.relative
        self.pub_euler = self.node.create_publisher(Vector3Stamped, rel(T.EST_EULER), 10)
        self.pub_euler_paper = self.node.create_publisher(Vector3Stamped, rel(T.EST_EULER_PAPER), 10)
        self.pub_pose = self.node.create_publisher(PoseStamped, rel(T.EST_POSE), 10)
        self.pub_twist = self.node.create_publisher(TwistStamped, rel(T.EST_TWIST), 10)
        self.pub_speed = self.node.create_publisher(Float64, rel(T.EST_ROTOR_SPEED), 10)
        self.node.create_subscription(PointCloud2, rel(T.MARKERS), self._on_markers, 100)
        self.node.create_subscription(Float64, rel(T.SERVO_CMD), self._on_servo, 10)
        latched = QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
        )
        self.node.create_subscription(String, rel(T.TRIAL_INFO), self._on_info, latched)

    def _new_estimator(self) -> None:
        from rotochute_sim.sensing.estimator import StreamingEstimator, default_cg_F_fn

        if self._cg_fn is None:
            self._cg_fn = default_cg_F_fn()
        self._t_last: float | None = None
        self._have_valid = False
        self.est = StreamingEstimator(
            self.layout, self._cg_fn, d_im=self.d_im, psi_im=self.psi_im, attitude=self.attitude
        )

    def _warn(self, key: str, msg: str) -> None:
        now = time.monotonic()
        if now - self._last_warn.get(key, -math.inf) >= self.warn_throttle:
            self._last_warn[key] = now
            self.node.get_logger().warning(msg)

    def _on_info(self, msg: Any) -> None:
        import yaml

        from rotochute_sim.errors import TrialError
        from rotochute_sim.sensing.markers import MarkerLayout

        try:
            meta = yaml.safe_load(msg.data)
            if not isinstance(meta, dict):
                raise TrialError("not a YAML mapping")
            if "markers_cm" in meta:
                self.layout = MarkerLayout.from_trial_dict(meta, "/rotochute/trial_info")
            im = meta.get("internal_mass")
            if isinstance(im, dict):
                self.d_im = float(im["d_im_cm"]) * 1e-2
                self.psi_im = math.radians(float(im["psi_im_deg"]))
        except (TrialError, yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
            self.n_rejected += 1
            self._warn("info", f"estimator: /rotochute/trial_info refused ({exc}); keeping the current layout")
            return
        self._new_estimator()
        self.node.get_logger().info(
            f"estimator: layout {', '.join(self.layout.names)}, "
            f"internal mass {self.d_im * 100:.1f} cm at {math.degrees(self.psi_im):.0f} deg"
        )

    def _on_servo(self, msg: Any) -> None:
        v = float(msg.data)
        if math.isfinite(v):
            self.psi_im = v
        else:
            self.n_rejected += 1
            self._warn("servo", f"estimator: non-finite /rotochute/servo_cmd {v} ignored")

    def _on_markers(self, msg: Any) -> None:
        from msg_bridges.conversions import (
            PAPER_FRAME,
            MessageError,
            euler_msg,
            float64_msg,
            pose_msg,
            twist_msg,
            world_rpy,
        )
        from msg_bridges.pointcloud import markers_by_id, markers_from_msg

        try:
            t, xyz, ids = markers_from_msg(msg)
            m = markers_by_id(xyz, ids, len(self.layout.names))
        except MessageError as exc:
            self.n_rejected += 1
            self._warn("markers", f"estimator: {exc}; frame refused")
            return
        if self._t_last is not None and t <= self._t_last:
            self._warn("time", f"estimator: marker stamp {t:.4f} s not after {self._t_last:.4f} s; estimator reset")
            self._new_estimator()
        self._t_last = t
        s = self.est.update(t, m, psi_im=self.psi_im, d_im=self.d_im)
        self._have_valid = self._have_valid or s.valid
        if not self._have_valid:
            return  # nothing measured yet
        self.pub_euler.publish(euler_msg(t, world_rpy(s.euler)))
        self.pub_euler_paper.publish(euler_msg(t, s.euler, frame_id=PAPER_FRAME))
        self.pub_pose.publish(pose_msg(t, s.pos_I, s.euler))
        self.pub_twist.publish(twist_msg(t, s.vel_B, s.omega_B))
        self.pub_speed.publish(float64_msg(s.rotor_speed))
        self.n_published += 1

    def destroy(self) -> None:
        """Destroy the node."""
        self.node.destroy_node()


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Options of `rotochute estimator-node`."""
    parser.add_argument(
        "--attitude",
        choices=("lsq", "paper"),
        default="lsq",
        help="attitude from all body markers (lsq, default) or from g1, g2, g3 by Eqs. 41-43 (paper)",
    )


def run(args: argparse.Namespace) -> int:
    """Run the estimator node until SIGINT/SIGTERM."""
    from rclpy.executors import SingleThreadedExecutor

    from rotochute_sim.nodes.ros_env import ros_session

    with ros_session(getattr(args, "ros_argv", None)) as (ctx, stop):
        node = EstimatorNode(ctx, attitude=args.attitude)
        try:
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(node.node)
            ns = node.node.get_namespace().rstrip("/")
            node.node.get_logger().info(f"estimator-node: {ns}/markers -> {ns}/estimate/*")
            while not stop:
                ex.spin_once(timeout_sec=0.05)
            return 0
        finally:
            node.destroy()


def main(argv: list[str] | None = None) -> int:
    """Console entry point ``estimator_node [--attitude lsq|paper]``."""
    from rotochute_sim.nodes.ros_env import console_main

    return console_main("estimator_node", __doc__, configure_parser, run, argv)


if __name__ == "__main__":
    sys.exit(main())
