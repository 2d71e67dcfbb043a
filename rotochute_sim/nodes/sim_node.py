"""`rotochute sim-node`: the simulator as a ROS 2 node (docs/CONVENTIONS.md section 4).

    rotochute sim-node [--effect E ...] [--set KEY=VALUE ...] [--params YAML ...] [--world WORLD[:E...]]
                       [--init K=V,...] [--psi0-deg DEG] [--noise-mm MM] [--occlusion RATE]
                       [--seed N] [--real-time-factor F] [--duration S] [--name NAME]
                       [--ros-args -r __ns:=/r1 -p marker_rate_hz:=250.0 ...]

Node ``rotochute_sim`` in namespace ``/rotochute`` (``-r __ns:=/r1`` moves it and every
relative topic below; ``/clock``, ``/tf`` and ``/diagnostics`` are global).

In:  rotor_cmd (Float64, rad/s), servo_cmd (Float64, rad). Every command goes through
     the Futaba link (:class:`rotochute_sim.sensing.radio.FutabaLink`: 14 ms frames,
     2048 steps, 28 ms latency, 1 s throttle failsafe), stamped with the simulation time
     at which it arrived; the link's output drives the model. A non-finite command is
     refused (warned, throttled, counted in /diagnostics).
Out: /clock (simulation time, from 0 after settling on the ground) and markers
     (PointCloud2, world, Vicon noise/occlusion) at ``marker_rate_hz`` (params/vicon.yaml,
     500 Hz); pose (true mass-centre pose, world), twist (true body velocities,
     base_link), odom (nav_msgs/Odometry world -> base_link, the true state: covariance
     0), rotor_speed (rad/s) and, where tf2_msgs is installed, /tf (world -> base_link)
     at ``state_rate_hz`` (100 Hz); vehicle_markers (MarkerArray: cage, cushion, rotor
     disk, internal mass) and path (nav_msgs/Path of the flight, the last
     ros.path_length poses) at ``viewer_rate_hz`` (10 Hz); trial_info (latched YAML:
     marker layout, internal mass at the start, frame rate), so a bag of the run loads
     as a trial (:mod:`rotochute_sim.trials.bags`); /diagnostics (1 Hz wall time:
     achieved physics rate, real-time factor, tick lateness p99, time not caught up (a stall
     is caught up for at most MAX_CATCH_UP_S, the rest dropped), commands refused).
Services: ``~/reset`` (std_srvs/Trigger: back to rest on the ground, springs settled, motor
     off; simulation time keeps running forward), ``~/pause`` (std_srvs/SetBool: true
     stops physics and /clock, false resumes).
Parameters (descriptors with ranges; ``ros2 param describe``): ``physics_rate_hz`` (read
     only), ``marker_rate_hz``, ``state_rate_hz``, ``viewer_rate_hz`` (live, when they
     divide the physics rate), ``real_time_factor``, ``marker_noise_m``, ``occlusion_rate``
     (live). A change that cannot take effect is refused with the reason.

Pacing: real_time_factor simulated seconds per wall second (0 = as fast as possible,
publishing everything; commands are then served every few ticks). The simulated vehicle
is the project's model (``build_model`` with the given overlays, sets and effects), or
with ``--world WORLD[:effect:k=v,...]`` an independent world (rotochute_sim.worlds: mismatch, second_build, third_build;
stepped the same way) with hidden effects: what `rotochute demo` later diagnoses. The run stops at ``--duration``
(simulated s), on SIGINT/SIGTERM (exit 0) or when the model diverges (error logged,
exit 1).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from typing import Any

import numpy as np

from rotochute_sim.errors import ModelDiverged, UserError

__all__ = ["MAX_CATCH_UP_S", "SimNode", "TickPacer", "run_paced", "configure_parser", "run", "main"]


SPIN_EVERY_FAST = 10  # ticks between executor turns at real_time_factor 0 (10 ms of simulated time)

# ROS parameter -> (description, lower, upper, read_only); ranges are checked by rclpy, divisibility here
PARAMETERS: dict[str, tuple[str, float, float, bool]] = {
    "physics_rate_hz": (
        "physics tick rate, Hz; each tick in substeps <= integrator.dt (fixed at start)",
        1.0,
        1e5,
        True,
    ),
    "marker_rate_hz": ("rate of markers and /clock, Hz; must divide physics_rate_hz", 0.001, 1e5, False),
    "state_rate_hz": (
        "rate of pose, twist, odom, rotor_speed, /tf, Hz; must divide physics_rate_hz",
        0.001,
        1e5,
        False,
    ),
    "viewer_rate_hz": ("rate of vehicle_markers and path, Hz; must divide physics_rate_hz", 0.001, 1e5, False),
    "real_time_factor": ("simulated s per wall s (0 = as fast as possible)", 0.0, 1000.0, False),
    "marker_noise_m": ("Vicon marker noise per axis, m", 0.0, 0.1, False),
    "occlusion_rate": ("probability that a marker is occluded in a frame", 0.0, 1.0, False),
}
RATE_PARAMETERS = ("marker_rate_hz", "state_rate_hz", "viewer_rate_hz")


def check_parameters(pv: dict[str, Any]) -> str | None:
    """The reason a set of sim-node parameter values cannot be used, or None."""
    for key in ("physics_rate_hz", *RATE_PARAMETERS):
        v = pv[key]
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            return f"parameter '{key}' must be a positive rate in Hz, got {v!r}"
    for key in RATE_PARAMETERS:
        ratio = pv["physics_rate_hz"] / pv[key]
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            return (
                f"parameter '{key}' ({pv[key]:g} Hz) must divide 'physics_rate_hz' "
                f"({pv['physics_rate_hz']:g} Hz) a whole number of times"
            )
    if not (math.isfinite(pv["real_time_factor"]) and pv["real_time_factor"] >= 0):
        return f"parameter 'real_time_factor' must be >= 0 (0 = as fast as possible), got {pv['real_time_factor']}"
    if not (math.isfinite(pv["marker_noise_m"]) and pv["marker_noise_m"] >= 0):
        return f"parameter 'marker_noise_m' must be >= 0 m, got {pv['marker_noise_m']}"
    if not 0.0 <= pv["occlusion_rate"] <= 1.0:
        return f"parameter 'occlusion_rate' must be in [0, 1], got {pv['occlusion_rate']}"
    return None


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
        namespace: str | None = None,
        overrides: dict[str, float | None] | None = None,
        world: Any = None,
    ) -> None:
        """Settle the model (or ``world``, a rotochute_sim.worlds world) on the ground (or start at ``init``) with psi_IM ``psi0`` (rad); create the node."""
        from geometry_msgs.msg import PoseStamped, TwistStamped
        from nav_msgs.msg import Odometry, Path
        from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
        from rclpy.clock import Clock as RosClock
        from rclpy.clock import ClockType
        from rclpy.exceptions import ParameterException
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import PointCloud2
        from std_msgs.msg import Float64, String
        from std_srvs.srv import SetBool, Trigger
        from visualization_msgs.msg import MarkerArray

        from msg_bridges import topics as T
        from msg_bridges.vehicle_markers import VehicleShape
        from rotochute_sim.model import dynamics as dyn
        from rotochute_sim.model.simulator import Simulator
        from rotochute_sim.nodes.ros_env import NAMESPACE
        from rotochute_sim.sensing.markers import MarkerLayout, load_vicon_defaults
        from rotochute_sim.trials.bags import trial_info_yaml
        from rotochute_sim.trials.format import InternalMass

        self.model = model
        self.world = world
        if world is not None:
            from rotochute_sim.model.params import load_params

            P = load_params()  # ros, vicon and radio settings; the vehicle is the world's
        else:
            P = model.params
        self.params = P
        vicon = load_vicon_defaults()
        self.node = Node(node_name, context=context, namespace=NAMESPACE if namespace is None else namespace)
        # ROS parameters, declared up front; defaults from params/*.yaml, CLI options override
        defaults = {
            "physics_rate_hz": float(P.get("ros.physics_rate")),
            "marker_rate_hz": float(vicon["frame_rate"]),
            "state_rate_hz": float(P.get("ros.state_publish_rate")),
            "viewer_rate_hz": float(P.get("ros.viewer_rate")),
            "real_time_factor": float(P.get("ros.real_time_factor")),
            "marker_noise_m": float(vicon["noise_sigma"] if noise_m is None else noise_m),
            "occlusion_rate": float(vicon["occlusion_rate"] if occlusion is None else occlusion),
        }
        defaults.update({k: float(v) for k, v in (overrides or {}).items() if v is not None})
        pv: dict[str, Any] = {}
        for key, value in defaults.items():
            text, lo, hi, ro = PARAMETERS[key]
            desc = ParameterDescriptor(
                description=text,
                read_only=ro,
                floating_point_range=[FloatingPointRange(from_value=lo, to_value=hi, step=0.0)],
            )
            try:
                pv[key] = self.node.declare_parameter(key, value, desc).value
            except ParameterException as exc:
                self.node.destroy_node()
                raise UserError(f"sim-node: parameter '{key}': {exc}") from None
        reason = check_parameters(pv)
        if reason:
            self.node.destroy_node()
            raise UserError(f"sim-node: {reason}")
        self.params_used = pv
        self.physics_rate = float(pv["physics_rate_hz"])
        self.real_time_factor = float(pv["real_time_factor"])
        self.noise_m = float(pv["marker_noise_m"])
        self.occlusion = float(pv["occlusion_rate"])
        self._set_rates(pv)
        self.warn_throttle = float(P.get("ros.warn_throttle"))
        self.path_length = int(P.get("ros.path_length"))
        self.layout = MarkerLayout.default()
        self.shape = VehicleShape.from_params(P)
        self._dyn = dyn
        from msg_bridges import conversions as C
        from msg_bridges.pointcloud import markers_msg
        from msg_bridges.vehicle_markers import vehicle_marker_array
        from rotochute_sim.model.frames import T_IB
        from rotochute_sim.sensing.markers import add_vicon_noise, marker_positions_world

        # the builders publish_state uses, looked up once (it runs at the Vicon rate)
        self._conv = (
            C.clock_msg,
            C.float64_msg,
            C.odometry_msg,
            C.pose_msg,
            C.transform_msg,
            C.twist_msg,
            C.world_pose,
        )
        self._conv2 = (markers_msg, vehicle_marker_array, T_IB, add_vicon_noise, marker_positions_world)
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
        self.psi_start = float(self.sim.a[dyn.A_PSI])
        self._settled: tuple[np.ndarray, np.ndarray] | None = None if init is not None else self.sim.state()
        self.t_base = 0.0  # simulation time before the last reset (s): published time = t_base + sim.t
        self.ticks = 0
        self.diverged: str | None = None
        self.paused = False
        self.repace = False  # the pacing schedule must restart (rate changed, pause, reset)
        self.pacer: TickPacer | None = None
        self.rng = np.random.default_rng(seed)
        self._last_warn: dict[str, float] = {}
        self.commands_received = 0
        self.commands_refused = 0
        self._new_link()
        self.frames = 0
        self._cg_cache: dict[float, np.ndarray] = {}
        self._path: list[Any] = []
        self._diag_last = (time.perf_counter(), 0, 0.0, 0)  # wall s, ticks, sim s, lateness samples

        rel = T.relative
        self.pub_clock = self.node.create_publisher(Clock, T.CLOCK, 10)
        self.pub_pose = self.node.create_publisher(PoseStamped, rel(T.POSE), 10)
        self.pub_twist = self.node.create_publisher(TwistStamped, rel(T.TWIST), 10)
        self.pub_odom = self.node.create_publisher(Odometry, rel(T.ODOM), 10)
        self.pub_markers = self.node.create_publisher(PointCloud2, rel(T.MARKERS), 10)
        self.pub_speed = self.node.create_publisher(Float64, rel(T.ROTOR_SPEED), 10)
        self.pub_vehicle = self.node.create_publisher(MarkerArray, rel(T.VEHICLE_MARKERS), 10)
        self.pub_path = self.node.create_publisher(Path, rel(T.PATH), 1)
        self._Path = Path
        try:  # live TF where tf2_msgs is installed (a full ROS install); the recorder writes /tf into bags anyway
            from tf2_msgs.msg import TFMessage

            self._TFMessage = TFMessage
            self.pub_tf = self.node.create_publisher(TFMessage, T.TF, 100)
        except ImportError:
            self._TFMessage, self.pub_tf = None, None
        from diagnostic_msgs.msg import DiagnosticArray

        self.pub_diag = self.node.create_publisher(DiagnosticArray, T.DIAGNOSTICS, 10)
        latched = QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
        )
        self.pub_info = self.node.create_publisher(String, rel(T.TRIAL_INFO), latched)
        d_im = float(P.get("vehicle.internal_mass_d_ref"))
        self._info = lambda: String(
            data=trial_info_yaml(
                name,
                f"ROS run of sim_node ({self.vehicle_text})",
                self.rate_hz,
                self.layout,
                InternalMass(d_im, self.psi_start),
            )
        )
        self.pub_info.publish(self._info())
        self.node.create_subscription(Float64, rel(T.ROTOR_CMD), lambda m: self._on_cmd("rotor", m), 10)
        self.node.create_subscription(Float64, rel(T.SERVO_CMD), lambda m: self._on_cmd("servo", m), 10)
        self.node.create_service(Trigger, "~/reset", self._srv_reset)
        self.node.create_service(SetBool, "~/pause", self._srv_pause)
        self.node.add_on_set_parameters_callback(self._on_set_parameters)
        steady = RosClock(clock_type=ClockType.STEADY_TIME)
        self.node.create_timer(1.0, self.publish_diagnostics, clock=steady)
        self.publish_state(markers=True, state=True, viewer=True)

    # -- helpers -----------------------------------------------------------------------
    def now(self) -> float:
        """Simulation time (s) as published: monotonic across resets."""
        return self.t_base + self.sim.t

    def _set_rates(self, pv: dict[str, Any]) -> None:
        self.rate_hz = float(pv["marker_rate_hz"])
        self.marker_every = int(round(self.physics_rate / self.rate_hz))  # ticks per Vicon frame
        self.state_every = int(round(self.physics_rate / pv["state_rate_hz"]))  # ticks per pose/twist
        self.viewer_every = int(round(self.physics_rate / pv["viewer_rate_hz"]))  # ticks per marker array

    def _new_link(self) -> None:
        from rotochute_sim.sensing.radio import FutabaLink, load_radio_params

        self.link = FutabaLink(load_radio_params(self.params), servo_initial=self.psi_start, on_warning=self._warn)
        self.failsafe = True
        self._link_rejected = 0

    def _warn(self, key: str, msg: str) -> None:
        now = time.monotonic()
        if now - self._last_warn.get(key, -math.inf) >= self.warn_throttle:
            self._last_warn[key] = now
            self.node.get_logger().warning(msg)

    def _on_cmd(self, channel: str, msg: Any) -> None:
        from rotochute_sim.errors import CommandError

        self.commands_received += 1
        before = self.link.n_rejected
        try:
            self.link.command(self.sim.t, **{channel: float(msg.data)})
        except CommandError as exc:
            self.commands_refused += 1
            self._warn(f"cmd_{channel}", str(exc))
            return
        self.commands_refused += self.link.n_rejected - before

    def _on_set_parameters(self, params: list) -> Any:
        """Apply what can change live (rates that divide the physics rate, pacing, marker noise); refuse the rest."""
        from rcl_interfaces.msg import SetParametersResult

        proposed = dict(self.params_used)
        for p in params:
            if p.name in proposed:
                proposed[p.name] = p.value
        reason = check_parameters(proposed)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        changed = {k for k in proposed if proposed[k] != self.params_used[k]}
        self.params_used = proposed
        self.noise_m = float(proposed["marker_noise_m"])
        self.occlusion = float(proposed["occlusion_rate"])
        if "real_time_factor" in changed:
            self.real_time_factor = float(proposed["real_time_factor"])
            self.repace = True
        self._set_rates(proposed)
        if "marker_rate_hz" in changed:
            self.pub_info.publish(self._info())
        if changed:
            self.node.get_logger().info(
                "sim-node: " + ", ".join(f"{k} = {proposed[k]:g}" for k in sorted(changed)) + " (live)"
            )
        return SetParametersResult(successful=True)

    def reset(self) -> None:
        """Back to rest on the ground (springs settled), motor off, link fresh; simulation time keeps running."""
        self.t_base += self.sim.t
        if self._settled is None:  # started in the air (--init): settle once, keep it for the next resets
            self.sim.reset_on_ground(psi_im=self.psi_start, settle=True)
            self._settled = self.sim.state()
        else:
            self.sim.reset_on_ground(psi_im=self.psi_start, settle=False)
            self.sim.set_state(*self._settled, t=0.0)
        self.diverged = None
        self._new_link()
        self._path.clear()
        self.repace = True
        self.publish_state(markers=True, state=True, viewer=True)

    def _srv_reset(self, request: Any, response: Any) -> Any:
        self.reset()
        response.success = True
        response.message = f"reset to rest on the ground at t={self.now():.3f} s (motor off)"
        self.node.get_logger().info(f"sim-node: {response.message}")
        return response

    def _srv_pause(self, request: Any, response: Any) -> Any:
        was, self.paused = self.paused, bool(request.data)
        self.repace = True
        response.success = True
        response.message = f"{'paused' if self.paused else 'running'} at t={self.now():.3f} s" + (
            "" if was != self.paused else " (unchanged)"
        )
        self.node.get_logger().info(f"sim-node: {response.message}")
        return response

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
                    f"radio failsafe at t={self.now():.3f} s: no rotor command for more than "
                    f"{link.params.failsafe_time:g} s; motor off",
                )
            elif not fs:
                self.node.get_logger().info(f"radio link active at t={self.now():.3f} s")
            self.failsafe = fs
        sim.set_commands(rotor, servo)
        try:
            sim.advance(self.substeps)
        except ModelDiverged as exc:
            self.diverged = str(exc)
            self.node.get_logger().error(
                f"sim-node: the model diverged {exc}; stepping stopped, the node keeps "
                f"running (call ~/reset or restart it to fly again)"
            )
            return
        self.ticks += 1
        self.link.forget_before(sim.t)
        marker_due = self.ticks % self.marker_every == 0
        state_due = self.ticks % self.state_every == 0
        viewer_due = self.ticks % self.viewer_every == 0
        if marker_due or state_due or viewer_due:
            self.publish_state(markers=marker_due, state=state_due, viewer=viewer_due)

    def step_frame(self) -> None:
        """Advance to the next Vicon frame (one or more physics ticks)."""
        for _ in range(self.marker_every - self.ticks % self.marker_every):
            self.step_tick()

    def publish_state(self, markers: bool = True, state: bool = True, viewer: bool = False) -> None:
        """Publish /clock, and the markers, the true state and/or the viewer topics at the current simulation time."""
        clock_msg, float64_msg, odometry_msg, pose_msg, transform_msg, twist_msg, world_pose = self._conv
        markers_msg, vehicle_marker_array, T_IB, add_vicon_noise, marker_positions_world = self._conv2
        dyn, sim = self._dyn, self.sim
        t = self.now()
        x, a = sim.x, sim.a
        self.pub_clock.publish(clock_msg(t))
        if markers:
            m = marker_positions_world(
                x[0:3], T_IB(x[3:6]), self._cg_F(float(a[dyn.A_PSI])), float(a[dyn.A_PHASE]), self.layout
            )
            m = add_vicon_noise(m, self.noise_m, self.occlusion, rng=self.rng)
            self.pub_markers.publish(markers_msg(t, m, input_frame="world"))
        w = world_pose(x[0:3], x[3:6]) if (state or viewer) else None  # one quaternion for every message
        if state:
            self.pub_pose.publish(pose_msg(t, x[0:3], x[3:6], world=w))
            self.pub_twist.publish(twist_msg(t, x[6:9], x[9:12]))
            self.pub_odom.publish(odometry_msg(t, x[0:3], x[3:6], x[6:9], x[9:12], world=w))
            self.pub_speed.publish(float64_msg(float(a[dyn.A_OMEGA])))
            if self.pub_tf is not None:
                self.pub_tf.publish(self._TFMessage(transforms=[transform_msg(t, x[0:3], x[3:6], world=w)]))
        if viewer:
            Path = self._Path
            psi = float(a[dyn.A_PSI])
            self.pub_vehicle.publish(vehicle_marker_array(t, x[0:3], x[3:6], self._cg_F(psi), psi, self.shape, world=w))
            self._path.append(pose_msg(t, x[0:3], x[3:6], world=w))
            del self._path[: -self.path_length]
            msg = Path(poses=list(self._path))
            msg.header = self._path[-1].header
            self.pub_path.publish(msg)

    def diagnostics(self) -> dict[str, Any]:
        """Achieved physics rate (Hz), real-time factor, tick lateness p99 (ms) since the last call, and counters."""
        wall0, ticks0, sim0, _ = self._diag_last
        wall = time.perf_counter()
        dt = max(wall - wall0, 1e-9)
        n = self.ticks - ticks0
        late = self.pacer.lateness[-n:] if (self.pacer is not None and n > 0) else []
        self._diag_last = (wall, self.ticks, self.now(), 0)
        return {
            "physics rate achieved (Hz)": (self.ticks - ticks0) / dt,
            "physics rate target (Hz)": self.physics_rate * self.real_time_factor,
            "real-time factor achieved": (self.now() - sim0) / dt,
            "real-time factor target": self.real_time_factor,
            "tick lateness p99 (ms)": float(np.percentile(late, 99) * 1e3) if len(late) else 0.0,
            "time not caught up (s)": self.pacer.dropped_s if self.pacer is not None else 0.0,
            "commands received": self.commands_received,
            "commands refused": self.commands_refused,
            "simulation time (s)": self.now(),
            "paused": self.paused,
            "diverged": self.diverged or "no",
        }

    def publish_diagnostics(self) -> None:
        """Publish one DiagnosticArray on /diagnostics (OK, WARN when behind real time, ERROR when diverged)."""
        from msg_bridges.conversions import diagnostic_array_msg

        d = self.diagnostics()
        target = d["real-time factor target"]
        if self.diverged:
            level, text = 2, f"model diverged {self.diverged}"
        elif self.paused:
            level, text = 0, "paused"
        elif target > 0 and d["real-time factor achieved"] < 0.9 * target:
            level, text = 1, f"behind schedule: {d['real-time factor achieved']:.2f}x of {target:g}x"
        else:
            level, text = 0, "running"
        self.pub_diag.publish(
            diagnostic_array_msg(
                self.now(), f"{self.node.get_fully_qualified_name()}: physics", level, text, d, "rotochute_sim"
            )
        )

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
    parser.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S simulated seconds")
    parser.add_argument("--name", default="ros-sim", help="trial name published on /rotochute/trial_info")
    parser.add_argument(
        "--world",
        default=None,
        metavar="WORLD[:E[:k=v,...],...]",
        help="simulate an independent world (rotochute_sim.worlds) with hidden effects instead of the model",
    )


def run(args: argparse.Namespace) -> int:
    """Run the simulator node until --duration, SIGINT/SIGTERM (0) or divergence (1)."""
    from rotochute_sim.model.vehicle import InitialCondition, build_model

    world = None
    if args.world is not None:
        from rotochute_sim.worlds.mismatch import MismatchWorld

        if args.effect or args.set or args.params:
            raise UserError("sim-node --world: --effect, --set and --params change the model; give effects in --world")
        world = MismatchWorld.from_spec(args.world, seed=args.seed)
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

    with ros_session(getattr(args, "ros_argv", None)) as (ctx, stop):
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
    """Step the node at its physics rate times its real-time factor until duration (sim s), stop or divergence.

    Ticks come first: callbacks (commands, services, parameters, the diagnostics timer)
    are served in the time to spare before the next tick, and at least every 2 ticks
    (every SPIN_EVERY_FAST ticks at real-time factor 0). A command flood is therefore
    served as fast as the spare time allows; the rest waits in (and is dropped from) the
    subscription's bounded queue, never delaying the physics.
    """
    pace = node.pacer = TickPacer(node.physics_rate, node.real_time_factor)
    while not stop and (duration is None or node.now() < duration - 1e-9) and not node.diverged:
        if node.repace or node.paused:
            if node.paused:
                ex.spin_once(timeout_sec=0.05)
            if not node.paused:  # (re)start the schedule from now: no catching up after a pause or change
                node.repace = False
                pace = node.pacer = TickPacer(
                    node.physics_rate, node.real_time_factor, keep=pace.lateness, dropped_s=pace.dropped_s
                )
            continue
        wait = pace.wait()
        if wait > 4e-4:  # time to spare: serve callbacks, waking ~0.3 ms before the tick is due
            ex.spin_once(timeout_sec=min(wait - 3e-4, 0.05))
            continue
        if wait > 0:
            time.sleep(wait)  # finer than the executor's wait
        node.step_tick()
        pace.ticked()
        if node.ticks % (2 if node.real_time_factor else SPIN_EVERY_FAST) == 0:
            ex.spin_once(timeout_sec=0.0)
    return pace


#: wall time (s) the pacer catches up after a stall, ticking back to back; a longer stall's rest is dropped
#: (counted in the diagnostics' "time not caught up (s)"), so the physics never runs faster than asked by more
#: than this over any stretch and a stalled machine does not answer with a burst of seconds of simulation
MAX_CATCH_UP_S = 0.05


class TickPacer:
    """Wall-clock pacing of fixed ticks at ``rate`` Hz times a real-time factor (0: no pacing); records lateness."""

    def __init__(
        self, rate: float, real_time_factor: float, keep: list[float] | None = None, dropped_s: float = 0.0
    ) -> None:
        """Start the schedule now (``keep``, ``dropped_s``: lateness samples and time not caught up of a previous
        schedule to continue)."""
        self.period = 1.0 / (rate * real_time_factor) if real_time_factor > 0 else 0.0
        self.t0 = time.perf_counter()
        self.n = 0
        self.lateness: list[float] = keep if keep is not None else []
        self.dropped_s = dropped_s

    def wait(self) -> float:
        """Seconds until the next tick is due (<= 0: due now; never more than MAX_CATCH_UP_S behind)."""
        if not self.period:
            return 0.0
        w = self.t0 + self.n * self.period - time.perf_counter()
        if w < -MAX_CATCH_UP_S:  # a stall: catch up MAX_CATCH_UP_S of it, drop the rest
            self.t0 += -w - MAX_CATCH_UP_S
            self.dropped_s += -w - MAX_CATCH_UP_S
            w = -MAX_CATCH_UP_S
        return w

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
