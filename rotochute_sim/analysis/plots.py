"""Results as matplotlib figures, for a notebook or a script (``.plot()`` of the result objects).

Each function returns a ``matplotlib.figure.Figure`` made without pyplot (no global figure
state: nothing to close, safe in loops); a notebook shows it as the value of a cell, a
script saves it with ``fig.savefig(path)``. Measured is solid black, the model dashed red,
phases shaded (PHASE_COLORS, the HTML report's colours; that module sets the Agg backend
at import, which a notebook must not get, so the colours are not imported from it).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from rotochute_sim.analysis.channels import CHANNEL
from rotochute_sim.analysis.phases import PHASES
from rotochute_sim.errors import UserError

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

__all__ = [
    "DEFAULT_CHANNELS",
    "PHASE_COLORS",
    "comparison_figure",
    "diagnosis_figure",
    "fit_figure",
    "calibration_figure",
    "plan_figure",
    "trajectory_figure",
]

#: the channels a comparison figure shows unless told: where a hop's error shows first
DEFAULT_CHANNELS = ("x_mm", "altitude_mm", "pitch_deg", "rotor_speed_rpm")
#: background colour of each phase (the same as the HTML report's)
PHASE_COLORS = {"resting": "#e8e8e8", "contact": "#f6d7a7", "powered_flight": "#cfe3f7", "unpowered_flight": "#d9f2d9"}


def _figure(rows: int, cols: int, width: float, height: float) -> tuple[Figure, np.ndarray]:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    return fig, axes


def _shade(ax: Any, t: np.ndarray, phase: np.ndarray) -> None:
    """Shade ax's time axis (s) by phase code (index into PHASES)."""
    if len(t) == 0:
        return
    edges = np.flatnonzero(np.diff(phase)) + 1
    for s, e in zip(np.r_[0, edges], np.r_[edges, len(t)]):
        t1 = t[e] if e < len(t) else t[-1]
        ax.axvspan(t[s], t1, color=PHASE_COLORS[PHASES[int(phase[s])]], lw=0, zorder=0)


