"""Results as pandas DataFrames: time series (one row per sample, phase as a column) and tables.

Behind the ``to_dataframe()`` methods of Replay, Comparison, Diagnosis, FitResult and the
API's Simulation; pandas is imported only here, when a table is asked for.
Column names carry their unit (``altitude_mm``, ``F_x_N``, ``M_y_N_m``, ``time_s``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from rotochute_sim.analysis.channels import CHANNEL, CHANNELS
from rotochute_sim.analysis.phases import PHASES
from rotochute_sim.errors import UserError

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = [
    "replay_frame",
    "comparison_frame",
    "diagnosis_frame",
    "fit_frame",
    "calibration_frame",
    "plan_frame",
    "trajectory_frame",
    "TABLES",
]

#: the tables each result offers (the first is the default of to_dataframe)
TABLES = {
    "Comparison": ("series", "channels", "trials"),
    "Diagnosis": ("candidates", "explanation", "evidence", "visibility", "where", "residual_where", "residuals"),
    "FitResult": ("params", "channels", "history"),
    "Calibration": ("constants", "combinations", "correlated"),
}


def _pd():
    import pandas as pd

    return pd


def _table(kind: str, table: str | None) -> str:
    """The table asked for (default: the first of TABLES[kind]), or a one-line error naming the valid ones."""
    names = TABLES[kind]
    if table is None:
        return names[0]
    if table not in names:
        raise UserError(f"{kind}.to_dataframe: table {table!r}: expected one of {', '.join(names)}")
    return table


def _phase_names(codes: np.ndarray, names: Sequence[str] = PHASES) -> np.ndarray:
    return np.asarray(names, dtype=object)[np.asarray(codes, dtype=int)]


def replay_frame(r: Any) -> pd.DataFrame:
    """One replay's series: time_s, trial, phase, valid, rotor_cmd_rpm, then per channel measured, simulated, error (channel units)."""
    cols: dict[str, Any] = {
        "trial": r.name,
        "time_s": r.t,
        "phase": _phase_names(r.phase),
        "valid": r.valid,
        "rotor_cmd_rpm": r.rotor_cmd_rpm,
    }
    for c in CHANNELS:
        cols[f"{c.key}_measured"] = r.measured[c.key]
        cols[f"{c.key}_simulated"] = r.simulated[c.key]
        cols[f"{c.key}_error"] = r.error(c.key)
    return _pd().DataFrame(cols)


def comparison_frame(comp: Any, table: str | None = None) -> pd.DataFrame:
    """A Comparison as a table: 'series' (every trial's samples), 'channels' (RMS and peak per channel and phase), 'trials'."""
    table = _table("Comparison", table)
    pd = _pd()
    if table == "series":
        return pd.concat([replay_frame(r) for r in comp.trials], ignore_index=True)
    if table == "channels":
        rows = []
        for c in CHANNELS:
            for p in ("all", *PHASES):
                s = comp.channel_stats(c.key, p)
                rows.append(
                    {
                        "channel": c.key,
                        "label": c.label,
                        "unit": c.unit,
                        "phase": p,
                        "n": s.n,
                        "rms": s.rms,
                        "peak": s.peak if s.n else np.nan,
                        "peak_time_s": s.peak_time_s,
                        "peak_trial": s.peak_trial,
                    }
                )
        return pd.DataFrame(rows)
    rows = []
    for r in comp.trials:
        d = r.to_json()
        rows.append(
            {
                "trial": d["name"],
                "source": d["source"],
                "restart": d["restart"],
                "duration_s": d["duration_s"],
                "restarts": len(d["restarts_s"]),
                "rms_position_mm": d["rms_position_mm"],
                "rms_attitude_deg": d["rms_attitude_deg"],
                "diverged": d["diverged"],
            }
        )
    return pd.DataFrame(rows)


