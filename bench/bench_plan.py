"""Benchmark of `rotochute plan` as a user runs it (a subprocess: start-up, loading, fitting, the menu, writing).

    PYTHONPATH=. python bench/bench_plan.py [--default]

The trials: the mismatch world's two vertical hops (worlds.trialsets.VERTICAL_HOPS, 7 s) with a
hidden climb inflow (k = 0.15 s/m), cached in the temp directory. The plan: ``--between
climb_inflow rotor.thrust_quad`` (each fitted to the trials first) over the whole menu of
params/plan.yaml; with ``--default`` also the plan that diagnoses the trials first to find its
pair. Target (issue "What to fly next"): a menu of at least 200 flights in under 5 minutes on
this 2-core machine. The machine's load average is printed beside each figure: it is shared.
``rows()`` gives the figures to bench/run_bench.py (`make bench`).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CACHE = Path(tempfile.gettempdir()) / "rotochute-bench-plan"
WORLD = "mismatch:climb_inflow:k=0.15"
TARGET_S = 300.0


def trial_paths() -> list[Path]:
    """The two vertical hops of the mismatch world with a hidden climb inflow (simulated once, then cached)."""
    from rotochute_sim.worlds.trialsets import VERTICAL_HOPS, standard_trials

    return standard_trials(WORLD, CACHE / "trials", specs=VERTICAL_HOPS, seed=2)


def _load() -> str:
    return "load average " + ", ".join(f"{v:.2f}" for v in os.getloadavg())


def measure(between: bool = True) -> dict:
    """One `rotochute plan ... --json` run: wall seconds, menu size, the winner, the load before and after."""
    cmd = [sys.executable, "-m", "rotochute_sim.cli", "plan", *map(str, trial_paths()), "--json"]
    if between:
        cmd += ["--between", "climb_inflow", "rotor.thrust_quad"]
    cmd += ["--out", str(CACHE / ("between" if between else "default"))]
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""), MPLBACKEND="Agg")
    load0 = _load()
    t0 = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, check=False)
    wall = time.perf_counter() - t0
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed: {res.stderr.strip().splitlines()[-1:]}")
    doc = json.loads(res.stdout)
    return {
        "seconds": wall,
        "menu": doc["menu"],
        "infeasible": doc["infeasible"],
        "between": doc["between"],
        "winner": doc["trials"][0]["settings"] if doc["trials"] else None,
        "load_before": load0,
        "load_after": _load(),
    }


def rows(default: bool = True) -> list[tuple[str, str, str]]:
    """(benchmark, measured, target) rows for bench/run_bench.py."""
    out = []
    for between in (True, False) if default else (True,):
        m = measure(between)
        how = (
            "--between " + " ".join(m["between"])
            if between
            else f"default (diagnose first: {' / '.join(m['between'])})"
        )
        out.append(
            (
                f"rotochute plan, whole command, 2 mismatch-world hops, {how}, menu of {m['menu']} flights "
                f"({m['infeasible']} infeasible; {m['load_before']} before)",
                f"{m['seconds']:.1f} s",
                f"< {TARGET_S:.0f} s",
            )
        )
    return out


def main() -> None:
    """Time the command and print the figure beside its target."""
    for between in (True, False) if "--default" in sys.argv else (True,):
        m = measure(between)
        print(
            f"rotochute plan {'--between ' + ' '.join(m['between']) if between else '(default: ' + ' / '.join(m['between']) + ')'}: "
            f"{m['seconds']:.1f} s for a menu of {m['menu']} flights ({m['infeasible']} infeasible), "
            f"target < {TARGET_S:.0f} s; {m['load_before']} before, {m['load_after']} after; winner {m['winner']}"
        )


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    main()