def _phase_legend(fig: Any, phases: np.ndarray) -> None:
    from matplotlib.patches import Patch

    present = sorted({int(c) for c in np.unique(phases)})
    handles = [Patch(color=PHASE_COLORS[PHASES[c]], label=PHASES[c].replace("_", " ")) for c in present]
    handles = [
        *handles,
        _line("k", "-", "measured"),
        _line("tab:red", "--", "model"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8, frameon=False)


def _line(color: str, ls: str, label: str) -> Any:
    from matplotlib.lines import Line2D

    return Line2D([], [], color=color, ls=ls, label=label)


def _check_channels(channels: Sequence[str]) -> list[str]:
    bad = [c for c in channels if c not in CHANNEL]
    if bad:
        raise UserError(f"plot: unknown channel {bad[0]!r}: expected one of {', '.join(CHANNEL)}")
    return list(channels)


def comparison_figure(replays: Sequence[Any], channels: Sequence[str] = DEFAULT_CHANNELS, title: str = "") -> Figure:
    """Measured vs simulated channels (rows) of each replayed trial (columns) against time (s), phases shaded."""
    channels = _check_channels(channels)
    n = max(len(replays), 1)
    fig, axes = _figure(len(channels), n, min(4.2 * n, 16.0), 1.7 * len(channels) + 0.9)
    for j, r in enumerate(replays):
        for i, key in enumerate(channels):
            ax = axes[i, j]
            _shade(ax, r.t, r.phase)
            ax.plot(r.t, r.measured[key], "k-", lw=1.0)
            ax.plot(r.t, r.simulated[key], "--", color="tab:red", lw=1.0)
            ax.grid(True, lw=0.3, alpha=0.6)
            if j == 0:
                ax.set_ylabel(f"{CHANNEL[key].label} ({CHANNEL[key].unit})", fontsize=8)
            ax.tick_params(labelsize=7)
        axes[0, j].set_title(str(r.name), fontsize=9)
        axes[-1, j].set_xlabel("time (s)", fontsize=8)
    if len(replays):
        _phase_legend(fig, np.concatenate([r.phase for r in replays]))
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def diagnosis_figure(d: Any, top: int = 8) -> Figure:
    """The candidates' output-error drop (top ``top``, best highlighted) over the residual loads of each trial (body axes, N, N m)."""
    from rotochute_sim.analysis.channels import LOAD_AXES

    rs = list(d.residuals)
    n = max(len(rs), 1)
    fig, axes = _figure(3, n, min(4.2 * n, 16.0), 8.0)
    for ax in axes[0, 1:]:
        ax.remove()
    ax = axes[0, 0]
    cands = d.candidates[:top]
    y = np.arange(len(cands))
    ax.barh(y, [c.error_drop * 100 for c in cands], color=["tab:green" if c.name == d.best else "0.6" for c in cands])
    ax.set_yticks(y, [c.name for c in cands], fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("output-error drop (%)", fontsize=8)
    ax.set_title(f"best: {d.best or 'none'}", fontsize=9)
    ax.grid(True, axis="x", lw=0.3, alpha=0.6)
    for j, r in enumerate(rs):
        rb = r.residual_body()
        for i, (sl, unit) in enumerate(((slice(0, 3), "N"), (slice(3, 6), "N m"))):
            a = axes[1 + i, j]
            _shade(a, r.t, r.phase)
            for k, name in zip(range(6)[sl], LOAD_AXES[sl]):
                a.plot(r.t, rb[:, k], lw=0.8, label=name)
            a.grid(True, lw=0.3, alpha=0.6)
            a.tick_params(labelsize=7)
            if j == 0:
                a.set_ylabel(f"residual {'force' if unit == 'N' else 'moment'} ({unit})", fontsize=8)
                a.legend(fontsize=6, loc="upper right")
        axes[1, j].set_title(str(r.trial.name), fontsize=9)
        axes[2, j].set_xlabel("time (s)", fontsize=8)
    return fig


def fit_figure(f: Any) -> Figure:
    """The fit's combined error per step it tried (mm, 10 mm per deg) and the weighted error per channel before and
    after."""
    from rotochute_sim.analysis.replay import less_text

    fig, axes = _figure(1, 2, 9.0, 3.4)
    ax = axes[0, 0]
    ax.plot(np.arange(1, len(f.history) + 1), f.history, "-o", ms=3, color="k")
    ax.set_xlabel("point evaluated (the start, then each step)", fontsize=8)
    ax.set_ylabel("weighted output error (combined, mm)", fontsize=8)
    ax.set_ylim(bottom=0)
    ax.grid(True, lw=0.3, alpha=0.6)
    ax.set_title(f"{f.effect or 'parameters'}: {less_text(f.reduction)} position error", fontsize=9)
    b, a = f.before.get("per_channel", {}), f.after.get("per_channel", {})
    keys = list(b)
    x = np.arange(len(keys))
    ax = axes[0, 1]
    ax.bar(x - 0.2, [b[k] for k in keys], 0.4, color="tab:red", label="before")
    ax.bar(x + 0.2, [a.get(k, np.nan) for k in keys], 0.4, color="tab:blue", label="after")
    ax.set_xticks(x, [f"{k}" for k in keys], fontsize=7, rotation=30, ha="right")
    ax.set_ylabel("weighted error (channel unit)", fontsize=8)
    ax.legend(fontsize=7)
    ax.grid(True, axis="y", lw=0.3, alpha=0.6)
    return fig


def calibration_figure(cal: Any) -> Figure:
    """Each calibrated constant's start (open) and fitted value (filled, 95 % interval) as a share of its range (0..1)."""
    names = list(cal.names)
    fig, axes = _figure(1, 1, 7.0, 0.35 * len(names) + 1.2)
    ax = axes[0, 0]
    y = np.arange(len(names))
    lo = np.array([cal.ranges[k][0] for k in names])
    width = np.array([cal.ranges[k][1] - cal.ranges[k][0] for k in names])
    width = np.where(width > 0, width, 1.0)
    start = (np.array([cal.start[k] for k in names]) - lo) / width
    value = (np.array([cal.values[k] for k in names]) - lo) / width
    ci = np.array([1.96 * cal.sigma[k] for k in names]) / width
    ax.axvspan(0.0, 1.0, color="0.93", zorder=0)
    ax.plot(start, y, "o", mfc="none", color="0.4", label="start")
    ax.errorbar(value, y, xerr=ci, fmt="o", color="tab:blue", label="fitted (95 %)")
    for i, k in enumerate(names):
        if k in cal.at_bound:
            ax.plot(value[i], y[i], "x", color="tab:red", ms=9)
    ax.set_yticks(y, names, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("position in the plausible range (0 = low, 1 = high)", fontsize=8)
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(True, axis="x", lw=0.3, alpha=0.6)
    return fig


def plan_figure(result: Any) -> Figure:
    """A plan's best flight as the competing explanations predict it (altitude m, ground track m, how far their
    markers part against the floor mm, and their rotor speeds over the floor's band rpm where judged); for
    constants (no predictions kept), each ranked flight's joint-interval shrink."""
    if not result.ranked:
        raise UserError("plan: no feasible flight to draw")
    best = result.ranked[0]
    if not best.predictions:
        fig, axes = _figure(1, 1, 7.5, 0.4 * len(result.ranked) + 1.3)
        ax = axes[0, 0]
        y = np.arange(len(result.ranked))
        ax.barh(y, [s.shrink for s in result.ranked], color="tab:blue")
        ax.set_yticks(y, [s.flight.describe() for s in result.ranked], fontsize=7)
        ax.invert_yaxis()
        ax.set_xlim(0.0, 1.0)
        ax.set_xlabel(f"joint interval of {', '.join(result.between)} after the flight (1 = as flown)", fontsize=8)
        ax.grid(True, axis="x", lw=0.3, alpha=0.6)
        return fig
    preds = {k: v for k, v in best.predictions.items() if k not in ("floor", "rotor_floor")}
    rotor_floor = best.predictions.get("rotor_floor")
    fig, axes = _figure(1, 4 if rotor_floor is not None else 3, 17 if rotor_floor is not None else 13, 3.8)
    axs = axes[0]
    for name, p in preds.items():
        tr = p.trajectory
        axs[0].plot(tr.t, tr.altitude, label=name)
        axs[1].plot(tr.pos_I[:, 0], -tr.pos_I[:, 1], label=name)
    (na, pa), (nb, pb) = list(preds.items())[:2]
    n = min(len(pa.t), len(pb.t))
    d = np.linalg.norm(pa.markers[:n] - pb.markers[:n], axis=2).mean(axis=1)
    axs[2].semilogy(pa.t[:n], np.maximum(d * 1e3, 1e-3), label=f"{na} vs {nb}")
    axs[2].semilogy(
        pa.t,
        np.maximum(best.predictions["floor"] * 1e3, 1e-3),
        "k:",
        label="floor (landing chaos, misfit, constants' spread)",
    )
    axs[2].axhline(0.5, color="grey", lw=0.8, label="marker noise 0.5 mm")
    axs[0].set(xlabel="time (s)", ylabel="altitude (m)", title="predicted altitude")
    axs[1].set(xlabel="x (m)", ylabel="y (m)", title="predicted ground track")
    axs[1].set_aspect("equal", adjustable="datalim")  # a vertical hop: a dot, not a squashed box
    axs[2].set(xlabel="time (s)", ylabel="marker separation (mm)", title="how far the predictions part")
    if rotor_floor is not None:  # the rotor speed is judged too: its predictions and the band of its floor
        for name, p in preds.items():
            axs[3].plot(p.t, p.rotor * 30 / np.pi, label=name)
        w = pa.rotor[: len(rotor_floor)] * 30 / np.pi
        f = rotor_floor * 30 / np.pi
        axs[3].fill_between(pa.t[: len(f)], w - f, w + f, color="grey", alpha=0.25, label=f"{na} +- floor")
        axs[3].set(xlabel="time (s)", ylabel="rotor speed (rpm)", title="predicted rotor speed")
    for a in axs:
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle(best.flight.describe(), fontsize=10)
    return fig


def trajectory_figure(frame: Any, phase: np.ndarray | None = None, title: str = "") -> Figure:
    """A model run (a trajectory_frame): altitude and range (mm), roll/pitch (deg), rotor speed and its command (rpm) against time (s)."""
    t = frame["time_s"].to_numpy()
    fig, axes = _figure(3, 1, 7.5, 6.0)
    rows = (
        (("altitude_mm", "x_mm"), "mm"),
        (("roll_deg", "pitch_deg"), "deg"),
        (("rotor_speed_rpm", "rotor_cmd_rpm"), "rpm"),
    )
    for ax, (keys, unit) in zip(axes[:, 0], rows):
        if phase is not None:
            _shade(ax, t, phase)
        for k in keys:
            ax.plot(t, frame[k].to_numpy(), lw=1.0, label=k)
        ax.set_ylabel(unit, fontsize=8)
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(True, lw=0.3, alpha=0.6)
    axes[-1, 0].set_xlabel("time (s)", fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig
