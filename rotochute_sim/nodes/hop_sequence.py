"""`rotochute hop-sequence`: publish the commands of a hop profile on the radio topics.

    rotochute hop-sequence --profile fig20|commands.csv [--rate HZ] [--clock auto|sim|wall]
                           [--wait-subscribers N] [--absolute]

Node ``rotochute_hop_sequence`` in namespace ``/rotochute`` (``--ros-args -r __ns:=/r1``
moves its topics). Publishes ``/rotochute/rotor_cmd`` (rad/s) and ``/rotochute/servo_cmd`` (rad) from
:func:`rotochute_sim.trials.profiles.profile_commands`: the command in force is repeated at
``--rate`` (default 50 Hz, well inside the radio's 1 s failsafe) and published at once
when the profile moves to its next row.

Time: with ``--clock sim`` (or ``auto`` when a /clock message arrives within 2 s of
wall time) profile time runs on simulation time, counted from the /clock value at the
start (``--absolute``: profile time = simulation time); otherwise on wall time from
the start. The start waits until /rotochute/rotor_cmd has ``--wait-subscribers``
(default 1) subscribers, e.g. 2 for the simulator and a recorder. On simulation time,
no /clock for ros.clock_timeout (5 s of wall time) ends the run (exit 1). The run ends at the profile's end (fig20: its last row; a CSV: last row +
csv_tail of params/profiles.yaml); then, and on SIGINT/SIGTERM, the motor-off command
(0 rad/s, servo held) is published before exiting, so the vehicle is never left
running.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from typing import Any

import numpy as np

from rotochute_sim.errors import UserError

__all__ = ["HopSequencer", "configure_parser", "run", "main"]

CLOCK_WAIT_S = 2.0  # wall s that --clock auto waits for a /clock message


class HopSequencer:
    """Publishes a piecewise-constant profile (times s, rotor rad/s, servo rad) on the command topics."""

    def __init__(
        self,
        context: Any,
        time_s: np.ndarray,
        rotor: np.ndarray,
        servo: np.ndarray,
        end_time: float,
        rate_hz: float = 50.0,
        node_name: str = "rotochute_hop_sequence",
        namespace: str | None = None,
    ) -> None:
        """Create the node, its two publishers and a /clock subscription."""
        from rclpy.node import Node
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import Float64

        from msg_bridges import topics as T
        from msg_bridges.conversions import float64_msg, seconds_from_clock
        from rotochute_sim.nodes.ros_env import NAMESPACE

        self.time_s = np.asarray(time_s, dtype=float)
        self.rotor = np.asarray(rotor, dtype=float)
        self.servo = np.asarray(servo, dtype=float)
        if not (
            self.time_s.ndim == 1 and self.time_s.shape == self.rotor.shape == self.servo.shape and self.time_s.size
        ):
            raise UserError("hop-sequence: profile arrays need one non-empty shape (N,)")
        if not (np.all(np.isfinite(self.rotor)) and np.all(np.isfinite(self.servo))):
            raise UserError("hop-sequence: profile holds non-finite commands")
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise UserError(f"hop-sequence: --rate must be > 0 Hz, got {rate_hz}")
        self.end_time = float(end_time)
        self.period = 1.0 / rate_hz
        self.node = Node(node_name, context=context, namespace=NAMESPACE if namespace is None else namespace)
        self._float = float64_msg
        self._sec_clock = seconds_from_clock
        self.pub_rotor = self.node.create_publisher(Float64, T.relative(T.ROTOR_CMD), 10)
        self.pub_servo = self.node.create_publisher(Float64, T.relative(T.SERVO_CMD), 10)
        self.sim_time: float | None = None
        self.clock_wall = -math.inf  # wall (monotonic) s of the last /clock
        self.node.create_subscription(Clock, T.CLOCK, self._on_clock, 10)
        self._row = -2
        self._next_pub = -math.inf
        self.published: list[tuple[float, float, float]] = []  # (profile time s, rotor rad/s, servo rad)

    def _on_clock(self, msg: Any) -> None:
        self.sim_time = self._sec_clock(msg)
        self.clock_wall = time.monotonic()

    def command_at(self, t: float) -> tuple[int, float, float]:
        """(row index, rotor rad/s, servo rad) in force at profile time t (s); before the first row: motor off, first servo."""
        i = int(np.searchsorted(self.time_s, t + 1e-12, side="right")) - 1
        if i < 0:
            return -1, 0.0, float(self.servo[0])
        return i, float(self.rotor[i]), float(self.servo[i])

    def publish(self, rotor: float, servo: float, t: float) -> None:
        """Publish one rotor (rad/s) and servo (rad) command, noting profile time t (s)."""
        self.pub_rotor.publish(self._float(rotor))
        self.pub_servo.publish(self._float(servo))
        self.published.append((t, rotor, servo))

    def tick(self, t: float) -> bool:
        """Publish what is due at profile time t (s); False once the profile has ended."""
        if t >= self.end_time:
            return False
        row, rotor, servo = self.command_at(t)
        if row != self._row or t >= self._next_pub - 1e-9:
            if row != self._row and row >= 0:
                self.node.get_logger().info(
                    f"t={t:.2f} s: rotor {rotor * 60 / (2 * math.pi):.0f} rpm, psi_IM {math.degrees(servo):.1f} deg"
                )
            self._row = row
            self.publish(rotor, servo, t)
            self._next_pub = max(self._next_pub + self.period, t)
            if self._next_pub <= t:
                self._next_pub = t + self.period
        return True

    def motor_off(self, t: float) -> None:
        """Publish rotor 0 with the servo held (end of the profile or interrupted)."""
        _, _, servo = self.command_at(t)
        self.publish(0.0, servo, t)


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Options of `rotochute hop-sequence`."""
    parser.add_argument("--profile", default="fig20", help="fig20 (paper Fig. 20, default) or a commands.csv path")
    parser.add_argument(
        "--rate", type=float, default=50.0, metavar="HZ", help="repeat rate of the commands (default 50 Hz)"
    )
    parser.add_argument(
        "--clock",
        choices=("auto", "sim", "wall"),
        default="auto",
        help="time base: /clock if it arrives (auto, default), /clock only (sim), wall time",
    )
    parser.add_argument(
        "--wait-subscribers",
        type=int,
        default=1,
        metavar="N",
        help="start once /rotochute/rotor_cmd has N subscribers (the simulator, a recorder, ...; default 1)",
    )
    parser.add_argument(
        "--absolute",
        action="store_true",
        help="profile times are absolute simulation times (default: from the first /clock)",
    )


