"""Benchmark: diagnose on three trials (target < 60 s) and fit of one effect (target < 120 s) on this machine.

    PYTHONPATH=. python bench/bench_diagnose.py [EFFECT]

``rows()`` gives the same figures to bench/run_bench.py (`make bench`).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "test"))

from test_diagnose import hidden_trials  # noqa: E402

from rotochute_sim.analysis import diagnose as D  # noqa: E402
from rotochute_sim.analysis import fit as F  # noqa: E402
from rotochute_sim.model.vehicle import build_model  # noqa: E402


def measure(effect: str = "climb_inflow") -> dict:
    """Wall times of diagnose (3 trials, every candidate) and of fit (one effect, from its default start)."""
    trials = hidden_trials(effect)
    t0 = time.time()
    d = D.diagnose(trials, build_model(), quiet=True)
    t_diag = time.time() - t0
    t0 = time.time()
    r = F.fit(trials, build_model(), effect, quiet=True)
    t_fit = time.time() - t0
    return {
        "effect": effect,
        "diagnose_s": t_diag,
        "best": d.best,
        "n_candidates": len(d.candidates),
        "fit_s": t_fit,
        "fit_params": r.params,
        "reduction": r.reduction,
        "n_eval": len(r.history),
    }


def rows(effect: str = "climb_inflow") -> list[tuple[str, str, str]]:
    """(benchmark, measured, target) rows for bench/run_bench.py."""
    m = measure(effect)
    return [
        (
            f"diagnose, 3 hidden-{effect} trials ({m['n_candidates']} candidates; best = {m['best']})",
            f"{m['diagnose_s']:.1f} s",
            "< 60 s",
        ),
        (
            f"fit --effect {effect}, 3 trials ({m['n_eval']} simulations; position error -{m['reduction']:.0%})",
            f"{m['fit_s']:.1f} s",
            "< 120 s",
        ),
    ]


def main() -> None:
    """Time diagnose and fit on the hidden-effect trials."""
    effect = sys.argv[1] if len(sys.argv) > 1 else "climb_inflow"
    m = measure(effect)
    print(f"diagnose 3 trials: {m['diagnose_s']:.1f} s (target 60 s); best = {m['best']}")
    print(f"fit {effect}: {m['fit_s']:.1f} s (target 120 s); {m['fit_params']}; position error -{m['reduction']:.0%}")


if __name__ == "__main__":
    main()
