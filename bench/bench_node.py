"""Benchmark of the simulator node: at real time (achieved physics rate, p99 tick lateness) and as fast as it can.

The node runs alone on its executor (as `rotochute sim-node` runs; the estimator is
another process in use, on the other core), the vehicle resting on its 223 cushion
vertices (the paper's hull, cage off), at the default 1 kHz physics rate and real-time
factor 1. The second figure is ``real_time_factor: 0`` (issue 13 item 5) with the default
model as `rotochute sim-node` builds it (cage on), publishing everything it publishes at
real time (markers and /clock at 500 Hz, pose, twist, odom, rotor speed at 100 Hz, vehicle
markers and path at 10 Hz, diagnostics), in simulated seconds per wall second.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np


def rows(seconds: float = 10.0) -> list[tuple[str, str, str]]:
    """Achieved physics rate (Hz) and p50/p99 tick lateness (ms) of sim_node at real time."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    from rclpy.executors import SingleThreadedExecutor

    from rotochute_sim.model.vehicle import build_model
    from rotochute_sim.nodes.ros_env import ros_session
    from rotochute_sim.nodes.sim_node import SimNode, run_paced

    with ros_session(handle_signals=False) as (ctx, _stop):
        node = SimNode(ctx, build_model(sets=["hull.use_cage=0"]), overrides={"real_time_factor": 1.0})
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node.node)
        try:
            t0, s0 = time.perf_counter(), node.sim.t
            pace = run_paced(node, ex, s0 + seconds)
            wall = time.perf_counter() - t0
        finally:
            node.destroy()
    rate = node.ticks / wall
    late = np.asarray(pace.lateness[100:]) * 1e3
    fast = as_fast_as_possible(seconds)
    return [
        (
            f"sim_node at real time, resting on 223 vertices, {node.physics_rate:g} Hz physics + 500 Hz markers "
            f"publishing",
            f"{rate:.0f} Hz achieved ({(node.sim.t - s0) / wall:.3f}x real time)",
            "1000 Hz",
        ),
        (
            "sim_node tick lateness vs schedule (jitter)",
            f"p50 {np.percentile(late, 50):.3f} ms, p99 {np.percentile(late, 99):.3f} ms, max {late.max():.2f} ms",
            "-",
        ),
        (
            "sim_node real_time_factor 0 (as fast as it can), default model, 1000 Hz physics, publishing everything",
            f"{fast[0]:.2f}x real time ({fast[0] * 1000:.0f} physics ticks/s; {fast[1]:.2f} simulated s per CPU s)",
            "> 1x",
        ),
    ]


def as_fast_as_possible(seconds: float = 10.0) -> tuple[float, float]:
    """Simulated s per wall s and per CPU s (this process; what a machine shared with other jobs cannot hide) of sim_node at real_time_factor 0, resting, all topics."""
    from rclpy.executors import SingleThreadedExecutor

    from rotochute_sim.model.vehicle import build_model
    from rotochute_sim.nodes.ros_env import ros_session
    from rotochute_sim.nodes.sim_node import SimNode, run_paced

    with ros_session(handle_signals=False) as (ctx, _stop):
        node = SimNode(ctx, build_model(), overrides={"real_time_factor": 0.0})
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node.node)
        try:
            run_paced(node, ex, node.now() + 0.2)  # warm
            t0, c0, s0 = time.perf_counter(), time.process_time(), node.now()
            run_paced(node, ex, s0 + seconds)
            sim_s = node.now() - s0
            return sim_s / (time.perf_counter() - t0), sim_s / (time.process_time() - c0)
        finally:
            node.destroy()


if __name__ == "__main__":
    for r in rows():
        print(" | ".join(r))
    sys.exit(0)
