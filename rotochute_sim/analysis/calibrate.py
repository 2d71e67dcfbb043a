"""Calibration: the model's uncertain constants fitted jointly to measured trials, each within its plausible range.

    cal = calibrate(trials, model, free=DEFAULT_FREE)     # thrust, motor, drag and CP, contact
    cal.write("cal.yaml", model.params)                   # an overlay: diagnose --params cal.yaml

The fit is discovery.optimize's (output error of the replays, scipy least_squares, bounded by
each constant's ``range`` in params/*.yaml, parallel Jacobian columns). What the trials
identify is read from the Jacobian at the solution: each constant's 1-sigma and 95 %
interval, the pairs whose estimates correlate (only their combination is known), the
combinations (eigenvectors of the scaled covariance) that are well or poorly determined,
and every constant that ends on an edge of its range.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rotochute_sim.analysis import residuals as R
from rotochute_sim.analysis.discovery import candidates as C
from rotochute_sim.analysis.discovery import noise as N
from rotochute_sim.analysis.discovery import optimize as O
from rotochute_sim.analysis.parallel import one_blas_thread
from rotochute_sim.analysis.replay import (
    DEFAULT_RESTART,
    error_summary,
    error_text,
    measure,
    phase_lines,
    phase_summary,
    replay_trials,
)
from rotochute_sim.errors import UserError
from rotochute_sim.model.params import UNITS, set_param, write_overlay
from rotochute_sim.model.vehicle import Model

if TYPE_CHECKING:  # pragma: no cover - pandas and matplotlib are imported only when a table or figure is asked for
    import pandas as pd
    from matplotlib.figure import Figure


#: the constants the paper's calibration left most uncertain (params/rotor.yaml, vehicle.yaml, contact.yaml); the
#: motor's current limit beside its time constants: a measured spin-up that starts slow and ends fast (a soft-start
#: or current-limited ESC) is then matched instead of split into a lag and a thrust curve of the wrong shape; and the
#: mass centre across the shaft (cg_F x and y): a rebuild moves it by millimetres, and a millimetre off the shaft
#: tilts every hop (left for diagnose, it took the explanation's first steps on every world of the suite)
DEFAULT_FREE = (
    "rotor.thrust_lin",
    "rotor.thrust_quad",
    "rotor.motor_tau_up",
    "rotor.motor_tau_down",
    "rotor.motor_inv_accel",
    "vehicle.cd_powered",
    "vehicle.cd_unpowered",
    "vehicle.cp_wl_powered",
    "vehicle.cp_wl_unpowered",
    "contact.k1n",
    "contact.c1n",
    "contact.mu",
    "vehicle.cg_F[0]",
    "vehicle.cg_F[1]",
)
#: a combination known to this share of its scale (1 sigma) is identified; beyond POOR it is not
IDENTIFIED = 0.05
POOR = 0.3
CORRELATED = 0.9


class CalibrationError(UserError):
    """A calibration cannot be set up (unknown constant, a vector without a component, nothing free)."""


@dataclass
class Calibration:
    """Fitted constants (SI) with their uncertainty and what the trials identify; errors before and after."""

    names: list[str]
    start: dict[str, float]
    values: dict[str, float]
    sigma: dict[str, float]
    ranges: dict[str, tuple[float, float]]
    reasons: dict[str, str]
    units: dict[str, str]
    at_bound: list[str]
    correlated: list[dict[str, Any]]
    combinations: list[dict[str, Any]]
    before: dict[str, Any]
    after: dict[str, Any]
    restart: str
    seconds: float = 0.0
    nfev: int = 0
    history: list[float] = field(default_factory=list)
    #: the calibrated model (the fitted constants set): ready for compare, diagnose, simulate
    model: Model | None = field(default=None, repr=False)
    #: covariance of the fitted constants (SI, rows in the order of ``names``), for the sweep's Monte Carlo
    covariance: list[list[float]] | None = None
    #: the fingerprints of the trials it was fitted on (Trial.fingerprint): diagnose takes it as a prior on others
    trials: list[str] = field(default_factory=list)

    def summary(self) -> str:
        """The text `rotochute calibrate` prints (text())."""
        return self.text()

    def to_dataframe(self, table: str | None = None) -> pd.DataFrame:
        """A pandas DataFrame: 'constants' (default; start, fitted, sigma, range in SI), 'combinations' or 'correlated'."""
        from rotochute_sim.analysis.tables import calibration_frame

        return calibration_frame(self, table)

    def plot(self) -> Figure:
        """A matplotlib Figure: each constant's start and fitted value (95 % interval) as a share of its plausible range."""
        from rotochute_sim.analysis.plots import calibration_figure

        return calibration_figure(self)

    def write_overlay(self, path: str | Path) -> Path:
        """The fitted constants as a params overlay (as ``calibrate --out``); returns the path."""
        if self.model is None:
            raise CalibrationError("this calibration carries no model: nothing to write")
        self.write(path, self.model.params)
        return Path(path)

    def ci95(self) -> dict[str, float]:
        """Half-width of each constant's 95 % interval (SI)."""
        return {k: 1.96 * s for k, s in self.sigma.items()}

    def to_dict(self) -> dict[str, Any]:
        """The --json document."""
        return {
            "restart": self.restart,
            "before": self.before,
            "after": self.after,
            "constants": [
                {
                    "name": k,
                    "start": self.start[k],
                    "value": self.values[k],
                    "sigma": self.sigma[k],
                    "ci95": 1.96 * self.sigma[k],
                    "range": list(self.ranges[k]),
                    "range_reason": self.reasons[k],
                    "unit_si": True,
                    "at_bound": k in self.at_bound,
                }
                for k in self.names
            ],
            "correlated": self.correlated,
            "combinations": self.combinations,
            "at_bound": self.at_bound,
            "evaluations": self.nfev,
            "seconds": round(self.seconds, 1),
            "covariance": self.covariance,
            "trials": self.trials,
        }

    def write(self, path: str | Path, P: Any) -> None:
        """The fitted values as a params overlay (each in its file's unit), with their covariance
        (``covariance:``, SI) when every entry of it is finite."""
        cov = None
        if self.covariance is not None and np.all(np.isfinite(self.covariance)):
            cov = {
                "params": self.names,
                "matrix": self.covariance,
                "source": "rotochute calibrate",
                "trials": self.trials,
            }
        write_overlay(
            path,
            self.values,
            P=P,
            covariance=cov,
            comment=(
                f"rotochute calibrate: {error_text(self.before)} -> {error_text(self.after)}; "
                + (
                    f"at a range edge: {', '.join(self.at_bound)}"
                    if self.at_bound
                    else "every constant inside its range"
                )
            ),
        )

    def text(self) -> str:
        """The human-readable result."""
        lines = [
            f"calibration of {len(self.names)} constants: output error {error_text(self.before)} -> "
            f"{error_text(self.after)}",
            *phase_lines(self.before, self.after),
            "",
            f"{'constant':<24}{'start':>11}{'fitted':>11}{'+-95%':>10}  unit   range",
        ]
        for k in self.names:
            u = self.units.get(k, "")
            f = UNITS.get(u, 1.0)
            lo, hi = self.ranges[k]
            flag = "  AT THE EDGE OF ITS RANGE" if k in self.at_bound else ""
            lines.append(
                f"{k:<24}{self.start[k] / f:>11.4g}{self.values[k] / f:>11.4g}{1.96 * self.sigma[k] / f:>10.2g}  "
                f"{u:<6} [{lo / f:.4g}, {hi / f:.4g}]{flag}"
            )
        if self.correlated:
            lines += ["", "correlated (only a combination is identified):"]
            for c in self.correlated:
                lines.append(f"  {c['a']} and {c['b']}: {c['correlation']:+.2f}")
        if self.combinations:
            lines += ["", "combinations (scaled to each constant's size; 1 sigma):"]
            for c in self.combinations:
                terms = " ".join(f"{w:+.2f} {n}" for n, w in c["terms"])
                lines.append(f"  {c['verdict']:<15} +-{c['sigma']:.1%}: {terms}")
        for k in self.at_bound:
            lines.append(
                f"warning: {k} ended at the edge of its plausible range ({self.reasons.get(k, '')}): the data want "
                "more - check the range, or a constant or effect the model lacks is being absorbed"
            )
        return "\n".join(lines) + "\n"


