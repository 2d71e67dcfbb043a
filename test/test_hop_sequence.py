"""Hop profiles (Fig. 20, commands.csv) and the hop-sequence publisher."""

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import DISCOVERY_S

from rotochute_sim.errors import CommandError, UserError
from rotochute_sim.trials.profiles import profile_commands, profile_end_time

REPO = Path(__file__).resolve().parent.parent
RPM = 2 * math.pi / 60


def test_fig20_profile_matches_paper_section_v():
    t, rotor, servo = profile_commands("fig20")
    assert np.all(np.diff(t) > 0) and t[0] == 0.0
    on = rotor > 0
    assert np.round(rotor[on] / RPM).tolist() == [2800, 3200, 3600, 4000]
    starts = t[:-1][on[:-1]]
    widths = t[1:][on[:-1]] - starts
    np.testing.assert_allclose(widths, 1.0)  # w_p = 1 s
    np.testing.assert_allclose(np.degrees(servo[on]), [0, -90, 180, 90])
    for k in np.flatnonzero(on):  # mass set before each hop, held during it
        assert servo[k - 1] == servo[k] == servo[k + 1] and rotor[k - 1] == 0.0
        assert t[k] - t[k - 1] >= 1.0
    off_gaps = starts[1:] - (starts[:-1] + 1.0)
    assert np.all(off_gaps >= 3.0)  # landing and settling between hops
    assert rotor[-1] == 0.0 and t[-1] >= starts[-1] + 1.0 + 3.0
    assert profile_end_time("fig20", t) == t[-1]


def test_csv_profile_and_errors(tmp_path):
    f = tmp_path / "commands.csv"
    f.write_text("time_s,rotor_speed_cmd_rpm,servo_cmd_deg\n0.0,0,180\n0.2,2540,180\n1.2,0,90\n")
    t, rotor, servo = profile_commands(f)
    np.testing.assert_allclose(t, [0.0, 0.2, 1.2])
    np.testing.assert_allclose(rotor, [0.0, 2540 * RPM, 0.0])
    np.testing.assert_allclose(servo, np.radians([180, 180, 90]))
    assert profile_end_time(f, t) == pytest.approx(1.2 + 3.0)
    with pytest.raises(CommandError, match="unknown profile 'fig21'"):
        profile_commands("fig21")
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,rotor_speed_cmd_rpm,servo_cmd_deg\n0.0,-5,180\n")
    with pytest.raises(UserError, match=r"bad\.csv:2"):
        profile_commands(bad)


def test_sequencer_publishes_rows_at_once_and_repeats_at_rate(ros_context, ros_executor, spin_until):
    from rclpy.node import Node
    from std_msgs.msg import Float64

    from rotochute_sim.nodes.hop_sequence import HopSequencer

    seq = HopSequencer(
        ros_context,
        np.array([0.0, 0.1, 0.3]),
        np.array([0.0, 300.0, 0.0]),
        np.array([0.0, 1.0, 1.0]),
        end_time=0.5,
        rate_hz=50.0,
    )
    probe = Node("hop_probe", context=ros_context)
    got = []
    probe.create_subscription(Float64, "/rotochute/rotor_cmd", lambda m: got.append(m.data), 100)
    ros_executor.add_node(seq.node)
    ros_executor.add_node(probe)
    try:
        assert spin_until(ros_executor, lambda: seq.pub_rotor.get_subscription_count() > 0, DISCOVERY_S)
        ts = np.arange(0.0, 0.6, 0.001)
        alive = [seq.tick(t) for t in ts]
        assert not alive[-1] and alive[0]
        pt = np.array([p[0] for p in seq.published])
        pr = np.array([p[1] for p in seq.published])
        assert 0.1 in np.round(pt, 6) and 0.3 in np.round(pt, 6)  # row changes published at once
        assert np.all(np.diff(pt) <= 0.02 + 0.001 + 1e-9)  # repeated at 50 Hz (tick step 1 ms)
        assert len(pt) == pytest.approx(0.5 * 50, abs=3)
        np.testing.assert_array_equal(pr, np.where((pt >= 0.1 - 1e-9) & (pt < 0.3 - 1e-9), 300.0, 0.0))
        seq.motor_off(0.5)
        assert seq.published[-1] == (0.5, 0.0, 1.0)
        assert spin_until(ros_executor, lambda: len(got) == len(seq.published), 10.0)
        assert got == [p[1] for p in seq.published]
    finally:
        seq.node.destroy_node()
        probe.destroy_node()


@pytest.mark.timeout(90)
def test_hop_sequence_cli_follows_sim_clock(tmp_path, ros_context, ros_executor, spin_until):
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64

    from msg_bridges.conversions import clock_msg

    f = tmp_path / "commands.csv"
    f.write_text("time_s,rotor_speed_cmd_rpm,servo_cmd_deg\n0.0,0,0\n0.5,3000,90\n1.0,0,90\n")
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "rotochute_sim.cli.main",
            "hop-sequence",
            "--profile",
            str(f),
            "--clock",
            "sim",
            "--rate",
            "20",
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    node = Node("hop_clock", context=ros_context)
    rx = []  # (sim time at receipt, rotor, servo)
    state = {"t": 10.0, "servo": None}
    node.create_subscription(Float64, "/rotochute/servo_cmd", lambda m: state.update(servo=m.data), 100)
    sub = node.create_subscription(Float64, "/rotochute/rotor_cmd", lambda m: rx.append((state["t"], m.data)), 100)
    pub = node.create_publisher(Clock, "/clock", 10)
    ros_executor.add_node(node)
    try:
        # the clock starts once both ways are matched: the CLI hears /clock and we hear its commands (under load,
        # discovery took 0.3 s of sim time, and the first rows heard were not the profile's start: 2026-12-22)
        matched = lambda: pub.get_subscription_count() > 0 and sub.get_publisher_count() > 0  # noqa: E731
        assert spin_until(ros_executor, lambda: matched() or proc.poll() is not None, 30.0)
        assert proc.poll() is None
        # 10 ms of sim time per 5 ms of wall: sim runs about twice as fast as wall (a CLI on the wall clock would
        # switch on at 1 s of sim), yet the 0.5 s pulse lasts 0.25 s of wall, so the CLI's 20 Hz timer gets to run
        # in it under load (with 2 ms per step it was 0.1 s, and a fresh-clone suite once saw no pulse at all)
        while proc.poll() is None and state["t"] < 20.0:
            pub.publish(clock_msg(state["t"]))
            spin_until(ros_executor, lambda: False, 0.005)
            state["t"] = round(state["t"] + 0.01, 6)
        out, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
        node.destroy_node()
    assert proc.returncode == 0, err
    t_start = rx[0][0]  # profile time 0: first command heard
    assert t_start >= 10.0 and rx[0][1] == 0.0
    on = [t for t, r in rx if r > 0]
    assert on and all(r == pytest.approx(3000 * RPM) for t, r in rx if r > 0)
    assert 0.5 - 0.2 <= on[0] - t_start <= 0.5 + 0.2  # rows follow simulation time (sim runs ~2x wall)
    assert 0.5 - 0.15 <= on[-1] - on[0] <= 0.5 + 0.05  # a 0.5 s pulse at 20 Hz repeats
    assert rx[-1][1] == 0.0 and state["servo"] == pytest.approx(math.pi / 2)
    assert 4.0 - 0.2 <= rx[-1][0] - t_start <= 4.0 + 0.3  # motor off at last row + csv_tail (3 s)
