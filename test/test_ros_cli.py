"""Every `rotochute` node command accepts `--ros-args` the way launch appends it, and params/ is found when installed."""

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_node_commands_take_ros_args_and_move_under_the_namespace(tmp_path, ros_context, spin_until, ros_executor):
    from rclpy.node import Node

    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    csv = tmp_path / "cmds.csv"
    csv.write_text("time_s,rotor_speed_cmd_rpm,servo_cmd_deg\n0,0,180\n30,0,180\n")
    cmds = {
        "/r5/rotochute_estimator": ["estimator-node", "--attitude", "paper"],
        "/r5/rotochute_teleop_bridge": ["teleop-bridge", "--hop-speed-rpm", "2500"],
        "/r5/rotochute_hop_sequence": [
            "hop-sequence",
            "--profile",
            str(csv),
            "--clock",
            "wall",
            "--wait-subscribers",
            "0",
        ],
    }
    procs = {
        k: subprocess.Popen(
            [
                sys.executable,
                "-m",
                "rotochute_sim.cli.main",
                *c,
                "--ros-args",
                "-r",
                "__ns:=/r5",
                "--log-level",
                "warn",
            ],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        for k, c in cmds.items()
    }
    probe = Node("outside_cli_probe", context=ros_context)
    ros_executor.add_node(probe)

    def nodes():
        return {f"{ns.rstrip('/')}/{n}" for n, ns in probe.get_node_names_and_namespaces()}

    try:
        ok = spin_until(
            ros_executor, lambda: set(cmds) <= nodes() or any(p.poll() is not None for p in procs.values()), 120.0
        )
        dead = {k: p.stderr.read()[-400:] for k, p in procs.items() if p.poll() is not None}
        assert ok and not dead, dead
        want = {"/r5/estimate/euler", "/r5/estimate/euler_paper", "/r5/rotor_cmd", "/r5/servo_cmd"}

        def topics():
            return {t for t, _ in probe.get_topic_names_and_types()}

        # a node's endpoints are discovered after the node itself (DDS discovery is asynchronous): wait for them
        spin_until(ros_executor, lambda: want <= topics(), 30.0)
        pubs = topics()
        assert want <= pubs, sorted(pubs)
        assert not {t for t in pubs if t.startswith("/rotochute/")}
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in procs.values():
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
        probe.destroy_node()


def test_unknown_option_still_refused_next_to_ros_args():
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    r = subprocess.run(
        [sys.executable, "-m", "rotochute_sim.cli.main", "estimator-node", "--nope", "--ros-args", "-r", "__ns:=/r6"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "--nope" in r.stderr and "__ns" not in r.stderr


def test_params_found_through_the_ament_index_when_installed(tmp_path, monkeypatch):
    """Installed (no source tree around the module): params/ comes from the package's share directory."""
    import rotochute_sim.model.params as params_mod

    prefix = tmp_path / "install"
    (prefix / "share" / "ament_index" / "resource_index" / "packages").mkdir(parents=True)
    (prefix / "share" / "ament_index" / "resource_index" / "packages" / "rotochute_sim").write_text("")
    shared = prefix / "share" / "rotochute_sim" / "params"
    shared.mkdir(parents=True)
    for f in (REPO / "params").glob("*.yaml"):
        (shared / f.name).write_text(f.read_text())
    fake = tmp_path / "site" / "rotochute_sim" / "model" / "params.py"  # as in lib/python3.x/site-packages
    fake.parent.mkdir(parents=True)
    monkeypatch.setattr(params_mod, "__file__", str(fake))
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(prefix))
    assert params_mod.params_dir() == shared
    monkeypatch.setattr(params_mod, "__file__", str(REPO / "rotochute_sim" / "model" / "params.py"))
    assert params_mod.params_dir() == REPO / "params"  # the source tree when running from it
    monkeypatch.setattr(params_mod, "__file__", str(fake))
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path / "nowhere"))
    monkeypatch.setattr(params_mod.sys, "prefix", str(tmp_path / "nowhere"))
    with pytest.raises(params_mod.ParamError, match="parameter folder not found"):
        params_mod.params_dir()