def diagnosis_frame(d: Any, table: str | None = None) -> pd.DataFrame:
    """A Diagnosis as a table: 'candidates' (the first step's ranking), 'explanation' (the stepwise selection),
    'evidence' (residual per block over its noise floor), 'visibility' (each effect left out: how much it moves the
    motion at its typical size, the smallest size the trials could show), 'where' (output error by phase and channel),
    'residual_where' (residual load by phase and axis), 'residuals' (residual loads per sample, body axes, N and N m)."""
    table = _table("Diagnosis", table)
    pd = _pd()
    if table == "candidates":
        rows = []
        for rank, c in enumerate(d.candidates, 1):
            rows.append(
                {
                    "rank": rank,
                    "candidate": c.name,
                    "kind": c.kind,
                    "explained": c.explained,
                    "error_drop": c.error_drop if c.replayed else None,
                    "replayed": c.replayed,
                    "score": c.score,
                    "params": dict(c.params),
                    "rms_position_mm_after": c.after.get("rms_position_mm"),
                    "rms_attitude_deg_after": c.after.get("rms_attitude_deg"),
                    "best": c.name == d.best,
                }
            )
        return pd.DataFrame(rows)
    if table == "explanation":  # the stepwise search's selection, in order
        steps = d.to_json().get("explanation", [])
        return pd.DataFrame(
            [
                {
                    "step": i,
                    "name": s["name"],
                    "kind": s["kind"],
                    "params": s["params"],
                    "gain": s["gain"],
                    "rms_position_mm_after": (s.get("error_after") or {}).get("rms_position_mm"),
                    "rms_attitude_deg_after": (s.get("error_after") or {}).get("rms_attitude_deg"),
                    "confounded_with": s.get("confounded_with"),
                    "found_by": s.get("found_by"),
                }
                for i, s in enumerate(steps, 1)
            ],
            columns=[
                "step",
                "name",
                "kind",
                "params",
                "gain",
                "rms_position_mm_after",
                "rms_attitude_deg_after",
                "confounded_with",
                "found_by",
            ],
        )
    if table == "evidence":  # residual load per phase x axis block against its noise floor
        return pd.DataFrame(list(d.to_json().get("evidence", [])))
    if table == "visibility":  # each effect left out at its typical size (discovery.visibility)
        cols = ["name", "typical", "moves_mm", "needs_mm", "smallest_share", "smallest", "seen"]
        cols += ["error_at_typical_mm", "error_without_mm", "pays"]
        return pd.DataFrame([v.to_dict() for v in d.visibility], columns=cols)
    if table in ("where", "residual_where"):
        return pd.DataFrame(list(getattr(d, table)))
    from rotochute_sim.analysis.channels import LOAD_AXES

    frames = []
    for r in d.residuals:
        rb = r.residual_body()
        cols: dict[str, Any] = {"trial": r.trial.name, "time_s": r.t, "phase": _phase_names(r.phase)}
        for i, a in enumerate(LOAD_AXES):
            cols[f"{a}_{'N' if a.startswith('F') else 'N_m'}"] = rb[:, i]
        frames.append(pd.DataFrame(cols))
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def fit_frame(f: Any, table: str | None = None) -> pd.DataFrame:
    """A FitResult as a table: 'params' (fitted SI values, 95 % half-widths), 'channels' (weighted error before/after), 'history'."""
    table = _table("FitResult", table)
    pd = _pd()
    if table == "params":
        return pd.DataFrame(
            [
                {
                    "name": n,
                    "kind": "effect" if n in f.effect_values else "parameter",
                    "value": v,
                    "ci95": f.ci95.get(n, np.nan),
                }
                for n, v in f.params.items()
            ]
        )
    if table == "channels":
        b, a = f.before.get("per_channel", {}), f.after.get("per_channel", {})
        return pd.DataFrame(
            [{"channel": k, "unit": CHANNEL[k].unit, "before": b[k], "after": a.get(k, np.nan)} for k in b]
        )
    return pd.DataFrame({"evaluation": np.arange(1, len(f.history) + 1), "combined_error_mm": f.history})


def calibration_frame(cal: Any, table: str | None = None) -> pd.DataFrame:
    """A Calibration as a table: 'constants' (start, fitted, sigma, 95 % half-width, range, SI), 'combinations', 'correlated'."""
    table = _table("Calibration", table)
    pd = _pd()
    if table == "constants":
        return pd.DataFrame(
            [
                {
                    "name": k,
                    "start": cal.start[k],
                    "value": cal.values[k],
                    "sigma": cal.sigma[k],
                    "ci95": 1.96 * cal.sigma[k],
                    "low": cal.ranges[k][0],
                    "high": cal.ranges[k][1],
                    "file_unit": cal.units.get(k, ""),
                    "at_bound": k in cal.at_bound,
                }
                for k in cal.names
            ]
        )
    if table == "combinations":
        return pd.DataFrame(
            [
                {
                    "sigma": c["sigma"],
                    "verdict": c["verdict"],
                    "terms": " ".join(f"{w:+.2f} {n}" for n, w in c["terms"]),
                }
                for c in cal.combinations
            ]
        )
    return pd.DataFrame(list(cal.correlated), columns=["a", "b", "correlation"])


def plan_frame(result: Any) -> pd.DataFrame:
    """A plan's ranked flights: rank, kind, the settings (rpm, s, deg, m), score, separation mm (NaN for constants),
    rotor separation rpm (NaN where not judged), interval shrink, why."""
    rows = []
    for i, (s, d) in enumerate(zip(result.ranked, result.to_dict()["trials"]), 1):  # the --json entries
        rows.append(
            {
                "rank": i,
                "kind": d["kind"],
                **d["settings"],
                "duration_s": d["duration_s"],
                "score": d["score"],
                "separation_mm": np.nan if d["predicted_separation_mm"] is None else d["predicted_separation_mm"],
                "rotor_separation_rpm": np.nan if s.rotor_rpm is None else d["predicted_rotor_separation_rpm"],
                "interval_shrink": d["interval_shrink"],
                "why": d["why"],
            }
        )
    return _pd().DataFrame(rows)


def trajectory_frame(tr: Any, phase: np.ndarray | None = None) -> pd.DataFrame:
    """A model run's samples in the channels' units (mm, deg, m/s, deg/s, rpm) with commands and, if given, the phase."""
    from rotochute_sim.analysis.channels import channels_from_states
    from rotochute_sim.model.params import RPM

    ch = channels_from_states(tr.pos_I, tr.euler, tr.vel_B, tr.omega_B, tr.rotor_speed)
    cols: dict[str, Any] = {"time_s": tr.t}
    if phase is not None:
        cols["phase"] = _phase_names(phase)
    cols.update(ch)
    cols["rotor_cmd_rpm"] = np.asarray(tr.rotor_cmd, float) / RPM
    cols["servo_cmd_deg"] = np.degrees(np.asarray(tr.psi_cmd, float))
    return _pd().DataFrame(cols)
