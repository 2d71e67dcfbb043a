"""The figures of the reports: interactive (plotly, drawn in the page) and static (matplotlib PNG + SVG for a paper).

Measured is solid black, the model as given dashed red, the fitted model blue; phases shaded
(display.phase_runs); attitude continuous (display.display_attitude). Every axis label
carries its unit.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from rotochute_sim.reports.display import decimate, display_attitude, phase_runs
from rotochute_sim.reports.views import Channel, ResidualSeries, Step, TrialSeries

MEASURED = "#111111"
#: colour and dash of each model label; others take the fallbacks in order
MODEL_STYLE = {"before": ("#d62728", "dash"), "after": ("#1f77b4", "solid"), "model": ("#d62728", "dash")}
_FALLBACK = [("#2ca02c", "dot"), ("#9467bd", "dashdot"), ("#8c564b", "longdash")]
MODEL_TEXT = {"before": "model as given", "after": "model fitted", "model": "model"}
#: held-out lines of the error-per-step figures, one colour each (the first: the held-out trials, or every term refitted)
HELD_COLORS = ("#ff7f0e", "#8c564b", "#e377c2", "#bcbd22")
#: background colour of each phase, by name with spaces (compare's and residuals' names both)
PHASE_COLORS = {
    "resting": "#e6e6e6",
    "ground": "#e6e6e6",
    "contact": "#f6d7a7",
    "impact": "#f6d7a7",
    "powered flight": "#cfe3f7",
    "unpowered flight": "#d9f2d9",
}
_MPL_DASH = {"dash": "--", "solid": "-", "dot": ":", "dashdot": "-.", "longdash": (0, (8, 3))}


def style(label: str, i: int = 0) -> tuple[str, str]:
    """(colour, plotly dash) of a model label."""
    return MODEL_STYLE.get(label, _FALLBACK[i % len(_FALLBACK)])


def phase_color(name: str) -> str:
    """Shade of a phase name (either spelling)."""
    return PHASE_COLORS.get(name.replace("_", " "), "#eeeeee")


def _layout(fig: go.Figure, height: int, title: str = "") -> go.Figure:
    fig.update_layout(
        height=height,
        autosize=True,
        margin=dict(l=70, r=20, t=90 if title else 50, b=45),
        title=dict(text=title, font=dict(size=15), x=0.01, xanchor="left", y=0.995, yanchor="top", yref="container")
        if title
        else None,
        template="plotly_white",
        legend=dict(orientation="h", yanchor="bottom", y=1.0, x=0, font=dict(size=11)),
        hovermode="x unified",
    )
    return fig


def _shade(fig: go.Figure, runs: Sequence[tuple[float, float, str]]) -> None:
    """Phase runs as full-height rectangles behind every subplot, and one legend entry per phase."""
    shapes = [
        dict(
            type="rect",
            xref="x",
            yref="paper",
            x0=a,
            x1=b,
            y0=0,
            y1=1,
            fillcolor=phase_color(n),
            opacity=0.6,
            line_width=0,
            layer="below",
        )
        for a, b, n in runs
    ]
    fig.update_layout(shapes=shapes)
    for n in dict.fromkeys(n for _, _, n in runs):
        fig.add_trace(
            go.Scatter(
                x=[None],
                y=[None],
                mode="markers",
                marker=dict(symbol="square", size=12, color=phase_color(n)),
                name=n.replace("_", " "),
                legendgroup="phases",
                hoverinfo="skip",
            )
        )


def channels_figure(ts: TrialSeries, channels: Sequence[Channel], title: str = "") -> go.Figure:
    """Measured and model series of one trial, a subplot per channel, shared zoomable time axis, phases shaded."""
    meas, models = display_attitude(ts.measured, ts.models, ts.t, ts.restarts)
    fig = make_subplots(rows=len(channels), cols=1, shared_xaxes=True, vertical_spacing=0.012)
    sl = decimate(len(ts.t))
    t = ts.t[sl]
    for i, c in enumerate(channels):
        row = i + 1
        fig.add_trace(
            go.Scatter(
                x=t,
                y=meas[c.key][sl],
                name="measured",
                legendgroup="measured",
                showlegend=i == 0,
                line=dict(color=MEASURED, width=1.4),
            ),
            row=row,
            col=1,
        )
        for j, (label, ch) in enumerate(models.items()):
            if c.key not in ch:
                continue
            col, dash = style(label, j)
            fig.add_trace(
                go.Scatter(
                    x=t,
                    y=ch[c.key][sl],
                    name=MODEL_TEXT.get(label, label),
                    legendgroup=label,
                    showlegend=i == 0,
                    line=dict(color=col, width=1.3, dash=dash),
                ),
                row=row,
                col=1,
            )
        fig.update_yaxes(title_text=f"{c.label}<br>({c.unit})", title_font=dict(size=11), row=row, col=1)
    fig.update_xaxes(title_text="time (s)", row=len(channels), col=1)
    _shade(fig, phase_runs(ts.t, ts.phase, ts.phase_names))
    return _layout(fig, 110 + 135 * len(channels), title)


def steps_figure(steps: Sequence[Step], title: str = "", x_title: str = "") -> go.Figure:
    """Position (mm) and attitude (deg) error after each step: pooled (thick), each trial (thin), held out (dashed, x)."""
    fig = make_subplots(rows=1, cols=2, subplot_titles=("position error (mm RMS)", "attitude error (deg RMS)"))
    x = [s.label for s in steps]
    for col, idx in ((1, 0), (2, 1)):
        pooled = [s.position_mm if idx == 0 else s.attitude_deg for s in steps]
        fig.add_trace(
            go.Scatter(
                x=x,
                y=pooled,
                mode="lines+markers",
                name="all trials",
                legendgroup="all",
                showlegend=col == 1,
                line=dict(color=MEASURED, width=3),
            ),
            row=1,
            col=col,
        )
        names = list(dict.fromkeys(n for s in steps for n in s.trials))
        for k, n in enumerate(names):
            y = [s.trials[n][idx] if n in s.trials else None for s in steps]
            fig.add_trace(
                go.Scatter(
                    x=x,
                    y=y,
                    mode="lines+markers",
                    name=n,
                    legendgroup=f"t{k}",
                    showlegend=col == 1,
                    line=dict(width=1.2),
                    marker=dict(size=6),
                ),
                row=1,
                col=col,
            )
        held = list(dict.fromkeys(n for s in steps for n in s.held_out))
        for k, n in enumerate(held):
            y = [s.held_out[n][idx] if n in s.held_out else None for s in steps]
            fig.add_trace(
                go.Scatter(
                    x=x,
                    y=y,
                    mode="lines+markers",
                    name=f"{n} (held out)",
                    legendgroup=f"h{k}",
                    showlegend=col == 1,
                    line=dict(width=1.5, dash="dash", color=HELD_COLORS[k % len(HELD_COLORS)]),
                    marker=dict(symbol="x", size=9),
                    connectgaps=True,
                ),
                row=1,
                col=col,
            )
        fig.update_yaxes(rangemode="tozero", row=1, col=col)
        if x_title:
            fig.update_xaxes(title_text=x_title, row=1, col=col)
    _layout(fig, 380, title)
    fig.update_layout(hovermode="closest", legend=dict(y=-0.25, yanchor="top"), margin=dict(b=90))
    return fig


def residual_figure(rs: ResidualSeries, title: str = "") -> go.Figure:
    """Residual loads of one trial per axis (grey), its noise band (+-1 sigma, shaded), the explanation's loads (orange), phases shaded."""
    fig = make_subplots(rows=len(rs.axes), cols=1, shared_xaxes=True, vertical_spacing=0.012)
    sl = decimate(len(rs.t))
    t = rs.t[sl]
    runs = phase_runs(rs.t, rs.phase, rs.phase_names)
    band = band_series(rs, runs)
    for i, (ax, unit) in enumerate(zip(rs.axes, rs.units)):
        row = i + 1
        if band is not None:
            b = band[sl, i]
            fig.add_trace(
                go.Scatter(
                    x=np.r_[t, t[::-1]],
                    y=np.r_[b, -b[::-1]],
                    fill="toself",
                    fillcolor="rgba(120,120,120,0.25)",
                    line=dict(width=0),
                    name="noise band (1 sigma)",
                    legendgroup="band",
                    showlegend=i == 0,
                    hoverinfo="skip",
                ),
                row=row,
                col=1,
            )
        fig.add_trace(
            go.Scatter(
                x=t,
                y=rs.residual[sl, i],
                name="residual load",
                legendgroup="res",
                showlegend=i == 0,
                line=dict(color="#555555", width=1.0),
            ),
            row=row,
            col=1,
        )
        if rs.explained is not None:
            fig.add_trace(
                go.Scatter(
                    x=t,
                    y=rs.explained[sl, i],
                    name=rs.explained_label or "explanation",
                    legendgroup="exp",
                    showlegend=i == 0,
                    line=dict(color="#ff7f0e", width=1.6),
                ),
                row=row,
                col=1,
            )
        fig.update_yaxes(title_text=f"{ax}<br>({unit})", title_font=dict(size=11), row=row, col=1)
    fig.update_xaxes(title_text="time (s)", row=len(rs.axes), col=1)
    _shade(fig, runs)
    return _layout(fig, 110 + 120 * len(rs.axes), title)


