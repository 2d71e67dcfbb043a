"""Speed of the mismatch world (rotochute_sim.worlds): a 5 s hop trial, the standard trial set, stepping rates."""

from __future__ import annotations

import statistics
import tempfile
import time

from rotochute_sim.worlds.mismatch import MismatchWorld, simulate_trial
from rotochute_sim.worlds.trialsets import STANDARD, standard_trials

HOP = [(0.0, 0.0, 0.0), (0.3, 2800.0, 0.0), (1.3, 0.0, 0.0)]


def _median_time(fn, repeats: int = 3) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def rows() -> list[tuple[str, str, str]]:
    """Benchmark rows: (what, measured, target)."""
    world = MismatchWorld()
    simulate_trial(HOP, duration=0.2, world=world)  # compile / load the numba cache
    hop = _median_time(lambda: simulate_trial(HOP, duration=5.0, world=world))
    world.reset_on_ground()
    n = int(round(2.0 / world.dt))
    rest = _median_time(lambda: world.advance(n))
    total = sum(s.duration for s in STANDARD)
    with tempfile.TemporaryDirectory() as d:
        std = _median_time(lambda: standard_trials(world, d, reuse=False), repeats=1)
    return [
        (f"mismatch world: a 5 s hop trial (markers, truth; dt {world.dt * 1e3:g} ms)", f"{hop:.2f} s", "< 3 s"),
        ("mismatch world at rest on the cushion", f"{2.0 / rest:.0f}x real time", "-"),
        (f"mismatch world: the standard trial set ({len(STANDARD)} trials, {total:g} s)", f"{std:.1f} s", "-"),
    ]


if __name__ == "__main__":
    for r in rows():
        print(" | ".join(r))
