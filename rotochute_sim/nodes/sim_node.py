"""`rotochute sim-node`: the simulator as a ROS 2 node (CONVENTIONS.md section 4).

    rotochute sim-node [--effect E ...] [--set KEY=VALUE ...] [--params YAML ...] [--world mismatch[:E...]]
                       [--init K=V,...] [--psi0-deg DEG] [--noise-mm MM] [--occlusion RATE]
                       [--seed N] [--real-time-factor F] [--duration S] [--name NAME]

In:  /rotochute/rotor_cmd (Float64, rad/s), /rotochute/servo_cmd (Float64, rad). Every
     command goes through the Futaba link (:class:`rotochute_sim.sensing.radio.FutabaLink`:
     14 ms frames, 2048 steps, 28 ms latency, 1 s throttle failsafe), stamped with the
     simulation time at which it arrived; the link's output drives the model.
Out: /clock (simulation time, from 0 after settling on the ground) and
     /rotochute/markers (PointCloud2, world, Vicon noise/occlusion) at the Vicon frame
     rate (params/vicon.yaml, 500 Hz); /rotochute/pose (true mass-centre pose, world),
     /rotochute/twist (true body velocities, base_link), /rotochute/rotor_speed (rad/s)
     at ros.state_publish_rate (100 Hz); /rotochute/trial_info (latched YAML: marker
     layout, internal mass at the start, frame rate), so a bag of the run loads as a
     trial (:mod:`rotochute_sim.trials.bags`).

Pacing: ros.real_time_factor simulated seconds per wall second (0 = as fast as
possible; commands are then taken between frames only). The simulated vehicle is the
project's model (``build_model`` with the given overlays, sets and effects), or with
``--world mismatch[:effect:k=v,...]`` an independent world (rotochute_sim.worlds, stepped
the same way) with hidden effects: what `rotochute demo` later diagnoses. The run stops at ``--duration`` (simulated s), on
SIGINT/SIGTERM (exit 0) or when the model diverges (error logged, exit 1).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from typing import Any

import numpy as np

from rotochute_sim.errors import ModelDiverged, UserError

__all__ = ["SimNode", "TickPacer", "run_paced", "configure_parser", "run", "main"]


class SimNode:
    """Steps a Simulator behind a FutabaLink and publishes its state; ``step_frame()`` advances one Vicon frame."""

    def __init__(
        self,
        context: Any,
        model: Any,
        *,
        init: Any = None,
        psi0: float | None = None,
        noise_m: float | None = None,
        occlusion: float | None = None,
        seed: int = 0,
        name: str = "ros-sim",
        node_name: str = "rotochute_sim",
        overrides: dict[str, float | None] | None = None,
        world: Any = None,
    ) -> None:
        """Settle the model (or ``world``, a rotochute_sim.worlds world) on the ground (or start at ``init``) with psi_IM ``psi0`` (rad); create the node."""
        from geometry_msgs.msg import PoseStamped, TwistStamped
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import PointCloud2
        from std_msgs.msg import Float64, String

        from msg_bridges import topics as T
        from rotochute_sim.model import dynamics as dyn
        from rotochute_sim.model.simulator import Simulator
        from rotochute_sim.sensing.markers import MarkerLayout, load_vicon_defaults
        from rotochute_sim.sensing.radio import FutabaLink, load_radio_params
        from rotochute_sim.trials.bags import trial_info_yaml
        from rotochute_sim.trials.format import InternalMass

        self.model = model
        self.world = world
        if world is not None:
            from rotochute_sim.model.params import load_params

            P = load_params()  # ros, vicon and radio settings; the vehicle is the world's
        else:
            P = model.params
        vicon = load_vicon_defaults()
        self.node = Node(node_name, context=context)
        # ROS parameters, declared up front; defaults from params/*.yaml, CLI options override
        defaults = {
            "physics_rate_hz": float(P.get("ros.physics_rate")),
            "marker_rate_hz": float(vicon["frame_rate"]),
            "state_rate_hz": float(P.get("ros.state_publish_rate")),
            "real_time_factor": float(P.get("ros.real_time_factor")),
            "marker_noise_m": float(vicon["noise_sigma"] if noise_m is None else noise_m),
            "occlusion_rate": float(vicon["occlusion_rate"] if occlusion is None else occlusion),
        }
        defaults.update({k: float(v) for k, v in (overrides or {}).items() if v is not None})
        pv = {k: self.node.declare_parameter(k, v).value for k, v in defaults.items()}
        self.params_used = pv
        for key in ("physics_rate_hz", "marker_rate_hz", "state_rate_hz"):
            if not (isinstance(pv[key], (int, float)) and math.isfinite(pv[key]) and pv[key] > 0):
                raise UserError(f"sim-node: parameter '{key}' must be a positive rate in Hz, got {pv[key]!r}")
        for key in ("marker_rate_hz", "state_rate_hz"):
            ratio = pv["physics_rate_hz"] / pv[key]
            if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
                raise UserError(
                    f"sim-node: parameter '{key}' ({pv[key]:g} Hz) must divide 'physics_rate_hz' "
                    f"({pv['physics_rate_hz']:g} Hz) a whole number of times"
                )
        if not (math.isfinite(pv["real_time_factor"]) and pv["real_time_factor"] >= 0):
            raise UserError(
                f"sim-node: parameter 'real_time_factor' must be >= 0 (0 = as fast as possible), got {pv['real_time_factor']}"
            )
        if not (math.isfinite(pv["marker_noise_m"]) and pv["marker_noise_m"] >= 0):
            raise UserError(f"sim-node: parameter 'marker_noise_m' must be >= 0 m, got {pv['marker_noise_m']}")
        if not 0.0 <= pv["occlusion_rate"] <= 1.0:
            raise UserError(f"sim-node: parameter 'occlusion_rate' must be in [0, 1], got {pv['occlusion_rate']}")
        self.physics_rate = float(pv["physics_rate_hz"])
        self.rate_hz = float(pv["marker_rate_hz"])
        self.real_time_factor = float(pv["real_time_factor"])
        self.noise_m = float(pv["marker_noise_m"])
        self.occlusion = float(pv["occlusion_rate"])
        self.warn_throttle = float(P.get("ros.warn_throttle"))
        self.layout = MarkerLayout.default()
        self._dyn = dyn
        # one physics tick = 1/physics_rate s in substeps no longer than integrator.dt
        tick = 1.0 / self.physics_rate
        self.substeps = max(int(math.ceil(tick / (world or model).dt - 1e-9)), 1)
        if world is not None:
            world.dt = tick / self.substeps
            self.sim = world
        else:
            self.sim = Simulator(model, dt=tick / self.substeps, settle=False)
        if init is not None:
            self.sim.reset(init)
        else:
            self.sim.reset_on_ground(psi_im=psi0, settle=True)
        psi_start = float(self.sim.a[dyn.A_PSI])
        self.marker_every = int(round(self.physics_rate / self.rate_hz))  # ticks per Vicon frame
        self.state_every = int(round(self.physics_rate / pv["state_rate_hz"]))  # ticks per pose/twist
        self.ticks = 0
        self.diverged: str | None = None
        self.rng = np.random.default_rng(seed)
        self._last_warn: dict[str, float] = {}
        self.link = FutabaLink(load_radio_params(P), servo_initial=psi_start, on_warning=self._warn)
        self.failsafe = True
        self.frames = 0
        self._cg_cache: dict[float, np.ndarray] = {}

        self.pub_clock = self.node.create_publisher(Clock, T.CLOCK, 10)
        self.pub_pose = self.node.create_publisher(PoseStamped, T.POSE, 10)
        self.pub_twist = self.node.create_publisher(TwistStamped, T.TWIST, 10)
        self.pub_markers = self.node.create_publisher(PointCloud2, T.MARKERS, 10)
        self.pub_speed = self.node.create_publisher(Float64, T.ROTOR_SPEED, 10)
        latched = QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
        )
        self.pub_info = self.node.create_publisher(String, T.TRIAL_INFO, latched)
        d_im = float(P.get("vehicle.internal_mass_d_ref"))
        self.pub_info.publish(
            String(
                data=trial_info_yaml(
                    name,
                    f"ROS run of sim_node ({self.vehicle_text})",
                    self.rate_hz,
                    self.layout,
                    InternalMass(d_im, psi_start),
                )
            )
        )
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

    @property
    def vehicle_text(self) -> str:
        """What is simulated, for logs and trial_info: the model's effects or the world."""
        if self.world is not None:
            return f"world: {self.world!r}"
        return f"effects: {[repr(e) for e in self.model.effects] or 'none'}"

    def _cg_F(self, psi: float) -> np.ndarray:
        key = round(psi, 9)
        cg = self._cg_cache.get(key)
        if cg is None:
            if len(self._cg_cache) > 4096:
                self._cg_cache.clear()
            src = self.world.cg_F_at(psi) if self.world is not None else self.model.mass_properties(psi).cg_F
            cg = self._cg_cache[key] = np.asarray(src, dtype=float)
        return cg

    # -- stepping ----------------------------------------------------------------------
    def step_tick(self) -> None:
        """Advance one physics tick (1/physics_rate_hz s) with the radio link's output; publish what is due."""
        if self.diverged:
            return  # stopped stepping; the node keeps answering
        sim, link = self.sim, self.link
        rotor, servo, fs = link.output(sim.t + 1e-9)
        if fs != self.failsafe:
            if fs and link.has_command:
                self._warn(
                    "failsafe",
                    f"radio failsafe at t={sim.t:.3f} s: no rotor command for more than "
                    f"{link.params.failsafe_time:g} s; motor off",
                )
            elif not fs:
                self.node.get_logger().info(f"radio link active at t={sim.t:.3f} s")
            self.failsafe = fs
        sim.set_commands(rotor, servo)
        try:
            sim.advance(self.substeps)
        except ModelDiverged as exc:
            self.diverged = str(exc)
            self.node.get_logger().error(
                f"sim-node: the model diverged {exc}; stepping stopped, the node keeps "
                f"running (restart it to fly again)"
            )
            return
        self.ticks += 1
        self.link.forget_before(sim.t)
        marker_due = self.ticks % self.marker_every == 0
        state_due = self.ticks % self.state_every == 0
        if marker_due or state_due:
            self.publish_state(markers=marker_due, state=state_due)

    def step_frame(self) -> None:
        """Advance to the next Vicon frame (one or more physics ticks)."""
        for _ in range(self.marker_every - self.ticks % self.marker_every):
            self.step_tick()

    def publish_state(self, markers: bool = True, state: bool = True) -> None:
        """Publish /clock, and the markers and/or the true state at the current simulation time."""
        from msg_bridges.conversions import clock_msg, float64_msg, pose_msg, twist_msg
        from msg_bridges.pointcloud import markers_msg
        from rotochute_sim.model.frames import T_IB
        from rotochute_sim.sensing.markers import add_vicon_noise, marker_positions_world

        dyn, sim = self._dyn, self.sim
        t = sim.t
        x, a = sim.x, sim.a
        self.pub_clock.publish(clock_msg(t))
        if markers:
            m = marker_positions_world(
                x[0:3], T_IB(x[3:6]), self._cg_F(float(a[dyn.A_PSI])), float(a[dyn.A_PHASE]), self.layout
            )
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
    parser.add_argument(
        "--effect",
        action="append",
        default=[],
        metavar="E",
        help="an effect: library name[:k=v,...] or file.py:Class[:k=v,...] (repeatable)",
    )
    parser.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="change one parameter (repeatable)"
    )
    parser.add_argument(
        "--params", action="append", default=[], metavar="YAML", help="parameter overlay file (repeatable)"
    )
    parser.add_argument(
        "--init",
        metavar="K=V,...",
        default=None,
        help="initial condition (as rotochute simulate --init); default: settled on the ground",
    )
    parser.add_argument(
        "--psi0-deg", type=float, default=None, help="internal-mass angle at the start, deg (default Table 1: 180)"
    )
    parser.add_argument(
        "--noise-mm", type=float, default=None, help="marker noise per axis, mm (default params/vicon.yaml)"
    )
    parser.add_argument(
        "--occlusion", type=float, default=None, help="marker occlusion probability 0..1 (default params/vicon.yaml)"
    )
    parser.add_argument("--seed", type=int, default=0, help="random seed of the marker noise (default 0)")
    parser.add_argument(
        "--real-time-factor",
        type=float,
        default=None,
        metavar="F",
        help="simulated s per wall s, 0 = as fast as possible (ROS parameter real_time_factor; default params/ros.yaml)",
    )
    parser.add_argument(
        "--physics-rate",
        type=float,
        default=None,
        metavar="HZ",
        help="physics tick rate (ROS parameter physics_rate_hz; default params/ros.yaml, 1000 Hz)",
    )
    parser.add_argument(
        "--ros-args",
        nargs=argparse.REMAINDER,
        default=None,
        help="ROS arguments, e.g. --ros-args -p marker_rate_hz:=250.0",
    )
    parser.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S simulated seconds")
    parser.add_argument("--name", default="ros-sim", help="trial name published on /rotochute/trial_info")
    parser.add_argument(
        "--world",
        default=None,
        metavar="mismatch[:E[:k=v,...],...]",
        help="simulate an independent world (rotochute_sim.worlds) with hidden effects instead of the model",
    )