#: colours of the visibility bars: an effect the trials could show at its typical size, one they cannot
SEEN, UNSEEN = "#1f77b4", "#d62728"


def _visible_rows(rows: Sequence[dict]) -> list[tuple[str, float, bool]]:
    """(name, smallest share of the typical size, seen) of each visibility entry with a finite bound, most
    visible first."""
    out = [(r["name"], float(r["smallest_share"]), bool(r["seen"])) for r in rows if r.get("smallest_share")]
    return sorted(out, key=lambda x: x[1])


def visibility_figure(rows: Sequence[dict], title: str = "") -> go.Figure:
    """The smallest size of each effect left out that the trials could show, as a share of its typical size (log
    axis; right of 1: the trials cannot show it at its typical size)."""
    vis = _visible_rows(rows)
    fig = go.Figure(
        go.Bar(
            x=[v for _, v, _ in vis],
            y=[n for n, _, _ in vis],
            orientation="h",
            marker_color=[SEEN if s else UNSEEN for _, _, s in vis],
            hovertemplate="%{y}: shows from %{x:.2f} x its typical size<extra></extra>",
        )
    )
    fig.add_vline(x=1.0, line=dict(color=MEASURED, dash="dash"), annotation_text="typical size")
    fig.update_xaxes(type="log", title_text="smallest size the trials could show (share of the typical size)")
    fig.update_yaxes(autorange="reversed")
    return _layout(fig, 120 + 34 * max(len(vis), 1), title)


