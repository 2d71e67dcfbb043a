"""A command flood: rotor and servo commands at 10 kHz for 10 s, some NaN, into `rotochute sim-node` as users run it.

Three processes, as on a robot: the simulator (``rotochute sim-node``), a flooding
publisher (a plain rclpy script, below) and this test's probe node, which reads every
topic the simulator publishes. What must hold:

* nothing published is NaN (markers with occlusion 0: an occluded marker is NaN by the
  PointCloud2 convention of CONVENTIONS.md, so occlusion is off here);
* the physics keeps real time: simulated seconds per wall second over the flood, from
  the /clock the probe receives, at least 0.8 x what the same node achieved in the 3 s
  just before the flood (and that baseline is at most 1): on an idle machine both are
  ~1.0, the 20 % being the flood publisher's own share of the two cores. When other jobs
  hold the machine and the node falls behind anyway, it must be the machine: the node
  then had less than 0.8 of a core (/proc CPU time; a node behind schedule by its own
  fault runs flat out), and the flood cost it at most as much CPU per simulated second
  again as its physics and publishing (measured: +37 %; a node serving every command
  before its ticks would need several cores at 20k msg/s);
* the NaN commands are refused and counted (/diagnostics), the finite ones obeyed
  (the rotor spins up toward the commanded 2000 rpm).
"""

import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent
RATE_HZ, FLOOD_S = 10_000.0, 10.0
RPM = 2 * math.pi / 60

FLOOD = r"""
import math, sys, time
import rclpy
from rclpy.node import Node
from std_msgs.msg import Float64

rate, dur = float(sys.argv[1]), float(sys.argv[2])
rclpy.init()
node = Node("outside_flood")
pr = node.create_publisher(Float64, "/rotochute/rotor_cmd", 10)
ps = node.create_publisher(Float64, "/rotochute/servo_cmd", 10)
deadline = time.monotonic() + 60
while pr.get_subscription_count() == 0 and time.monotonic() < deadline:
    time.sleep(0.05)
print("start", flush=True)
mr, ms = Float64(), Float64()
k = nan = 0
t0 = time.monotonic()
while True:
    now = time.monotonic() - t0
    if now >= dur:
        break
    while k < int(now * rate):
        mr.data = math.nan if k % 10 == 7 else 2000 * 2 * math.pi / 60
        ms.data = math.nan if k % 10 == 3 else math.pi
        nan += (k % 10 == 7) + (k % 10 == 3)
        pr.publish(mr)
        ps.publish(ms)
        k += 1
    time.sleep(0.0002)
print("done", k, nan, time.monotonic() - t0, flush=True)
"""


def _cpu_s(pid: int) -> float:
    """CPU seconds (user + system) a process has used so far."""
    f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")