def _candidates(model: Model, free: Sequence[str]) -> list[C.Candidate]:
    if not free:
        raise CalibrationError("nothing to calibrate: give --free PARAM ...")
    out = []
    for k in free:
        try:
            out.append(C.parameter_candidate(k, model))
        except UserError as exc:
            raise CalibrationError(f"--free {k}: {exc}") from None
    return out


def _combinations(names: Sequence[str], cov: np.ndarray, scale: np.ndarray) -> list[dict[str, Any]]:
    """Eigen-directions of the covariance in units of each constant's scale, least certain first."""
    cz = cov / np.outer(scale, scale)
    lam, vec = np.linalg.eigh(0.5 * (cz + cz.T))
    out = []
    for i in np.argsort(-lam):
        s = float(np.sqrt(max(lam[i], 0.0)))
        v = vec[:, i]
        top = [(names[j], float(v[j])) for j in np.argsort(-np.abs(v)) if abs(v[j]) > 0.3][:3]
        verdict = "identified" if s < IDENTIFIED else ("not identified" if s > POOR else "weakly identified")
        out.append({"sigma": s, "verdict": verdict, "terms": top})
    return out


@one_blas_thread
def calibrate(
    trials: Sequence[Any],
    model: Model,
    free: Sequence[str] = DEFAULT_FREE,
    restart: str = DEFAULT_RESTART["fit"],
    max_nfev: int = 12,
    quiet: bool = False,
) -> Calibration:
    """Fit the free constants jointly by output error within their ranges; report what the trials identify."""
    t0 = time.time()
    say = (lambda m: None) if quiet else R.progress
    cands = _candidates(model, free)
    say(f"calibrate: {len(trials)} trial(s), {len(cands)} constants (restart: {restart}) ...")
    measured = [measure(tr, model) for tr in trials]
    runs = replay_trials(model, measured, restart)
    poses = [R.marker_pose(m) for m in measured]
    rs = R.prepare(measured, model, runs, keep_snapshots=False, poses=poses)
    floors = N.replica_floors(model, measured, runs, poses)
    before = error_summary(runs)
    ctx = O.share(measured, poses, rs, floors, restart, runs=runs)
    try:
        base = O.Errors.of_replays(runs, floors)
        sizes = base.sizes
        judged = base.summary()
        if judged.get("rms_rotor_rpm") is not None:  # the trials measure the rotor speed: its error is fitted too
            before["rms_rotor_rpm"] = judged["rms_rotor_rpm"]
        before["weighted_position_mm"] = judged["weighted_position_mm"]
        before["weighted_attitude_deg"] = judged["weighted_attitude_deg"]
        before["per_phase"] = phase_summary([e.phases for e in base.per_trial])
        prob = O.Problem(ctx, model, cands, sizes)
        x0 = np.concatenate([c.neutral for c in cands])
        fo = O.fit(prob, x0, max_nfev=max_nfev, say=say)
    finally:
        O.release(ctx)
    after = fo.errors.summary()
    after["restart"] = restart
    after["per_phase"] = phase_summary([e.phases for e in fo.errors.per_trial if e is not None])
    names = [c.name for c in cands]
    sd = fo.sigma
    cov = fo.covariance
    corr = [
        {"a": names[i], "b": names[j], "correlation": round(float(fo.corr[i, j]), 3)}
        for i in range(len(names))
        for j in range(i + 1, len(names))
        if abs(fo.corr[i, j]) > CORRELATED
    ]
    return Calibration(
        names,
        {c.name: float(c.neutral[0]) for c in cands},
        {n: float(v) for n, v in zip(names, fo.x)},
        {n: float(s) for n, s in zip(names, sd)},
        {c.name: (float(c.lower[0]), float(c.upper[0])) for c in cands},
        {c.name: c.range_reason for c in cands},
        {c.name: c.units.get(c.name, "") for c in cands},
        list(fo.at_bound),
        corr,
        _combinations(names, cov, prob.scale),
        before,
        after,
        restart,
        time.time() - t0,
        fo.nfev,
        covariance=cov.tolist(),
        model=_calibrated(model, names, fo.x),
        trials=[tr.fingerprint() for tr in trials],
    )


def _calibrated(model: Model, names: Sequence[str], values: Sequence[float]) -> Model:
    """The model (effects included) with the fitted constants set (SI)."""
    P = model.params.copy()
    for n, v in zip(names, values):
        set_param(P, n, float(v), where="calibrate")
    return model.with_params(P)
