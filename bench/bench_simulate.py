"""Benchmark of `rotochute simulate` as a user runs it (a subprocess, default hull with the cage, 500 Hz recording).

    PYTHONPATH=. python bench/bench_simulate.py

Two figures per case, both real-time factors (model seconds per second):
- model: the command's own report (``model ran T s in C s of processor time``): the
  processor time of the stepping and recording inside ``Simulator.run``, one core, so other
  load on the machine hardly moves it;
- command: the whole command's processor time (user + sys, the OS's accounting of the child)
  minus its start-up's (the same command with a 2 ms duration: imports, model build,
  settling; median of 3), which also counts making the markers and writing the trial's CSV files.
Each is the median of ``repeats`` runs. ``rows()`` gives them to bench/run_bench.py.
"""

from __future__ import annotations

import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ALL_EFFECTS = [
    "climb_inflow:k=0.15",
    "rotor_drag:c_h=2e-4",
    "thrust_misalignment:tilt_x=0.02,tilt_y=-0.015",
    "yaw_torque:c_q=2e-9",
    "hardening_cushion:k3=1.2e6",
    "room_draft:wind_x=0.8,wind_y=-0.5",
    "battery_sag:r_int=0.08",
]
USER_EFFECT = f"{ROOT / 'bench' / 'user_effect.py'}:UserClimbInflow:k=0.15"
REPORT = re.compile(r"model ran ([0-9.]+) s in ([0-9.]+) s of processor time")


def _simulate(args: list[str], duration: float, out: Path) -> tuple[float, float, float]:
    """One `rotochute simulate` run: (model s, its stepping's processor s, the whole command's processor s)."""
    cmd = [
        sys.executable,
        "-m",
        "rotochute_sim.cli",
        "simulate",
        *args,
        "--duration",
        f"{duration}",
        "--out",
        str(out),
        "--force",
    ]
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, check=False)
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    wall = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed: {res.stderr.strip().splitlines()[-1:]}")
    m = REPORT.search(res.stderr)
    return float(m.group(1)), float(m.group(2)), wall


def measure(args: list[str], duration: float, repeats: int = 3) -> tuple[float, float]:
    """(model real-time factor, whole-command real-time factor), medians of repeats."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "trial"
        _simulate(args, 0.002, out)  # warm: numba's cache, the OS file cache
        start_up = statistics.median(_simulate(args, 0.002, out)[2] for _ in range(3))
        model, command = [], []
        for _ in range(repeats):
            t, cpu, wall = _simulate(args, duration, out)
            model.append(t / max(cpu, 1e-9))
            command.append(t / max(wall - start_up, 1e-9))
    return statistics.median(model), statistics.median(command)


def rows(repeats: int = 3) -> list[tuple[str, str, str]]:
    """`rotochute simulate` at rest and in free flight: no effect, one and all library effects, a user Python effect."""
    with tempfile.TemporaryDirectory() as tmp:
        commands = Path(tmp) / "commands.csv"
        commands.write_text("time_s,rotor_speed_cmd_rpm,servo_cmd_deg\n0,0,180\n")
        base = ["--commands", str(commands)]
        cases = [
            ("no effect", [], "50x", "1000x"),
            ("climb_inflow (compiled)", ["--effect", ALL_EFFECTS[0]], "50x", "1000x"),
            ("all 7 library effects (compiled)", [a for e in ALL_EFFECTS for a in ("--effect", e)], "50x", "1000x"),
            ("a user's Python effect (slow path)", ["--effect", USER_EFFECT], "-", "-"),
        ]
        out = []
        for name, eff, t_rest, t_fly in cases:
            slow = "Python" in name
            for where, extra, dur, target in (
                ("at rest", [], 2.0 if slow else 20.0, t_rest),
                ("free flight", ["--init", "altitude=5000"], 2.0 if slow else 20.0, t_fly),
            ):
                print(f"bench_simulate: {where}, {name} ...", file=sys.stderr)
                model, command = measure(base + eff + extra, dur, repeats)
                out.append(
                    (
                        f"`rotochute simulate` {where}, {name}",
                        f"model {model:.0f}x, command {command:.0f}x real time",
                        target,
                    )
                )
        for name, eff in (
            ("no effect", []),
            ("all 7 library effects", [a for e in ALL_EFFECTS for a in ("--effect", e)]),
        ):
            print(f"bench_simulate: free flight, fixed steps, {name} ...", file=sys.stderr)
            model, command = measure(
                base + eff + ["--init", "altitude=5000", "--set", "integrator.adaptive=0"], 20.0, repeats
            )
            out.append(
                (
                    f"`rotochute simulate` free flight, {name}, fixed 0.5 ms steps (no step control)",
                    f"model {model:.0f}x, command {command:.0f}x real time",
                    "200x",
                )
            )
    return out


if __name__ == "__main__":
    for r in rows():
        print("| " + " | ".join(r) + " |")