def run(args: argparse.Namespace) -> int:
    """Publish the profile to its end (0) or until SIGINT/SIGTERM (130); motor off before leaving."""
    from rotochute_sim.model.params import load_params
    from rotochute_sim.trials.profiles import profile_commands, profile_end_time

    t_rows, rotor, servo = profile_commands(args.profile)
    end = profile_end_time(args.profile, t_rows)
    clock_timeout = float(load_params().get("ros.clock_timeout"))
    if args.wait_subscribers < 0:
        raise UserError(f"--wait-subscribers must be >= 0, got {args.wait_subscribers}")
    from rclpy.executors import SingleThreadedExecutor

    from rotochute_sim.nodes.ros_env import ros_session

    with ros_session(getattr(args, "ros_argv", None)) as (ctx, stop):
        seq = HopSequencer(ctx, t_rows, rotor, servo, end, rate_hz=args.rate)
        try:
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(seq.node)
            log = seq.node.get_logger()
            if seq.pub_rotor.get_subscription_count() < args.wait_subscribers:
                log.info(
                    f"hop-sequence: waiting for {args.wait_subscribers} subscriber(s) on {seq.pub_rotor.topic_name}"
                )
            while seq.pub_rotor.get_subscription_count() < args.wait_subscribers and not stop:
                ex.spin_once(timeout_sec=0.05)
            mode = args.clock
            if mode in ("auto", "sim"):
                deadline = time.monotonic() + CLOCK_WAIT_S
                while seq.sim_time is None and not stop and (mode == "sim" or time.monotonic() < deadline):
                    ex.spin_once(timeout_sec=0.05)
                mode = "sim" if seq.sim_time is not None else "wall"
            if stop:
                return 130
            t0 = 0.0 if (mode == "sim" and args.absolute) else (seq.sim_time if mode == "sim" else time.monotonic())
            log.info(f"hop-sequence: profile {args.profile} ({len(t_rows)} rows, {end:.1f} s) on {mode} time")

            def now() -> float:
                return (seq.sim_time if mode == "sim" else time.monotonic()) - t0

            lost = False
            while not stop and seq.tick(now()):
                ex.spin_once(timeout_sec=min(seq.period / 4, 0.01))
                if mode == "sim" and time.monotonic() - seq.clock_wall > clock_timeout:
                    log.error(f"hop-sequence: no /clock for {clock_timeout:g} s (simulator gone?); stopping")
                    lost = True
                    break
            seq.motor_off(now())
            for _ in range(5):  # give the last message a moment on the wire
                ex.spin_once(timeout_sec=0.01)
            log.info("hop-sequence: " + ("interrupted" if stop else "clock lost" if lost else "done") + "; motor off")
            return 130 if stop else 1 if lost else 0
        finally:
            seq.node.destroy_node()


def main(argv: list[str] | None = None) -> int:
    """Console entry point: ``python -m rotochute_sim.nodes.hop_sequence --profile fig20``."""
    from rotochute_sim.nodes.ros_env import console_main

    return console_main("rotochute hop-sequence", __doc__, configure_parser, run, argv)


if __name__ == "__main__":
    sys.exit(main())
