"""Small shared plotting helpers in the paper's style: measured solid, simulated dashed, phases shaded.

All figures are written as PNG with matplotlib's Agg backend (no display needed);
:func:`write_index` writes a plain index.html around them.  Units are whatever the
caller's series are in; every axis label carries its unit.
"""

from __future__ import annotations

import html
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

__all__ = [
    "PHASE_COLORS",
    "shade_phases",
    "plot_measured_simulated",
    "figure_channels",
    "figure_xy",
    "html_table",
    "write_index",
    "write_comparison_report",
]

#: background colour of each phase (by name, as in compare.PHASES)
PHASE_COLORS = {"resting": "#e8e8e8", "contact": "#f6d7a7", "powered_flight": "#cfe3f7", "unpowered_flight": "#d9f2d9"}


def shade_phases(
    ax, t: np.ndarray, phase: np.ndarray, names: Sequence[str], colors: Mapping[str, str] = PHASE_COLORS
) -> None:
    """Shade the time axis (s) of ax by phase code (index into names)."""
    if len(t) == 0:
        return
    edges = np.flatnonzero(np.diff(phase)) + 1
    starts, ends = np.r_[0, edges], np.r_[edges, len(t)]
    for s, e in zip(starts, ends):
        name = names[int(phase[s])]
        t1 = t[e] if e < len(t) else t[-1]
        ax.axvspan(t[s], t1, color=colors.get(name, "#eeeeee"), lw=0, zorder=0)


def plot_measured_simulated(ax, t: np.ndarray, measured: np.ndarray, simulated: np.ndarray | None, ylabel: str) -> None:
    """Measured (solid black) and simulated (dashed red) series against time (s) on ax."""
    ax.plot(t, measured, "k-", lw=1.2, label="measured")
    if simulated is not None:
        ax.plot(t, simulated, "r--", lw=1.2, label="simulated")
    ax.set_ylabel(ylabel)
    ax.grid(True, lw=0.3, alpha=0.6)


def figure_channels(
    path: str | Path,
    t: np.ndarray,
    measured: Mapping[str, np.ndarray],
    simulated: Mapping[str, np.ndarray],
    channels: Sequence[tuple[str, str]],
    phase: np.ndarray | None = None,
    phase_names: Sequence[str] = (),
    title: str = "",
) -> Path:
    """One PNG with a subplot per (key, 'label (unit)') channel versus time (s), phases shaded; returns the path."""
    fig, axes = plt.subplots(len(channels), 1, figsize=(7.5, 2.1 * len(channels) + 0.6), sharex=True, squeeze=False)
    for ax, (key, label) in zip(axes[:, 0], channels):
        if phase is not None:
            shade_phases(ax, t, phase, phase_names)
        plot_measured_simulated(ax, t, measured[key], simulated.get(key), label)
    axes[-1, 0].set_xlabel("time (s)")
    axes[0, 0].legend(loc="best", fontsize=8)
    if phase is not None and phase_names:
        from matplotlib.patches import Patch

        present = sorted(set(int(c) for c in np.unique(phase)))
        handles = [
            Patch(color=PHASE_COLORS.get(phase_names[c], "#eee"), label=phase_names[c].replace("_", " "))
            for c in present
        ]
        axes[-1, 0].legend(handles=handles, loc="best", fontsize=7, title="phase", title_fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def figure_xy(
    path: str | Path,
    x_meas: np.ndarray,
    y_meas: np.ndarray,
    x_sim: np.ndarray | None,
    y_sim: np.ndarray | None,
    xlabel: str,
    ylabel: str,
    title: str = "",
) -> Path:
    """A PNG of y against x (e.g. cross range vs range, as the paper's Fig. 7): measured solid, simulated dashed."""
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    ax.plot(x_meas, y_meas, "k-", lw=1.2, label="measured")
    if x_sim is not None and y_sim is not None:
        ax.plot(x_sim, y_sim, "r--", lw=1.2, label="simulated")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, lw=0.3, alpha=0.6)
    ax.legend(fontsize=8)
    ax.set_aspect("equal", adjustable="datalim")
    if title:
        ax.set_title(title, fontsize=10)
    return _save(fig, path)


def _save(fig, path: str | Path) -> Path:
    """Lay out, write the figure as PNG at path and free it."""
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def _fmt(v) -> str:
    if isinstance(v, float):
        return "&ndash;" if not math.isfinite(v) else f"{v:.4g}"
    return html.escape(str(v))


