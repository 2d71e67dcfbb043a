"""`make bench`: speed of the model and of the tools, as rates and ratios on this machine.

Prints a Markdown table, each figure beside its target; the README quotes it. Each figure
is a median of repeats. `rotochute simulate` is timed as a user runs it
(bench/bench_simulate.py); the step control's accuracy (bench/convergence.py), the ROS node,
diagnose/fit, the world, 1 -> 2 workers and `rotochute plan` are run when their modules are present.
"""

from __future__ import annotations

import importlib
import statistics
import sys
import time

import numpy as np

from rotochute_sim.model.simulator import Simulator
from rotochute_sim.model.vehicle import InitialCondition, build_model


def real_time_factor(sim: Simulator, seconds: float, repeats: int = 5) -> float:
    """Simulated seconds per processor second (one core), median over repeats (compiled path, no recording)."""
    n = int(round(seconds / sim.dt))
    sim.advance(10)  # compiled already; warm caches
    rates = []
    for _ in range(repeats):
        t0 = time.process_time()
        sim.advance(n)
        rates.append(n * sim.dt / (time.process_time() - t0))
    return statistics.median(rates)


def model_rows() -> list[tuple[str, str, str]]:
    """Real-time factor at rest on the 223 cushion vertices and in free flight, and per-step calls."""
    rows = []
    m = build_model(sets=["hull.use_cage=0", "integrator.adaptive=0"])
    rest = Simulator(m)
    n_contact = int(rest.diagnostics()[3])
    rtf = real_time_factor(rest, 4.0)
    rows.append(
        (
            f"bare model at rest on the 223 cushion vertices ({n_contact} in contact), dt {m.dt * 1e3:.2f} ms",
            f"{rtf:.0f}x real time",
            "20x",
        )
    )
    m_cage = build_model()
    rtf = real_time_factor(Simulator(m_cage), 4.0)
    rows.append((f"same with the cage ({m_cage.n_vertices} vertices)", f"{rtf:.0f}x real time", "-"))
    fly = Simulator(m, init=InitialCondition(altitude=5000.0))
    rtf = real_time_factor(fly, 20.0)
    rows.append(("bare model in free flight, fixed steps", f"{rtf:.0f}x real time", "200x"))
    fly = Simulator(build_model(sets=["hull.use_cage=0"]), init=InitialCondition(altitude=5000.0))
    rtf = real_time_factor(fly, 20.0)
    rows.append(("bare model in free flight, step control", f"{rtf:.0f}x real time", "1000x"))
    sim = Simulator(m)
    t0 = time.perf_counter()
    for _ in range(4000):
        sim.step(0.0, np.pi)
    per = (time.perf_counter() - t0) / 4000
    rows.append(
        (
            "one Simulator.step() from Python at rest (what a node pays)",
            f"{per * 1e6:.0f} us/step = {sim.dt / per:.0f}x real time",
            "-",
        )
    )
    return rows


def main() -> int:
    """Run every benchmark and print the table (`--model` for the model rows only)."""
    print("warming up (numba compiles on first use, cached after)...", file=sys.stderr)
    Simulator(build_model(sets=["hull.use_cage=0"])).advance(10)
    rows = model_rows()
    benches = (
        "bench.convergence",
        "bench.bench_simulate",
        "bench.bench_node",
        "bench.bench_diagnose",
        "bench.bench_world",
        "bench.bench_parallel",
        "bench.bench_plan",
    )
    for mod in benches if "--model" not in sys.argv else ():
        try:
            extra = importlib.import_module(mod)
        except ModuleNotFoundError:
            continue
        print(f"running {mod} ...", file=sys.stderr)
        rows += extra.rows()
    print(f"measured {time.strftime('%Y-%m-%d')}; real-time factors per processor second, one core")
    print("| benchmark | measured | target |")
    print("|---|---|---|")
    for name, value, target in rows:
        print(f"| {name} | {value} | {target} |")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, ".")
    sys.exit(main())
