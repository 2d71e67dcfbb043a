"""What a page needs from a result, as plain data: the adapters (adapters.py) fill these, the pages read only these.

A view is saved beside its page (``view.json.gz``) so that the story page can be composed
later from the command pages' folders without running anything again.
"""

from __future__ import annotations

import dataclasses
import gzip
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


@dataclass
class Channel:
    """One drawn quantity: key, label, unit, group."""

    key: str
    label: str
    unit: str
    group: str


@dataclass
class TrialSeries:
    """One trial over time (s): measured and model series by channel key, phase codes into phase_names."""

    name: str
    t: np.ndarray
    measured: dict[str, np.ndarray]
    models: dict[str, dict[str, np.ndarray]]  # model label ("before", "after", ...) -> channel -> series
    phase: np.ndarray
    phase_names: list[str]
    held_out: bool = False
    restarts: dict[str, list[float]] = field(default_factory=dict)  # model label -> times the model restarted, s


@dataclass
class PhaseRow:
    """Errors of one phase: duration (s) and RMS position (mm) / attitude (deg) per model label."""

    phase: str
    duration_s: float
    position_mm: dict[str, float]
    attitude_deg: dict[str, float]


@dataclass
class ComparisonView:
    """A comparison of one model (or more, merged) with trials."""

    model: str
    channels: list[Channel]
    trials: list[TrialSeries]
    position_mm: dict[str, float]  # model label -> RMS
    attitude_deg: dict[str, float]
    position_peak_mm: dict[str, float]
    attitude_peak_deg: dict[str, float]
    phases: list[PhaseRow]
    channel_rms: dict[str, dict[str, float]]  # model label -> channel -> RMS
    per_trial: dict[str, dict[str, tuple[float, float]]] = field(default_factory=dict)  # label -> trial -> (mm, deg)
    notes: list[str] = field(default_factory=list)


@dataclass
class Step:
    """One point of a falling error: a label, the RMS position (mm) and attitude (deg) pooled, per trial, and held out."""

    label: str
    position_mm: float
    attitude_deg: float
    trials: dict[str, tuple[float, float]] = field(default_factory=dict)  # trial -> (mm, deg)
    held_out: dict[str, tuple[float, float]] = field(default_factory=dict)  # trial -> (mm, deg) on a held-out fit
    detail: str = ""


@dataclass
class ResidualSeries:
    """Residual loads of one trial: (N,6) residual, noise band (phases,6) one sigma per phase and axis, the explanation's loads (N,6) or None."""

    name: str
    t: np.ndarray
    residual: np.ndarray
    band: np.ndarray | None
    explained: np.ndarray | None
    phase: np.ndarray
    phase_names: list[str]
    axes: list[str]
    units: list[str]
    explained_label: str = ""


@dataclass
class DiagnosisView:
    """A diagnosis: the verdict, the steps of the explanation, candidates and residual loads."""

    verdict: str
    best: str | None
    steps: list[Step]
    candidates: list[dict[str, Any]]  # name, kind, explained, error_drop, params (SI), shown (in their files' units)
    residuals: list[ResidualSeries]
    where: list[dict[str, Any]]
    confounded: list[list[str]] = field(default_factory=list)
    #: the effects left out, each as diagnose --json's "visibility" gives it (discovery.visibility.Visibility.to_dict)
    visibility: list[dict[str, Any]] = field(default_factory=list)


@dataclass
class FitView:
    """A fit (or a calibration): what was fitted, the error per evaluation, values with intervals, before/after."""

    title: str
    params: dict[str, float]
    ci95: dict[str, float]
    before: dict[str, float]  # rms_position_mm, rms_attitude_deg
    after: dict[str, float]
    per_channel: dict[str, dict[str, float]]  # "before"/"after" -> channel -> RMS (mm or deg)
    evaluations: list[Step]  # every model evaluation of the least squares
    warnings: list[str]
    held_out: list[str] = field(default_factory=list)
    #: "before"/"after" -> phase -> {"rms_position_mm", "rms_attitude_deg"} (a calibration's; empty for a fit)
    per_phase: dict[str, dict[str, dict[str, float | None]]] = field(default_factory=dict)


@dataclass
class PlanView:
    """A plan: candidate trials ranked best first, each with its commands, score, words and predicted separation (mm)."""

    between: list[str]
    trials: list[
        dict[str, Any]
    ]  # commands: {"time_s", "rotor_speed_cmd_rpm", "servo_cmd_deg"} lists; score; why; predicted_separation_mm
    mode: str = "discriminate"  # or "parameters": the trials shrink the joint interval of ``between`` (interval_shrink)


# ---- saving -----------------------------------------------------------------------------------
_KINDS = {
    c.__name__: c
    for c in (Channel, TrialSeries, PhaseRow, ComparisonView, Step, ResidualSeries, DiagnosisView, FitView, PlanView)
}


def _enc(o: Any) -> Any:
    if dataclasses.is_dataclass(o):
        return {"__view__": type(o).__name__, **{f.name: _enc(getattr(o, f.name)) for f in dataclasses.fields(o)}}
    if isinstance(o, np.ndarray):
        return {
            "__nd__": np.where(np.isfinite(o), o, None).tolist() if o.dtype.kind == "f" else o.tolist(),
            "dtype": o.dtype.str,
        }
    if isinstance(o, dict):
        return {str(k): _enc(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_enc(v) for v in o]
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, float) and o != o:
        return None
    return o


def _dec(o: Any) -> Any:
    if isinstance(o, dict):
        if "__nd__" in o:
            return np.array([np.nan if v is None else v for v in _flat(o["__nd__"])], dtype=o["dtype"]).reshape(
                _shape(o["__nd__"])
            )
        if "__view__" in o:
            cls = _KINDS[o["__view__"]]
            return cls(**{k: _dec(v) for k, v in o.items() if k != "__view__"})
        return {k: _dec(v) for k, v in o.items()}
    if isinstance(o, list):
        return [_dec(v) for v in o]
    return o


def _flat(x):
    if isinstance(x, list):
        for v in x:
            yield from _flat(v)
    else:
        yield x


def _shape(x) -> tuple[int, ...]:
    s = []
    while isinstance(x, list):
        s.append(len(x))
        x = x[0] if x else None
    return tuple(s)


def save_view(view: Any, path: str | Path) -> Path:
    """Write a view as gzipped JSON (arrays as lists, NaN as null)."""
    p = Path(path)
    with gzip.open(p, "wt", encoding="utf-8") as f:
        json.dump(_enc(view), f, separators=(",", ":"))
    return p


def load_view(path: str | Path) -> Any:
    """Read a view written by save_view."""
    with gzip.open(Path(path), "rt", encoding="utf-8") as f:
        return _dec(json.load(f))