def phase_rows(per_phase: dict) -> list[tuple[str, list[float | None], list[float | None]]]:
    """(phase, [before, after] position mm, [before, after] attitude deg) of each phase in a before/after summary
    (None where a side lacks it): the rows of the per-phase figure and of the fit page's table."""
    b, a = per_phase.get("before") or {}, per_phase.get("after") or {}
    return [
        (
            ph,
            [e.get("rms_position_mm"), (a.get(ph) or {}).get("rms_position_mm")],
            [e.get("rms_attitude_deg"), (a.get(ph) or {}).get("rms_attitude_deg")],
        )
        for ph, e in b.items()
    ]


def phase_error_figure(per_phase: dict, title: str = "") -> go.Figure:
    """Position (mm RMS) and attitude (deg RMS) error per phase, the model as given beside the fitted one: where the
    error went (a pooled error can fall while one phase's rises)."""
    rows = phase_rows(per_phase)
    fig = make_subplots(rows=1, cols=2, subplot_titles=("position error (mm RMS)", "attitude error (deg RMS)"))
    names = [ph.replace("_", " ") for ph, _, _ in rows]
    for col in (1, 2):
        for k, label in enumerate(("before", "after")):
            colour, _ = style(label)
            fig.add_trace(
                go.Bar(
                    x=names,
                    y=[r[col][k] for r in rows],
                    name=MODEL_TEXT[label],
                    legendgroup=label,
                    showlegend=col == 1,
                    marker_color=colour,
                    hovertemplate="%{x}: %{y:.3g}<extra>" + MODEL_TEXT[label] + "</extra>",
                ),
                row=1,
                col=col,
            )
    _layout(fig, 360, title)
    fig.update_layout(barmode="group", hovermode="closest")
    return fig


def export_phase_error(per_phase: dict, stem: Path) -> list[Path]:
    """A paper figure (PNG + SVG) of phase_error_figure: the error per phase before and after."""
    plt = _mpl()
    rows = phase_rows(per_phase)
    fig, axes = plt.subplots(1, 2, figsize=(7.0, 2.6))
    x = np.arange(len(rows))
    for ax, col, ylab in zip(axes, (1, 2), ("position error (mm RMS)", "attitude error (deg RMS)")):
        for k, label in enumerate(("before", "after")):
            y = [np.nan if r[col][k] is None else r[col][k] for r in rows]
            ax.bar(x + (k - 0.5) * 0.38, y, 0.38, color=style(label)[0], label=MODEL_TEXT[label])
        ax.set_xticks(x, [ph.replace("_", " ") for ph, _, _ in rows], fontsize=7, rotation=15)
        ax.set_ylabel(ylab, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(True, axis="y", lw=0.3, alpha=0.6)
    axes[0].legend(fontsize=7)
    return _save(fig, stem)


def band_series(rs: ResidualSeries, runs: Sequence[tuple[float, float, str]]) -> np.ndarray | None:
    """The noise band (N,6) along the trial: each shaded phase run carries its phase's band."""
    if rs.band is None:
        return None
    out = np.zeros((len(rs.t), rs.band.shape[1]))
    for a, b, name in runs:
        out[(rs.t >= a) & (rs.t <= b)] = rs.band[rs.phase_names.index(name)]
    return out


def broken(ts: TrialSeries, label: str, key: str, sl: slice = slice(None)) -> np.ndarray:
    """A model's series (decimated by sl) with a gap before each of its restarts (no line from where it was to where it restarts)."""
    t = ts.t[sl]
    y = np.asarray(ts.models[label][key], dtype=float)[sl].copy()
    k = np.searchsorted(t, ts.restarts.get(label) or [])
    y[k[(k > 0) & (k <= len(y))] - 1] = np.nan
    return y


def ground_track_figure(ts: TrialSeries, title: str = "") -> go.Figure:
    """Cross range against range (mm, equal scales): measured and each model."""
    fig = go.Figure()
    sl = decimate(len(ts.t))
    fig.add_trace(
        go.Scatter(
            x=ts.measured["x_mm"][sl], y=ts.measured["y_mm"][sl], name="measured", line=dict(color=MEASURED, width=1.6)
        )
    )
    for j, label in enumerate(ts.models):
        col, dash = style(label, j)
        fig.add_trace(
            go.Scatter(
                x=broken(ts, label, "x_mm", sl),
                y=broken(ts, label, "y_mm", sl),
                name=MODEL_TEXT.get(label, label),
                line=dict(color=col, dash=dash, width=1.4),
            )
        )
    fig.update_xaxes(title_text="range x (mm)")
    fig.update_yaxes(title_text="cross range y (mm)", scaleanchor="x", scaleratio=1)
    _layout(fig, 460, title)
    fig.update_layout(hovermode="closest")
    return fig


def flight_3d_figure(ts: TrialSeries, title: str = "") -> go.Figure:
    """The flight in 3-D (mm): range, cross range, altitude; measured and each model."""
    fig = go.Figure()
    sl = decimate(len(ts.t), 1500)
    keys = ("x_mm", "y_mm", "altitude_mm")
    series = [("measured", {k: ts.measured[k][sl] for k in keys}, MEASURED, "solid")] + [
        (MODEL_TEXT.get(lb, lb), {k: broken(ts, lb, k, sl) for k in keys}, *style(lb, j))
        for j, lb in enumerate(ts.models)
    ]
    for name, ch, col, dash in series:
        fig.add_trace(
            go.Scatter3d(
                x=ch["x_mm"],
                y=ch["y_mm"],
                z=ch["altitude_mm"],
                mode="lines",
                name=name,
                line=dict(color=col, width=4, dash=dash),
            )
        )
    fig.update_layout(
        scene=dict(
            xaxis_title="range x (mm)",
            yaxis_title="cross range y (mm)",
            zaxis_title="altitude (mm)",
            aspectmode="data",
        )
    )
    _layout(fig, 560, title)
    fig.update_layout(hovermode="closest")
    return fig


def plan_figure(trials: Sequence[dict]) -> go.Figure:
    """The commands of the planned trials (best first): rotor speed (rpm) and internal-mass angle (deg) against time (s)."""
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.05)
    for i, tr in enumerate(trials[:5]):
        c = tr.get("commands") or {}
        t = c.get("time_s") or []
        shape = "hv"
        width = 3 if i == 0 else 1.2
        name = f"#{i + 1}" + (" (best)" if i == 0 else "")
        fig.add_trace(
            go.Scatter(
                x=t,
                y=c.get("rotor_speed_cmd_rpm") or [],
                name=name,
                legendgroup=name,
                line=dict(shape=shape, width=width),
            ),
            row=1,
            col=1,
        )
        fig.add_trace(
            go.Scatter(
                x=t,
                y=c.get("servo_cmd_deg") or [],
                name=name,
                legendgroup=name,
                showlegend=False,
                line=dict(shape=shape, width=width),
            ),
            row=2,
            col=1,
        )
    fig.update_yaxes(title_text="rotor command (rpm)", row=1, col=1)
    fig.update_yaxes(title_text="internal mass (deg)", row=2, col=1)
    fig.update_xaxes(title_text="time (s)", row=2, col=1)
    return _layout(fig, 460)