def run(args: argparse.Namespace) -> int:
    """Run the simulator node until --duration, SIGINT/SIGTERM (0) or divergence (1)."""
    from rotochute_sim.model.vehicle import InitialCondition, build_model

    world = None
    if args.world is not None:
        from rotochute_sim.worlds.mismatch import MismatchWorld, parse_world_spec

        if args.effect or args.set or args.params:
            raise UserError("sim-node --world: --effect, --set and --params change the model; give effects in --world")
        world = MismatchWorld(effects=parse_world_spec(args.world)[1], seed=args.seed)
        model = None
    else:
        model = build_model(overlays=args.params, sets=args.set, effects=args.effect)
    init = InitialCondition.parse(args.init) if args.init else None
    psi0 = None if args.psi0_deg is None else math.radians(args.psi0_deg)
    if psi0 is not None and not (math.isfinite(psi0) and abs(psi0) <= math.pi + 1e-9):
        raise UserError(f"--psi0-deg must be within +-180 deg, got {args.psi0_deg}")
    if init is not None and psi0 is not None:
        import dataclasses

        init = dataclasses.replace(init, psi_im=psi0)
    if args.duration is not None and not args.duration > 0:
        raise UserError(f"--duration must be > 0 s, got {args.duration}")
    from rclpy.executors import SingleThreadedExecutor

    from rotochute_sim.nodes.ros_env import ros_session

    with ros_session(["--ros-args", *args.ros_args] if args.ros_args else None) as (ctx, stop):
        node = SimNode(
            ctx,
            model,
            init=init,
            psi0=psi0,
            noise_m=None if args.noise_mm is None else args.noise_mm * 1e-3,
            occlusion=args.occlusion,
            seed=args.seed,
            name=args.name,
            overrides={"real_time_factor": args.real_time_factor, "physics_rate_hz": args.physics_rate},
            world=world,
        )
        log = node.node.get_logger()
        try:
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(node.node)
            log.info(
                f"sim-node: physics {node.physics_rate:g} Hz ({node.substeps} x {node.sim.dt * 1e3:g} ms), "
                f"markers {node.rate_hz:g} Hz, real-time factor {node.real_time_factor:g}, {node.vehicle_text}"
            )
            run_paced(node, ex, args.duration, stop)
            if node.diverged:  # keep answering, no crash loop: spin until stopped
                while not stop:
                    ex.spin_once(timeout_sec=0.1)
                return 1
            log.info(f"sim-node: stopped at t={node.sim.t:.3f} s")
            return 0
        finally:
            node.destroy()