def html_table(headers: Sequence[str], rows: Sequence[Sequence]) -> str:
    """An HTML table (numbers to 4 significant digits, NaN as a dash)."""
    head = "".join(f"<th>{html.escape(h)}</th>" for h in headers)
    body = "".join("<tr>" + "".join(f"<td>{_fmt(c)}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def write_index(directory: str | Path, title: str, blocks: Sequence[str]) -> Path:
    """Write directory/index.html with a title and HTML blocks (already escaped); returns its path."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    style = (
        "body{font-family:sans-serif;max-width:1100px;margin:1em auto}table{border-collapse:collapse;"
        "margin:.5em 0}td,th{border:1px solid #bbb;padding:2px 6px;text-align:right}img{max-width:100%}"
    )
    text = (
        f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
        f"<style>{style}</style></head><body><h1>{html.escape(title)}</h1>\n" + "\n".join(blocks) + "</body></html>\n"
    )
    p = d / "index.html"
    p.write_text(text)
    return p


def write_comparison_report(comp, directory: str | Path) -> Path:
    """index.html + PNGs for a compare.Comparison: overall/phase/channel tables, the paper's kinds of figures per trial."""
    from rotochute_sim.analysis.channels import CHANNELS
    from rotochute_sim.analysis.phases import PHASE_TEXT, PHASES

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    blocks = [
        f"<p>Model: {html.escape(comp.model_description)}; restart: {html.escape(comp.restart)}. "
        "Error = simulated &minus; measured; "
        "measured solid, simulated dashed, phases shaded.</p>"
    ]
    blocks.append(
        "<h2>Overall</h2>"
        + html_table(
            ["position RMS (mm)", "position peak (mm)", "attitude RMS (deg)", "attitude peak (deg)"],
            [
                [
                    comp.position_stats().rms,
                    comp.position_stats().peak,
                    comp.attitude_stats().rms,
                    comp.attitude_stats().peak,
                ]
            ],
        )
    )
    blocks.append(
        "<h2>By phase</h2>"
        + html_table(
            ["phase", "samples", "position RMS (mm)", "attitude RMS (deg)"],
            [
                [PHASE_TEXT[p], comp.position_stats(p).n, comp.position_stats(p).rms, comp.attitude_stats(p).rms]
                for p in PHASES
            ],
        )
    )
    rows = []
    for c in CHANNELS:
        s = comp.channel_stats(c.key)
        rows.append(
            [f"{c.label} ({c.unit})", s.rms, s.peak if s.n else math.nan]
            + [comp.channel_stats(c.key, p).rms for p in PHASES]
        )
    blocks.append(
        "<h2>By channel (RMS unless marked)</h2>"
        + html_table(["channel", "RMS all", "peak all"] + [PHASE_TEXT[p] for p in PHASES], rows)
    )
    groups = [
        ("position", "position and altitude"),
        ("attitude", "attitude"),
        ("velocity", "body velocities"),
        ("rate", "body rates"),
        ("rotor", "rotor speed"),
    ]
    for i, tc in enumerate(comp.trials):
        stem = f"trial{i + 1:02d}"
        blocks.append(
            f"<h2>Trial {html.escape(tc.name)}</h2><p>{html.escape(tc.source)}; start: {tc.start.mode} at "
            f"t0 = {tc.start.t0:.3f} s; position RMS {tc.position_error['all'].rms:.3g} mm, attitude RMS "
            f"{tc.attitude_error['all'].rms:.3g} deg"
            + (f"; <b>diverged {html.escape(tc.diverged)}</b>" if tc.diverged else "")
            + "</p>"
        )
        for g, gtitle in groups:
            chans = [(c.key, f"{c.label} ({c.unit})") for c in CHANNELS if c.group == g]
            f = figure_channels(
                d / f"{stem}_{g}.png", tc.t, tc.measured, tc.simulated, chans, tc.phase, PHASES, f"{tc.name}: {gtitle}"
            )
            blocks.append(f"<img src='{f.name}' alt='{html.escape(gtitle)}'>")
        f = figure_xy(
            d / f"{stem}_ground_track.png",
            tc.measured["x_mm"],
            tc.measured["y_mm"],
            tc.simulated["x_mm"],
            tc.simulated["y_mm"],
            "range x (mm)",
            "cross range y (mm)",
            f"{tc.name}: cross range vs range",
        )
        blocks.append(f"<img src='{f.name}' alt='ground track'>")
    return write_index(d, "rotochute compare", blocks)