# ---- static exports (matplotlib) ----------------------------------------------------------------
def _mpl():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, stem: Path, layout: bool = True) -> list[Path]:
    """Write the figure as stem.png (150 dpi) and stem.svg, free it; returns both paths."""
    if layout:
        fig.tight_layout()
    out = [stem.with_suffix(".png"), stem.with_suffix(".svg")]
    fig.savefig(out[0], dpi=150)
    fig.savefig(out[1])
    _mpl().close(fig)
    return out


def _mpl_shade(ax, runs) -> None:
    for a, b, n in runs:
        ax.axvspan(a, b, color=phase_color(n), lw=0, zorder=0)


def export_channels(ts: TrialSeries, channels: Sequence[Channel], stem: Path) -> list[Path]:
    """A paper figure (PNG + SVG at stem) of one trial's channels: measured, models, phases shaded; returns the paths."""
    from matplotlib.patches import Patch

    plt = _mpl()
    meas, models = display_attitude(ts.measured, ts.models, ts.t, ts.restarts)
    runs = phase_runs(ts.t, ts.phase, ts.phase_names)
    fig, axes = plt.subplots(len(channels), 1, figsize=(7.0, 1.45 * len(channels) + 0.8), sharex=True, squeeze=False)
    for ax, c in zip(axes[:, 0], channels):
        _mpl_shade(ax, runs)
        ax.plot(ts.t, meas[c.key], color=MEASURED, lw=1.0, label="measured")
        for j, (label, ch) in enumerate(models.items()):
            col, dash = style(label, j)
            ax.plot(ts.t, ch[c.key], color=col, ls=_MPL_DASH[dash], lw=1.0, label=MODEL_TEXT.get(label, label))
        ax.set_ylabel(f"{c.label}\n({c.unit})", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(True, lw=0.3, alpha=0.6)
    axes[-1, 0].set_xlabel("time (s)", fontsize=8)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    handles += [Patch(color=phase_color(n), label=n.replace("_", " ")) for n in dict.fromkeys(n for _, _, n in runs)]
    fig.legend(handles=handles, loc="upper center", ncol=min(len(handles), 4), fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.5 / (1.45 * len(channels) + 0.8)))  # room for the legend on top
    return _save(fig, stem, layout=False)


def export_steps(steps: Sequence[Step], stem: Path, x_title: str = "") -> list[Path]:
    """A paper figure (PNG + SVG) of the error after each step: pooled, per trial, held out marked."""
    plt = _mpl()
    fig, axs = plt.subplots(1, 2, figsize=(7.0, 2.8))
    x = np.arange(len(steps))
    for ax, idx, yl in ((axs[0], 0, "position error (mm RMS)"), (axs[1], 1, "attitude error (deg RMS)")):
        ax.plot(
            x,
            [s.position_mm if idx == 0 else s.attitude_deg for s in steps],
            "-o",
            color=MEASURED,
            lw=2.2,
            ms=4,
            label="all trials",
        )
        for n in dict.fromkeys(n for s in steps for n in s.trials):
            ax.plot(x, [s.trials[n][idx] if n in s.trials else np.nan for s in steps], "-o", lw=0.9, ms=3, label=n)
        for k, n in enumerate(dict.fromkeys(n for s in steps for n in s.held_out)):
            ax.plot(
                x,
                [s.held_out[n][idx] if n in s.held_out else np.nan for s in steps],
                "--x",
                color=HELD_COLORS[k % len(HELD_COLORS)],
                lw=1.2,
                label=f"{n} (held out)",
            )
        ax.set_ylabel(yl, fontsize=8)
        ax.set_ylim(bottom=0)
        ax.set_xticks(
            x,
            [s.label for s in steps],
            fontsize=7,
            rotation=30 if len(steps) > 3 else 0,
            ha="right" if len(steps) > 3 else "center",
        )
        ax.tick_params(labelsize=7)
        ax.grid(True, lw=0.3, alpha=0.6)
        if x_title:
            ax.set_xlabel(x_title, fontsize=8)
    axs[0].legend(fontsize=6)
    return _save(fig, stem)


