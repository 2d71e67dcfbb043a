"""`rotochute sim-node`: the simulator as a ROS 2 node (CONVENTIONS.md section 4).

    rotochute sim-node [--effect E ...] [--set KEY=VALUE ...] [--params YAML ...]
                       [--init K=V,...] [--psi0-deg DEG] [--noise-mm MM] [--occlusion RATE]
                       [--seed N] [--real-time-factor F] [--duration S] [--name NAME]

In:  /rotochute/rotor_cmd (Float64, rad/s), /rotochute/servo_cmd (Float64, rad). Every
     command goes through the Futaba link (:class:`rotochute_sim.radio.FutabaLink`:
     14 ms frames, 2048 steps, 28 ms latency, 1 s throttle failsafe), stamped with the
     simulation time at which it arrived; the link's output drives the model.
Out: /clock (simulation time, from 0 after settling on the ground) and
     /rotochute/markers (PointCloud2, world, Vicon noise/occlusion) at the Vicon frame
     rate (params/vicon.yaml, 500 Hz); /rotochute/pose (true mass-centre pose, world),
     /rotochute/twist (true body velocities, base_link), /rotochute/rotor_speed (rad/s)
     at ros.state_publish_rate (100 Hz); /rotochute/trial_info (latched YAML: marker
     layout, internal mass at the start, frame rate), so a bag of the run loads as a
     trial (:mod:`rotochute_sim.bagio`).

Pacing: ros.real_time_factor simulated seconds per wall second (0 = as fast as
possible; commands are then taken between frames only). The model is the project's
(``build_model`` with the given overlays, sets and effects; a hidden effect here is what
`rotochute demo` later diagnoses). The run stops at ``--duration`` (simulated s), on
SIGINT/SIGTERM (exit 0) or when the model diverges (error logged, exit 1).
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from typing import Any

import numpy as np

from rotochute_sim.errors import UserError

__all__ = ["SimNode", "configure_parser", "run", "main"]


class SimNode:
    """Steps a Simulator behind a FutabaLink and publishes its state; ``step_frame()`` advances one Vicon frame."""

    def __init__(self, context: Any, model: Any, *, init: Any = None, psi0: float | None = None,
                 noise_m: float | None = None, occlusion: float | None = None, seed: int = 0,
                 name: str = "ros-sim", node_name: str = "rotochute_sim") -> None:
        """Settle the model on the ground (or start at ``init``) with psi_IM ``psi0`` (rad); create the node."""
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from geometry_msgs.msg import PoseStamped, TwistStamped
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import PointCloud2
        from std_msgs.msg import Float64, String

        from msg_bridges import topics as T
        from rotochute_sim import dynamics as dyn
        from rotochute_sim.bagio import trial_info_yaml
        from rotochute_sim.markers import MarkerLayout, load_vicon_defaults
        from rotochute_sim.radio import FutabaLink, load_radio_params
        from rotochute_sim.simulator import Simulator
        from rotochute_sim.trials import InternalMass

        self.model = model
        P = model.params
        vicon = load_vicon_defaults()
        self.rate_hz = float(vicon["frame_rate"])
        self.noise_m = float(vicon["noise_sigma"] if noise_m is None else noise_m)
        self.occlusion = float(vicon["occlusion_rate"] if occlusion is None else occlusion)
        if not (math.isfinite(self.noise_m) and self.noise_m >= 0):
            raise UserError(f"sim-node: marker noise must be >= 0 m, got {self.noise_m}")
        if not 0.0 <= self.occlusion <= 1.0:
            raise UserError(f"sim-node: occlusion rate must be in [0, 1], got {self.occlusion}")
        self.warn_throttle = float(P.get("ros.warn_throttle"))
        self.layout = MarkerLayout.default()
        self._dyn = dyn
        self.sim = Simulator(model, settle=False)
        if init is not None:
            self.sim.reset(init)
        else:
            self.sim.reset_on_ground(psi_im=psi0, settle=True)
        psi_start = float(self.sim.a[dyn.A_PSI])
        self.frame_steps = int(round(1.0 / (self.rate_hz * self.sim.dt)))
        if self.frame_steps < 1 or abs(self.frame_steps * self.sim.dt * self.rate_hz - 1.0) > 1e-6:
            raise UserError(f"sim-node: the Vicon frame period {1e3 / self.rate_hz:g} ms is not a multiple of the "
                            f"integrator step {self.sim.dt * 1e3:g} ms (params/vicon.yaml frame_rate, "
                            f"params/integrator.yaml dt)")
        self.state_every = max(int(round(self.rate_hz / float(P.get("ros.state_publish_rate")))), 1)
        self.rng = np.random.default_rng(seed)
        self._last_warn: dict[str, float] = {}
        self.link = FutabaLink(load_radio_params(P), servo_initial=psi_start, on_warning=self._warn)
        self.failsafe = True
        self.frames = 0
        self._cg_cache: dict[float, np.ndarray] = {}

        self.node = Node(node_name, context=context)
        self.pub_clock = self.node.create_publisher(Clock, T.CLOCK, 10)
        self.pub_pose = self.node.create_publisher(PoseStamped, T.POSE, 10)
        self.pub_twist = self.node.create_publisher(TwistStamped, T.TWIST, 10)
        self.pub_markers = self.node.create_publisher(PointCloud2, T.MARKERS, 10)
        self.pub_speed = self.node.create_publisher(Float64, T.ROTOR_SPEED, 10)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub_info = self.node.create_publisher(String, T.TRIAL_INFO, latched)
        d_im = float(P.get("vehicle.internal_mass_d_ref"))
        self.pub_info.publish(String(data=trial_info_yaml(
            name, f"ROS run of sim_node (effects: {[repr(e) for e in model.effects] or 'none'})",
            self.rate_hz, self.layout, InternalMass(d_im, psi_start))))
        self.node.create_subscription(Float64, T.ROTOR_CMD, lambda m: self._on_cmd("rotor", m), 100)
        self.node.create_subscription(Float64, T.SERVO_CMD, lambda m: self._on_cmd("servo", m), 100)
        self.publish_state(markers=True, state=True)

    # -- helpers -----------------------------------------------------------------------
    def _warn(self, key: str, msg: str) -> None:
        now = time.monotonic()
        if now - self._last_warn.get(key, -math.inf) >= self.warn_throttle:
            self._last_warn[key] = now
            self.node.get_logger().warning(msg)

    def _on_cmd(self, channel: str, msg: Any) -> None:
        from rotochute_sim.errors import CommandError
        try:
            self.link.command(self.sim.t, **{channel: float(msg.data)})
        except CommandError as exc:
            self._warn(f"cmd_{channel}", str(exc))

    def _cg_F(self, psi: float) -> np.ndarray:
        key = round(psi, 9)
        cg = self._cg_cache.get(key)
        if cg is None:
            if len(self._cg_cache) > 4096:
                self._cg_cache.clear()
            cg = self._cg_cache[key] = np.asarray(self.model.mass_properties(psi).cg_F, dtype=float)
        return cg

    # -- stepping ----------------------------------------------------------------------
    def step_frame(self) -> None:
        """Advance one Vicon frame, the link output applied at each of its frame arrivals; publish."""
        sim, link, dt = self.sim, self.link, self.sim.dt
        left = self.frame_steps
        while left > 0:
            rotor, servo, fs = link.output(sim.t + 1e-9)
            if fs != self.failsafe:
                if fs and link.has_command:
                    self._warn("failsafe", f"radio failsafe at t={sim.t:.3f} s: no rotor command for more than "
                                           f"{link.params.failsafe_time:g} s; motor off")
                elif not fs:
                    self.node.get_logger().info(f"radio link active at t={sim.t:.3f} s")
                self.failsafe = fs
            sim.set_commands(rotor, servo)
            tk = link.frame_time(sim.t + 1e-9)
            p = link.params
            nxt = (p.frame_phase + p.latency if tk is None else tk + p.frame_period + p.latency)
            n = min(left, max(int(math.ceil((nxt - sim.t) / dt - 1e-9)), 1))
            sim.advance(n)
            left -= n
        self.frames += 1
        self.link.forget_before(sim.t)
        self.publish_state(markers=True, state=self.frames % self.state_every == 0)

    def publish_state(self, markers: bool = True, state: bool = True) -> None:
        """Publish /clock, and the markers and/or the true state at the current simulation time."""
        from msg_bridges.conversions import clock_msg, float64_msg, pose_msg, twist_msg
        from msg_bridges.pointcloud import markers_msg
        from rotochute_sim.frames import T_IB
        from rotochute_sim.markers import add_vicon_noise, marker_positions_world

        dyn, sim = self._dyn, self.sim
        t = sim.t
        x, a = sim.x, sim.a
        self.pub_clock.publish(clock_msg(t))
        if markers:
            m = marker_positions_world(x[0:3], T_IB(x[3:6]), self._cg_F(float(a[dyn.A_PSI])),
                                       float(a[dyn.A_PHASE]), self.layout)
            m = add_vicon_noise(m, self.noise_m, self.occlusion, rng=self.rng)
            self.pub_markers.publish(markers_msg(t, m, input_frame="world"))
        if state:
            self.pub_pose.publish(pose_msg(t, x[0:3], x[3:6]))
            self.pub_twist.publish(twist_msg(t, x[6:9], x[9:12]))
            self.pub_speed.publish(float64_msg(float(a[dyn.A_OMEGA])))

    def destroy(self) -> None:
        """Destroy the node."""
        self.node.destroy_node()


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Options of `rotochute sim-node`."""
    parser.add_argument("--effect", action="append", default=[], metavar="E",
                        help="an effect: library name[:k=v,...] or file.py:Class[:k=v,...] (repeatable)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="change one parameter (repeatable)")
    parser.add_argument("--params", action="append", default=[], metavar="YAML", help="parameter overlay file (repeatable)")
    parser.add_argument("--init", metavar="K=V,...", default=None,
                        help="initial condition (as rotochute simulate --init); default: settled on the ground")
    parser.add_argument("--psi0-deg", type=float, default=None, help="internal-mass angle at the start, deg (default Table 1: 180)")
    parser.add_argument("--noise-mm", type=float, default=None, help="marker noise per axis, mm (default params/vicon.yaml)")
    parser.add_argument("--occlusion", type=float, default=None, help="marker occlusion probability 0..1 (default params/vicon.yaml)")
    parser.add_argument("--seed", type=int, default=0, help="random seed of the marker noise (default 0)")
    parser.add_argument("--real-time-factor", type=float, default=None, metavar="F",
                        help="simulated s per wall s, 0 = as fast as possible (default params/ros.yaml)")
    parser.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S simulated seconds")
    parser.add_argument("--name", default="ros-sim", help="trial name published on /rotochute/trial_info")


def run(args: argparse.Namespace) -> int:
    """Run the simulator node until --duration, SIGINT/SIGTERM (0) or divergence (1)."""
    from rotochute_sim.errors import ModelDiverged
    from rotochute_sim.model import InitialCondition, build_model

    model = build_model(overlays=args.params, sets=args.set, effects=args.effect)
    init = InitialCondition.parse(args.init) if args.init else None
    psi0 = None if args.psi0_deg is None else math.radians(args.psi0_deg)
    if psi0 is not None and not (math.isfinite(psi0) and abs(psi0) <= math.pi + 1e-9):
        raise UserError(f"--psi0-deg must be within +-180 deg, got {args.psi0_deg}")
    if init is not None and psi0 is not None:
        import dataclasses
        init = dataclasses.replace(init, psi_im=psi0)
    rtf = float(model.params.get("ros.real_time_factor") if args.real_time_factor is None else args.real_time_factor)
    if not (math.isfinite(rtf) and rtf >= 0):
        raise UserError(f"--real-time-factor must be >= 0, got {rtf}")
    if args.duration is not None and not args.duration > 0:
        raise UserError(f"--duration must be > 0 s, got {args.duration}")
    from rclpy.executors import SingleThreadedExecutor

    from rotochute_sim.nodes.ros_env import ros_session

    with ros_session() as (ctx, stop):
        node = SimNode(ctx, model, init=init, psi0=psi0,
                       noise_m=None if args.noise_mm is None else args.noise_mm * 1e-3,
                       occlusion=args.occlusion, seed=args.seed, name=args.name)
        log = node.node.get_logger()
        try:
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(node.node)
            log.info(f"sim-node: running at real-time factor {rtf:g}, markers at {node.rate_hz:g} Hz, "
                     f"effects {[repr(e) for e in model.effects] or 'none'}")
            frame_dt = 1.0 / node.rate_hz
            wall0, sim0 = time.monotonic(), node.sim.t
            while not stop and (args.duration is None or node.sim.t < args.duration - 1e-9):
                if rtf > 0:
                    due = wall0 + (node.sim.t + frame_dt - sim0) / rtf
                    wait = due - time.monotonic()
                    if wait > 0:
                        ex.spin_once(timeout_sec=min(wait, 0.05))
                        continue
                ex.spin_once(timeout_sec=0.0)
                try:
                    node.step_frame()
                except ModelDiverged as exc:
                    log.error(f"sim-node: the model diverged {exc}; stopping")
                    return 1
            log.info(f"sim-node: stopped at t={node.sim.t:.3f} s")
            return 0
        finally:
            node.destroy()


def main(argv: list[str] | None = None) -> int:
    """Console entry point ``sim_node [options]``."""
    parser = argparse.ArgumentParser(prog="sim_node", description=__doc__.splitlines()[0])
    configure_parser(parser)
    args = parser.parse_args(argv)
    try:
        return run(args)
    except UserError as exc:
        print(f"sim_node: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
