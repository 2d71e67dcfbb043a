"""Figures of a sweep (PNG and SVG): apex, range and charge over the grid (Fig. 21 style), and the
Monte Carlo's landing points with their 95 % ellipse and the apex histogram."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rotochute_sim.scenarios.sweep import Axis, landing_ellipse

PANELS = (("apex_m", "apex (m)"), ("range_m", "range to touchdown (m)"), ("charge_mAh", "charge (mAh)"))


def _save(fig: Any, out: Path, stem: str) -> list[Path]:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    paths = [out / f"{stem}.png", out / f"{stem}.svg"]
    for p in paths:
        fig.savefig(p, dpi=100)
    plt.close(fig)
    return paths


def _succeeded(df: Any) -> Any:
    """The rows with a result (no error; a table read back from CSV has NaN for no error)."""
    err = df["error"]
    return df[err.isna() | (err.astype(str) == "")]


def _label(axis: Axis, v: float) -> str:
    return f"{axis.name} = {v:g}"


def grid_figure(df: Any, axes: Sequence[Axis], out: Path) -> list[Path]:
    """Apex, range and charge against the first axis, one line per combination of the others (mean, +-1 sd if drawn)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x_axis, others = axes[0], list(axes[1:])
    ok = _succeeded(df)
    fig, panels = plt.subplots(1, 3, figsize=(13, 3.8))
    by = [a.name for a in others]
    groups = [()] if not others else list(ok.groupby(by[0] if len(by) == 1 else by).groups)
    for key in groups:
        key = key if isinstance(key, tuple) else (key,)
        sel = ok
        for a, v in zip(others, key):
            sel = sel[sel[a.name] == v]
        if sel.empty:
            continue
        stats = sel.groupby(x_axis.name)[[k for k, _ in PANELS]].agg(["mean", "std"])
        label = ", ".join(_label(a, v) for a, v in zip(others, key)) or None
        for ax, (col, _) in zip(panels, PANELS):
            mean, sd = stats[(col, "mean")], stats[(col, "std")].fillna(0.0)
            line = ax.plot(stats.index, mean, "o-", label=label)[0]
            if (sd > 0).any():
                ax.fill_between(stats.index, mean - sd, mean + sd, color=line.get_color(), alpha=0.2)
    for ax, (_, ylabel) in zip(panels, PANELS):
        ax.set_xlabel(x_axis.name), ax.set_ylabel(ylabel), ax.grid(alpha=0.3)
    if others:
        panels[0].legend(fontsize=8)
    fig.suptitle(f"sweep over {', '.join(a.name for a in axes)} ({len(ok)} runs)")
    return _save(fig, out, "sweep_grid")


def monte_carlo_figure(df: Any, axes: Sequence[Axis], out: Path) -> list[Path]:
    """Landing points (world X, Y) with the 95 % ellipse per grid point, and the apex histogram.

    One grid point: the points are drawn in mm about their mean (the title gives the mean, m from the
    start), so a tight cloud is seen; several: in m from the start, each cloud with its ellipse.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Ellipse

    ok = _succeeded(df)
    fig, (ax, hx) = plt.subplots(1, 2, figsize=(11, 4.5))
    names = [a.name for a in axes]
    groups = list(ok.groupby(names[0] if len(names) == 1 else names)) if names else [((), ok)]
    single = len(groups) == 1
    for key, sel in groups:
        key = key if isinstance(key, tuple) else (key,)
        label = ", ".join(f"{n} = {v:g}" for n, v in zip(names, key)) or f"{len(sel)} draws"
        x, y = sel["land_x_m"].to_numpy(float), sel["land_y_m"].to_numpy(float)
        e = landing_ellipse(x, y)
        c0 = np.asarray(e["center_m"]) if single and e.get("center_m") is not None else np.zeros(2)
        k = 1e3 if single else 1.0
        pts = ax.plot(k * (x - c0[0]), k * (y - c0[1]), ".", alpha=0.6, label=label)[0]
        if "semi_axes_m" in e:
            a, b = e["semi_axes_m"]
            centre = k * (np.asarray(e["center_m"]) - c0)
            ax.add_patch(
                Ellipse(centre, 2 * k * a, 2 * k * b, angle=e["angle_deg"], fill=False, color=pts.get_color(), lw=1.5)
            )
        hx.hist(sel["apex_m"], bins=max(5, int(np.sqrt(len(sel)))), alpha=0.6, label=label)
    unit = "mm about the mean" if single else "m from the start"
    ax.set_xlabel(f"landing X ({unit}, world)"), ax.set_ylabel(f"landing Y ({unit}, world)")
    title = "landing points and 95 % ellipse"
    if single and groups and len(groups[0][1]):
        cx, cy = groups[0][1]["land_x_m"].mean(), groups[0][1]["land_y_m"].mean()
        title += f"\nmean ({cx:.3f}, {cy:.3f}) m from the start"
    ax.set_title(title), ax.axis("equal"), ax.grid(alpha=0.3), ax.legend(fontsize=8)
    hx.set_xlabel("apex (m)"), hx.set_ylabel("runs"), hx.set_title("apex"), hx.grid(alpha=0.3)
    return _save(fig, out, "monte_carlo")
