"""Residual-load figures: the residual per axis with the phases shaded, each block's noise band, and the
explanation's loads drawn over it (matplotlib PNG)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from rotochute_sim.analysis import residuals as R
from rotochute_sim.analysis.discovery import noise as N

PHASE_COLOURS = ("#dddddd", "#cfe8ff", "#ffe9c7", "#f7c6c6")


def _body(r: R.TrialResidual, loads: np.ndarray) -> np.ndarray:
    """Loads with the force turned from inertial to body axes (moments are body already)."""
    f = np.einsum("nji,nj->ni", r.T, loads[:, :3])
    return np.concatenate([f, loads[:, 3:]], axis=1)


def explained_body(r: R.TrialResidual, series: Sequence[np.ndarray]) -> np.ndarray:
    """Sum of the explanation's loads along a trial, body axes (N, N m), (N,6)."""
    tot = np.zeros((len(r.t), 6))
    for s in series:
        tot += s
    return _body(r, tot)


def noise_band(r: R.TrialResidual, floor: R.NoiseFloor | None) -> np.ndarray:
    """1-sigma noise of each sample's residual (N, N m), from its block's floor; NaN where unweighted."""
    w = R.weights(r)
    fl = np.sqrt(N.floor_of(floor)[r.phase])
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(w > 0, fl / np.where(w > 0, w, 1.0), np.nan)


def _shade(ax, r: R.TrialResidual) -> None:
    ph = r.phase
    edges = np.flatnonzero(np.diff(ph)) + 1
    starts = np.r_[0, edges]
    ends = np.r_[edges, len(ph)]
    for a, b in zip(starts, ends):
        ax.axvspan(r.t[a], r.t[min(b, len(ph) - 1)], color=PHASE_COLOURS[ph[a]], alpha=0.5, lw=0)


def residual_figure(
    r: R.TrialResidual, floor: R.NoiseFloor | None, explained: dict[str, np.ndarray], path: str | Path
) -> None:
    """One trial: six panels (forces inertial, moments body), phases shaded, the noise band, each term's loads."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    rb = r.residual  # forces in inertial axes (as their floors are), moments in body axes
    band_b = noise_band(r, floor)
    fig, axs = plt.subplots(6, 1, figsize=(10, 11), sharex=True)
    for i, (ax, name) in enumerate(zip(axs, R.LOAD_AXES)):
        _shade(ax, r)
        ax.fill_between(r.t, -band_b[:, i], band_b[:, i], color="0.5", alpha=0.35, lw=0, label="noise floor (1 sigma)")
        ax.plot(r.t, rb[:, i], color="k", lw=0.8, label="residual (needed - model)")
        for k, (term, series) in enumerate(explained.items()):
            ax.plot(r.t, series[:, i], lw=1.2, color=f"C{k}", label=term)
        w = R.weights(r)[:, i] > 0
        if w.any():  # the scale of what is weighed, not of the impacts' spikes
            lim = 1.3 * max(np.nanmax(np.abs(rb[w, i])), np.nanmax(band_b[w, i]), 1e-9)
            ax.set_ylim(-lim, lim)
        ax.set_ylabel(f"{name} ({'inertial' if i < 3 else 'body'}), {'N' if i < 3 else 'N m'}", fontsize=8)
        ax.grid(alpha=0.3)
    handles, labels = axs[0].get_legend_handles_labels()
    handles += [Patch(color=c, alpha=0.5) for c in PHASE_COLOURS]
    labels += list(R.PHASES)
    axs[0].legend(handles, labels, fontsize=7, ncol=4, loc="upper right")
    axs[-1].set_xlabel("time, s")
    fig.suptitle(f"{r.trial.name}: residual loads, their noise floors and the explanation's loads")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
