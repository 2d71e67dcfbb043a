"""Benchmark: diagnose on three trials (target < 60 s) and fit of one effect (target < 120 s) on this machine.

    PYTHONPATH=. python bench/bench_diagnose.py [EFFECT]
"""
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "test"))

from test_diagnose import hidden_trials  # noqa: E402

from rotochute_sim import diagnose as D  # noqa: E402
from rotochute_sim import fit as F  # noqa: E402
from rotochute_sim.model import build_model  # noqa: E402


def main() -> None:
    """Time diagnose and fit on the hidden-effect trials."""
    effect = sys.argv[1] if len(sys.argv) > 1 else "climb_inflow"
    trials = hidden_trials(effect)
    t0 = time.time()
    d = D.diagnose(trials, build_model(), quiet=True)
    t_diag = time.time() - t0
    t0 = time.time()
    r = F.fit(trials, build_model(), effect, quiet=True)
    t_fit = time.time() - t0
    print(f"diagnose 3 trials: {t_diag:.1f} s (target 60 s); best = {d.best}")
    print(f"fit {effect}: {t_fit:.1f} s (target 120 s); {r.params}; position error -{r.reduction:.0%}")


if __name__ == "__main__":
    main()
