"""The calibration search behind params/rotor.yaml, hull.yaml and scenarios.yaml (rerunnable).

Each stage fits a few open parameters (in their files' units) to a few rows of the
reproduction table by scipy.optimize.least_squares on the relative errors, with a coarse
record step. Run: ``python -m rotochute_sim.calibrate STAGE [KEY=VALUE ...]`` (stages below);
it prints the fitted values and the rows, and writes nothing: copy the values into params/.
"""
from __future__ import annotations

import sys
from typing import Sequence

import numpy as np
from scipy.optimize import least_squares

from rotochute_sim.model import build_model
from rotochute_sim import reproduce as rp

#: stage -> (parameters [dotted key, start, low, high] in the file's units, rows fitted)
STAGES: dict[str, tuple[list[tuple[str, float, float, float]], list[str]]] = {
    "thrust": ([("rotor.thrust_lin", 0.338e-3, 0.0, 1e-3), ("rotor.thrust_quad", 0.0405e-6, 0.0, 0.2e-6),
                ("rotor.motor_tau_up", 0.3, 0.05, 0.6)], ["H1", "H2", "H3", "H4", "T1", "F4"]),
    "flight": ([("scenarios.flight_cmd_boost", 4366.0, 2540.0, 4500.0), ("scenarios.flight_t_boost", 0.2646, 0.1, 0.5),
                ("scenarios.flight_cmd_hold", 1801.5, 1500.0, 2800.0), ("scenarios.flight_t_off", 1.328, 0.9, 1.6)],
               ["F1", "F3", "F4", "F7"]),
    "joint": ([("rotor.thrust_lin", 0.45e-3, 0.0, 1e-3), ("rotor.thrust_quad", 0.01e-6, 0.0, 0.2e-6),
               ("rotor.motor_tau_up", 0.25, 0.05, 0.6), ("scenarios.flight_cmd_boost", 3800.0, 2540.0, 4500.0),
               ("scenarios.flight_t_boost", 0.26, 0.1, 0.5), ("scenarios.flight_cmd_hold", 2100.0, 1500.0, 2800.0),
               ("scenarios.flight_t_off", 1.3, 0.9, 1.6)],
              ["H1", "H2", "H3", "H4", "T1", "F1", "F3", "F4", "F7"]),
    "current": ([("rotor.current_0", 0.5, 0.0, 3.0), ("rotor.current_lin", 1.0e-3, 0.0, 3e-3),
                 ("rotor.current_quad", 0.1e-6, 0.0, 1.0e-6), ("rotor.battery_voltage", 6.0, 3.0, 8.4)],
                ["F5", "B1", "B2", "B3", "B4"]),
    "drop": ([("scenarios.drop_roll", 3.0, -20.0, 20.0), ("scenarios.drop_pitch", 3.0, -20.0, 20.0),
              ("scenarios.drop_p", 5.0, -60.0, 60.0), ("scenarios.drop_q", 5.0, -60.0, 60.0)],
             ["D1", "D2", "D3"]),
}

#: stage -> row weights (rows the stage must hit; others trade)
WEIGHTS: dict[str, dict[str, float]] = {"flight": {"F3": 3.0}, "current": {"F5": 2.0}}


def fit(keys: Sequence[tuple[str, float, float, float]], rows: Sequence[str], sets: Sequence[str] = (),
        record_dt: float = 0.01, weights: dict[str, float] | None = None) -> tuple[np.ndarray, list]:
    """Least squares of the rows' relative errors over the keys (file units); the values and the rows."""
    x0 = np.array([k[1] for k in keys])
    scale = np.where(x0 != 0, np.abs(x0), 1.0)
    lo = np.array([k[2] for k in keys]) / scale
    hi = np.array([k[3] for k in keys]) / scale
    weights = weights or {}
    n = [0]

    def resid(z: np.ndarray) -> np.ndarray:
        vals = z * scale
        s = list(sets) + [f"{k[0]}={v:.8g}" for k, v in zip(keys, vals)]
        try:
            out, _ = rp.compute(build_model(sets=s), rows, record_dt, quiet=True)
        except Exception as exc:  # a diverged trial point: a large residual
            print(f"  eval failed: {exc}", file=sys.stderr)
            return np.full(len(rows), 10.0)
        r = np.array([(o.rel_error if np.isfinite(o.project) else 10.0) * weights.get(o.id, 1.0) for o in out])
        n[0] += 1
        print(f"  eval {n[0]}: " + " ".join(f"{v:.5g}" for v in vals) + f" -> rms {np.sqrt(np.mean(r**2)):.4f}",
              file=sys.stderr, flush=True)
        return r

    sol = least_squares(resid, np.clip(x0 / scale, lo, hi), bounds=(lo, hi), diff_step=0.02, max_nfev=40,
                        xtol=1e-3, ftol=1e-4)
    vals = sol.x * scale
    s = list(sets) + [f"{k[0]}={v:.8g}" for k, v in zip(keys, vals)]
    out, _ = rp.compute(build_model(sets=s), rows, record_dt, quiet=True)
    return vals, out


def main(argv: Sequence[str] | None = None) -> int:
    """CLI: stage name, then KEY=VALUE sets applied before fitting."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in STAGES:
        print(f"usage: python -m rotochute_sim.calibrate {{{','.join(STAGES)}}} [KEY=VALUE ...]", file=sys.stderr)
        return 2
    keys, rows = STAGES[argv[0]]
    vals, out = fit(keys, rows, argv[1:], weights=WEIGHTS.get(argv[0]))
    for k, v in zip(keys, vals):
        print(f"{k[0]} = {v:.6g}")
    for o in out:
        print(f"{o.id}: paper {o.paper:g}, project {o.project:.4g} ({100 * o.rel_error:+.1f} %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