def export_visibility(rows: Sequence[dict], stem: Path) -> list[Path]:
    """A paper figure (PNG + SVG) of visibility_figure: each effect's smallest size shown, share of typical (log)."""
    plt = _mpl()
    vis = _visible_rows(rows)
    fig, ax = plt.subplots(figsize=(6.0, 0.9 + 0.28 * max(len(vis), 1)))
    y = np.arange(len(vis))
    ax.barh(y, [v for _, v, _ in vis], color=[SEEN if s else UNSEEN for _, _, s in vis])
    ax.axvline(1.0, color=MEASURED, ls="--", lw=1.0)
    ax.text(1.0, 1.0, " typical size", transform=ax.get_xaxis_transform(), fontsize=7, va="bottom")
    ax.set_xscale("log")
    ax.set_yticks(y, [n for n, _, _ in vis], fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("smallest size the trials could show (share of the typical size)", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(True, axis="x", lw=0.3, alpha=0.6)
    return _save(fig, stem)


def export_residuals(rs: ResidualSeries, stem: Path) -> list[Path]:
    """A paper figure (PNG + SVG) of one trial's residual loads with noise band and the explanation's loads."""
    plt = _mpl()
    runs = phase_runs(rs.t, rs.phase, rs.phase_names)
    band = band_series(rs, runs)
    fig, axes = plt.subplots(len(rs.axes), 1, figsize=(7.0, 1.3 * len(rs.axes) + 0.6), sharex=True, squeeze=False)
    for i, ax in enumerate(axes[:, 0]):
        _mpl_shade(ax, runs)
        if band is not None:
            ax.fill_between(rs.t, -band[:, i], band[:, i], color="0.6", alpha=0.4, lw=0, label="noise band (1 sigma)")
        ax.plot(rs.t, rs.residual[:, i], color="0.3", lw=0.7, label="residual load")
        if rs.explained is not None:
            ax.plot(rs.t, rs.explained[:, i], color="#ff7f0e", lw=1.1, label=rs.explained_label or "explanation")
        ax.set_ylabel(f"{rs.axes[i]}\n({rs.units[i]})", fontsize=7)
        ax.tick_params(labelsize=7)
        ax.grid(True, lw=0.3, alpha=0.6)
    axes[-1, 0].set_xlabel("time (s)", fontsize=8)
    axes[0, 0].legend(fontsize=6, loc="upper right")
    return _save(fig, stem)


def export_ground_track(ts: TrialSeries, stem: Path) -> list[Path]:
    """A paper figure (PNG + SVG) of cross range against range (mm), measured and models (as the paper's Fig. 7)."""
    plt = _mpl()
    fig, ax = plt.subplots(figsize=(4.5, 4.0))
    ax.plot(ts.measured["x_mm"], ts.measured["y_mm"], color=MEASURED, lw=1.2, label="measured")
    for j, label in enumerate(ts.models):
        col, dash = style(label, j)
        ax.plot(
            broken(ts, label, "x_mm"),
            broken(ts, label, "y_mm"),
            color=col,
            ls=_MPL_DASH[dash],
            lw=1.1,
            label=MODEL_TEXT.get(label, label),
        )
    ax.set_xlabel("range x (mm)", fontsize=8)
    ax.set_ylabel("cross range y (mm)", fontsize=8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.tick_params(labelsize=7)
    ax.grid(True, lw=0.3, alpha=0.6)
    ax.legend(fontsize=7)
    return _save(fig, stem)
