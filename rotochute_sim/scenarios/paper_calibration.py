"""The calibration search behind params/rotor.yaml, hull.yaml and scenarios.yaml (rerunnable).

Each stage fits a few open parameters (in their files' units) to a few rows of the
reproduction table by scipy.optimize.least_squares on the relative errors, with a coarse
record step. Run: ``python -m rotochute_sim.scenarios.paper_calibration STAGE [KEY=VALUE ...] [nfev=N] [power=P]`` (stages
below; ``key#i`` is element i of a list parameter); it prints the fitted values and the rows, and writes
nothing: copy the values into params/. Stage ``all`` is the shipped rotor/motor/command calibration;
``thrust``, ``flight`` and ``joint`` are the earlier partial stages (their bounds: motor 0.05-0.4 s).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

import numpy as np
from scipy.optimize import least_squares

from rotochute_sim.model.params import UNITS, load_params
from rotochute_sim.model.vehicle import build_model
from rotochute_sim.scenarios import reproduce as rp

#: stage -> (parameters [dotted key, start, low, high] in the file's units, rows fitted)
STAGES: dict[str, tuple[list[tuple[str, float, float, float]], list[str]]] = {
    "thrust": (
        [
            ("rotor.thrust_lin", 0.338e-3, 0.0, 1e-3),
            ("rotor.thrust_quad", 0.0405e-6, 0.0, 0.2e-6),
            ("rotor.motor_tau_up", 0.3, 0.05, 0.4),
        ],
        ["H1", "H2", "H3", "H4", "T1", "F4"],
    ),
    "flight": (
        [
            ("scenarios.flight_cmd_boost", 4366.0, 2540.0, 4500.0),
            ("scenarios.flight_t_boost", 0.2646, 0.1, 0.5),
            ("scenarios.flight_cmd_hold", 1801.5, 1500.0, 2800.0),
            ("scenarios.flight_t_off", 1.328, 0.9, 1.6),
        ],
        ["F1", "F3", "F4", "F7"],
    ),
    "joint": (
        [
            ("rotor.thrust_lin", 0.45e-3, 0.0, 1e-3),
            ("rotor.thrust_quad", 0.01e-6, 0.0, 0.2e-6),
            ("rotor.motor_tau_up", 0.25, 0.05, 0.4),
            ("scenarios.flight_cmd_boost", 3800.0, 2540.0, 4500.0),
            ("scenarios.flight_t_boost", 0.26, 0.1, 0.5),
            ("scenarios.flight_cmd_hold", 2100.0, 1500.0, 2800.0),
            ("scenarios.flight_t_off", 1.3, 0.9, 1.6),
        ],
        ["H1", "H2", "H3", "H4", "T1", "F1", "F3", "F4", "F7"],
    ),
    # the shipped calibration (bench/calibration_notes.md): every open rotor/motor/command number at once,
    # run at full resolution with power=3: python -m rotochute_sim.scenarios.paper_calibration all nfev=100 power=3
    "all": (
        [
            ("rotor.thrust_lin", 0.4206e-3, 0.0, 1e-3),
            ("rotor.thrust_quad", 0.0320e-6, 0.0, 0.2e-6),
            ("rotor.motor_tau_up", 0.29, 0.05, 0.4),
            ("rotor.motor_tau_down", 0.079, 0.05, 0.4),
            ("rotor.ge_strength", 1.073, 0.8, 1.5),
            ("scenarios.flight_cmd_boost", 3762.0, 2540.0, 4500.0),
            ("scenarios.flight_t_boost", 0.2815, 0.1, 0.5),
            ("scenarios.flight_cmd_hold", 1935.0, 1500.0, 2800.0),
            ("scenarios.flight_t_off", 1.3605, 0.9, 1.8),
            ("scenarios.hop_ramp_levels#0", 0.877, 0.5, 1.0),
            ("scenarios.hop_ramp_times#1", 0.234, 0.05, 0.6),
        ],
        ["F1", "F2", "F3", "F4", "F5", "F6", "F7"]
        + [f"H{i}" for i in range(1, 9)]
        + [f"B{i}" for i in range(1, 9)]
        + ["T1"],
    ),
    "current": (
        [
            ("rotor.current_0", 0.5, 0.0, 3.0),
            ("rotor.current_lin", 1.0e-3, 0.0, 3e-3),
            ("rotor.current_quad", 0.1e-6, 0.0, 1.0e-6),
            ("rotor.battery_voltage", 6.0, 3.0, 8.4),
        ],
        ["F5", "B1", "B2", "B3", "B4"],
    ),
    "drop": (
        [
            ("scenarios.drop_roll", 3.0, -20.0, 20.0),
            ("scenarios.drop_pitch", 3.0, -20.0, 20.0),
            ("scenarios.drop_p", 5.0, -60.0, 60.0),
            ("scenarios.drop_q", 5.0, -60.0, 60.0),
        ],
        ["D1", "D2", "D3"],
    ),
}

#: stage -> row weights (rows the stage must hit; others trade)
WEIGHTS: dict[str, dict[str, float]] = {"flight": {"F3": 3.0}, "current": {"F5": 2.0}}


def _as_sets(keys: Sequence[tuple[str, float, float, float]], vals: Sequence[float], sets: Sequence[str]) -> list[str]:
    """KEY=VALUE sets for the trial values; ``key#i`` is element i of a list parameter (others kept)."""
    out = list(sets)
    lists: dict[str, list[float]] = {}
    for k, v in zip(keys, vals):
        name, hash_, idx = k[0].partition("#")
        if not hash_:
            out.append(f"{name}={v:.8g}")
            continue
        if name not in lists:
            e = load_params(sets=sets).entry(name)
            lists[name] = list(np.atleast_1d(e.value) / UNITS[e.unit])
        lists[name][int(idx)] = v
    out += [f"{name}=" + ",".join(f"{x:.8g}" for x in lst) for name, lst in lists.items()]
    return out