def run_paced(node: SimNode, ex: Any, duration: float | None, stop: Any = False) -> TickPacer:
    """Step the node at its physics rate times its real-time factor until duration (sim s), stop or divergence."""
    pace = TickPacer(node.physics_rate, node.real_time_factor)
    while not stop and (duration is None or node.sim.t < duration - 1e-9) and not node.diverged:
        wait = pace.wait()
        if wait > 1.5e-3:  # time to spare: serve callbacks, waking ~1 ms before the tick is due
            ex.spin_once(timeout_sec=min(wait - 1e-3, 0.05))
            continue
        if wait > 0:
            time.sleep(wait)  # finer than the executor's wait
        node.step_tick()
        pace.ticked()
        if node.ticks % 2 == 0 or not node.real_time_factor:
            ex.spin_once(timeout_sec=0.0)  # commands are served at least every 2 ticks
    return pace


class TickPacer:
    """Wall-clock pacing of fixed ticks at ``rate`` Hz times a real-time factor (0: no pacing); records lateness."""

    def __init__(self, rate: float, real_time_factor: float) -> None:
        """Start the schedule now."""
        self.period = 1.0 / (rate * real_time_factor) if real_time_factor > 0 else 0.0
        self.t0 = time.perf_counter()
        self.n = 0
        self.lateness: list[float] = []

    def wait(self) -> float:
        """Seconds until the next tick is due (<= 0: due now)."""
        return self.t0 + self.n * self.period - time.perf_counter() if self.period else 0.0

    def ticked(self) -> None:
        """Count a tick; keep its lateness against the schedule (s)."""
        if self.period:
            self.lateness.append(time.perf_counter() - (self.t0 + self.n * self.period))
            if len(self.lateness) > 100000:
                del self.lateness[:50000]
        self.n += 1


def main(argv: list[str] | None = None) -> int:
    """Console entry point ``sim_node [options]``."""
    from rotochute_sim.nodes.ros_env import console_main

    return console_main("sim_node", __doc__, configure_parser, run, argv)


if __name__ == "__main__":
    sys.exit(main())
