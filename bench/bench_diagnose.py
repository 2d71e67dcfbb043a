"""Benchmark: the whole discovery search on the mismatch world's four standard trials (19.5 s; target < 120 s on
this 2-core machine, both cores used), and fit of one effect on model-made trials (target < 120 s).

    PYTHONPATH=. python bench/bench_diagnose.py [HIDDEN_EFFECT]   # default yaw_torque; "none" for the mismatch alone

``rows()`` gives the same figures to bench/run_bench.py (`make bench`). Not a test: the machine's load decides.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "test"))

from rotochute_sim.analysis import diagnose as D  # noqa: E402
from rotochute_sim.analysis.parallel import default_workers  # noqa: E402
from rotochute_sim.model.vehicle import build_model  # noqa: E402
from rotochute_sim.trials.load import load_trial  # noqa: E402
from rotochute_sim.worlds.trialsets import STANDARD, standard_trials  # noqa: E402

CACHE = Path(tempfile.gettempdir()) / "rotochute-bench-world"


def measure(effect: str = "yaw_torque") -> dict:
    """Wall time of diagnose (the stepwise search) on the four standard trials of the mismatch world with a hidden effect."""
    spec = "mismatch" if effect == "none" else f"mismatch:{effect}"
    trials = [load_trial(p) for p in standard_trials(spec, CACHE / effect)]
    t0 = time.time()
    d = D.diagnose(trials, build_model(), quiet=True)
    wall = time.time() - t0
    exp = d.explanation
    return {
        "effect": effect,
        "seconds": wall,
        "trial_seconds": sum(s.duration for s in STANDARD),
        "workers": default_workers(),
        "explanation": [s.candidate.name for s in exp.steps],
        "before": exp.before,
        "after": exp.steps[-1].error_after if exp.steps else exp.before,
        "heldout": exp.steps[-1].heldout_after if exp.steps else exp.before,
        "best": d.best,
    }


def rows(effect: str = "yaw_torque") -> list[tuple[str, str, str]]:
    """(benchmark, measured, target) rows for bench/run_bench.py."""
    m = measure(effect)
    return [
        (
            f"diagnose, mismatch world + {effect}, 4 trials of {m['trial_seconds']:.1f} s "
            f"({m['workers']} workers; explanation: {', '.join(m['explanation']) or 'none'})",
            f"{m['seconds']:.1f} s",
            "< 120 s",
        )
    ]


def main() -> None:
    """Time the search and print what it found."""
    effect = sys.argv[1] if len(sys.argv) > 1 else "yaw_torque"
    m = measure(effect)
    print(
        f"diagnose, mismatch world + {effect}: {m['seconds']:.1f} s for {m['trial_seconds']:.1f} s of trials "
        f"on {m['workers']} workers (target 120 s)"
    )
    print(f"explanation: {m['explanation']}; best = {m['best']}")
    print(f"error before {m['before']}\n      after  {m['after']}\n   held out  {m['heldout']}")


if __name__ == "__main__":
    main()