def fit(
    keys: Sequence[tuple[str, float, float, float]],
    rows: Sequence[str],
    sets: Sequence[str] = (),
    record_dt: float = 0.01,
    weights: dict[str, float] | None = None,
    max_nfev: int = 40,
    power: float = 1.0,
) -> tuple[np.ndarray, list]:
    """Least squares of the rows' relative errors over the keys (file units); the values and the rows.

    ``power`` > 1 fits sign(e) |e/0.1|^power instead of e (sum of |e|^(2 power)): closer to minimising the
    largest error, which is what the 15 % band asks for.
    """
    x0 = np.array([k[1] for k in keys])
    scale = np.where(x0 != 0, np.abs(x0), 1.0)
    lo = np.array([k[2] for k in keys]) / scale
    hi = np.array([k[3] for k in keys]) / scale
    weights = weights or {}
    n = [0]

    def resid(z: np.ndarray) -> np.ndarray:
        vals = z * scale
        s = _as_sets(keys, vals, sets)
        try:
            out, _ = rp.compute(build_model(sets=s), rows, record_dt, quiet=True)
        except Exception as exc:  # a diverged trial point: a large residual
            print(f"  eval failed: {exc}", file=sys.stderr)
            return np.full(len(rows), 10.0)
        r = np.array([(o.rel_error if np.isfinite(o.project) else 10.0) * weights.get(o.id, 1.0) for o in out])
        if power != 1.0:
            r = np.sign(r) * np.abs(r / 0.1) ** power
        n[0] += 1
        print(
            f"  eval {n[0]}: " + " ".join(f"{v:.5g}" for v in vals) + f" -> rms {np.sqrt(np.mean(r**2)):.4f}",
            file=sys.stderr,
            flush=True,
        )
        return r

    sol = least_squares(
        resid, np.clip(x0 / scale, lo, hi), bounds=(lo, hi), diff_step=0.02, max_nfev=max_nfev, xtol=1e-3, ftol=1e-4
    )
    vals = sol.x * scale
    s = _as_sets(keys, vals, sets)
    out, _ = rp.compute(build_model(sets=s), rows, record_dt, quiet=True)
    return vals, out


def main(argv: Sequence[str] | None = None) -> int:
    """CLI: stage name, then KEY=VALUE sets applied before fitting (nfev=N: evaluation budget, default 40;
    power=P: fit |error|^P, see fit)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in STAGES:
        print(
            f"usage: python -m rotochute_sim.scenarios.paper_calibration {{{','.join(STAGES)}}} [KEY=VALUE ...]",
            file=sys.stderr,
        )
        return 2
    keys, rows = STAGES[argv[0]]
    opt = {a.split("=", 1)[0]: float(a.split("=", 1)[1]) for a in argv[1:] if a.split("=", 1)[0] in ("nfev", "power")}
    sets = [a for a in argv[1:] if a.split("=", 1)[0] not in ("nfev", "power")]
    vals, out = fit(
        keys, rows, sets, weights=WEIGHTS.get(argv[0]), max_nfev=int(opt.get("nfev", 40)), power=opt.get("power", 1.0)
    )
    for k, v in zip(keys, vals):
        print(f"{k[0]} = {v:.6g}")
    for o in out:
        print(f"{o.id}: paper {o.paper:g}, project {o.project:.4g} ({100 * o.rel_error:+.1f} %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