def _has_nan(msg) -> bool:
    """Any NaN in a message's numeric fields (rosidl introspection; point data decoded from its fields)."""
    if type(msg).__name__ == "PointCloud2":
        raw = np.frombuffer(bytes(msg.data), dtype=np.uint8).reshape(-1, msg.point_step)
        for f in msg.fields:
            if f.datatype == 7:  # FLOAT32
                if np.isnan(raw[:, f.offset : f.offset + 4].copy().view("<f4")).any():
                    return True
        return False
    if isinstance(msg, float):
        return math.isnan(msg)
    if isinstance(msg, np.ndarray):
        return msg.dtype.kind == "f" and bool(np.isnan(msg).any())
    if isinstance(msg, (list, tuple)):
        return any(_has_nan(v) for v in msg)
    if hasattr(msg, "get_fields_and_field_types"):
        return any(_has_nan(getattr(msg, f)) for f in msg.get_fields_and_field_types())
    return False


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_command_flood_keeps_real_time_and_publishes_no_nan(ros_context, ros_executor, spin_until):
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped, TwistStamped
    from nav_msgs.msg import Odometry, Path
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import Float64
    from visualization_msgs.msg import MarkerArray

    env = dict(os.environ, PYTHONPATH=str(REPO))
    sim = subprocess.Popen(
        [sys.executable, "-m", "rotochute_sim.cli.main", "sim-node", "--occlusion", "0", "--name", "flood"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    flood = None
    probe = Node("outside_probe", context=ros_context)
    nan_topics, counts, clock, speeds, diags = set(), {}, [], [], []

    def watch(topic):
        def cb(m):
            counts[topic] = counts.get(topic, 0) + 1
            if _has_nan(m):
                nan_topics.add(topic)
            if topic == "/clock":
                clock.append((time.monotonic(), m.clock.sec + m.clock.nanosec * 1e-9))
            elif topic == "/rotochute/rotor_speed":
                speeds.append(m.data)
            elif topic == "/diagnostics":
                diags.append({kv.key: kv.value for kv in m.status[0].values})

        return cb

    for topic, cls in {
        "/clock": Clock,
        "/rotochute/markers": PointCloud2,
        "/rotochute/pose": PoseStamped,
        "/rotochute/twist": TwistStamped,
        "/rotochute/odom": Odometry,
        "/rotochute/rotor_speed": Float64,
        "/rotochute/vehicle_markers": MarkerArray,
        "/rotochute/path": Path,
        "/diagnostics": DiagnosticArray,
    }.items():
        probe.create_subscription(cls, topic, watch(topic), 1000)
    ros_executor.add_node(probe)
    try:
        assert spin_until(ros_executor, lambda: len(clock) > 100, 90.0), "simulator did not start"
        b0, cb0 = len(clock), _cpu_s(sim.pid)
        spin_until(ros_executor, lambda: False, 3.0)
        b1, cb1 = len(clock), _cpu_s(sim.pid)
        flood = subprocess.Popen(
            [sys.executable, "-c", FLOOD, str(RATE_HZ), str(FLOOD_S)],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        assert flood.stdout.readline().strip() == "start"
        i0, ci0 = len(clock), _cpu_s(sim.pid)
        spin_until(ros_executor, lambda: flood.poll() is not None, FLOOD_S + 30.0)
        i1, n_speed, ci1 = len(clock), len(speeds), _cpu_s(sim.pid)
        out = flood.stdout.read().split()
        spin_until(ros_executor, lambda: False, 2.5)  # the last diagnostics of the flood
    finally:
        for p in (flood, sim):
            if p is not None and p.poll() is None:
                p.terminate()
                try:
                    p.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    p.kill()
        probe.destroy_node()
    assert out[0] == "done", out
    sent, sent_nan = int(out[1]), int(out[2])
    assert sent > 0.5 * RATE_HZ * FLOOD_S, f"the flood reached only {sent / FLOOD_S:.0f} Hz"
    assert not nan_topics, f"NaN published on {sorted(nan_topics)}"
    assert all(counts.get(t, 0) > 0 for t in ("/rotochute/markers", "/rotochute/odom", "/rotochute/path"))

    def rates(i, j, c0, c1):
        """(simulated s per wall s, CPU share of the sim process, its CPU s per simulated s) over clock[i:j]."""
        (w0, s0), (w1, s1) = clock[i], clock[j - 1]
        return (s1 - s0) / (w1 - w0), (c1 - c0) / (w1 - w0), (c1 - c0) / (s1 - s0)

    base, base_share, base_cost = rates(b0, b1, cb0, cb1)
    fl, fl_share, fl_cost = rates(i0, i1, ci0, ci1)
    print(
        f"flood {sent / FLOOD_S:.0f} Hz x 2 channels ({sent_nan} NaN): sim at {fl:.3f}x real time, "
        f"{fl_share:.2f} core, {fl_cost:.2f} CPU s per sim s (before: {base:.3f}x, {base_share:.2f} core, "
        f"{base_cost:.2f} CPU s per sim s)"
    )
    if fl <= 0.8 * min(base, 1.0):  # behind: only allowed when the machine, not the node, was the limit
        assert fl_share < 0.8, f"behind under the flood ({fl:.2f}x) with {fl_share:.2f} of a core"
        assert fl_cost < 2.0 * base_cost, f"the flood cost {fl_cost / base_cost:.1f}x the CPU per simulated second"
    assert int(diags[-1]["commands refused"]) > 0
    assert int(diags[-1]["commands received"]) > 0
    assert max(speeds[:n_speed]) > 1000 * RPM  # the finite commands (2000 rpm) drove the rotor
