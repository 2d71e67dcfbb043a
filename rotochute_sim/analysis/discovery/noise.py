"""Noise floors per phase x axis block: what the residual loads look like when the model is right.

Evidence is weighed by signal to noise, not by size: a small, steady yaw moment in powered
flight is strong evidence when that block's floor is tiny, while an impact's large force
residual (pose noise through the contact stiffness) is mostly floor. Two ways to get floors:

- ``replica_floors`` (default): the trial re-simulated by the model itself and seen by the
  same markers with the trial's noise and occlusions (``residuals.noise_floor``); its
  residual loads are pure artefacts. One model run per trial, spread over the cores.
- ``highpass_floors``: model-free, the residual's own fast part (residual minus its
  smoothed self), for data whose replicas are not trusted.

``whiten`` turns residual (or candidate) loads into units of their block's noise: the
weighted load (``residuals.weights``) over the root of the block's floor.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.ndimage import uniform_filter1d

from rotochute_sim.analysis import residuals as R
from rotochute_sim.model.vehicle import Model

#: the smallest floor a block may have (weighted units, i.e. (share of the weight)^2 or of W x L_REF):
#: a replica too clean to see noise does not make a block infinitely sensitive
MIN_FLOOR = 1e-3**2


def replica_floors(
    model: Model, measured: Sequence[Any], runs: Sequence[Any], poses: Sequence[R.MarkerPose], diff: Any = None
) -> list[R.NoiseFloor]:
    """Noise floors of each measured trial from replicas made by the model (residuals.noise_floors: one job per replica)."""
    return R.noise_floors(model, measured, runs, poses, diff)


def highpass_floors(rs: Sequence[R.TrialResidual], window_s: float = 0.1) -> list[R.NoiseFloor]:
    """Model-free floors: the weighted mean square of the residual's part faster than window_s, per block."""
    out = []
    for r in rs:
        w = R.weights(r)
        fast = (r.residual - uniform_filter1d(r.residual, max(int(window_s / r.dt), 3), axis=0)) * w
        load = np.zeros((len(R.PHASES), 6))
        for pi in range(len(R.PHASES)):
            m = r.phase == pi
            cnt = np.count_nonzero(w[m] > 0, axis=0)
            load[pi] = np.where(cnt > 0, np.sum(fast[m] ** 2, axis=0) / np.maximum(cnt, 1), 0.0)
        out.append(R.NoiseFloor(load))
    return out


def floor_of(floor: R.NoiseFloor | None) -> np.ndarray:
    """The (phase, axis) mean-square floor, never below MIN_FLOOR."""
    if floor is None:
        return np.full((len(R.PHASES), 6), MIN_FLOOR)
    return np.maximum(np.nan_to_num(floor.load_ms, nan=MIN_FLOOR), MIN_FLOOR)


def whiten(r: R.TrialResidual, floor: R.NoiseFloor | None, series: np.ndarray | None = None) -> np.ndarray:
    """A load series (default: the residual) of one trial in units of its block's noise, (N,6) or (N,6,p)."""
    s = r.residual if series is None else series
    w = R.weights(r) / np.sqrt(floor_of(floor)[r.phase])
    return s * (w[:, :, None] if s.ndim == 3 else w)


def blocks(rs: Sequence[R.TrialResidual], white: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Sum of squares of whitened series per (phase, axis) over the trials, and the sample count (its noise level)."""
    S = np.zeros((len(R.PHASES), 6))
    N = np.zeros((len(R.PHASES), 6))
    for r, y in zip(rs, white):
        w = R.weights(r) > 0
        for pi in range(len(R.PHASES)):
            m = r.phase == pi
            S[pi] += np.sum(y[m] ** 2, axis=0)
            N[pi] += np.count_nonzero(w[m], axis=0)
    return S, N


def floor_rms(rs: Sequence[R.TrialResidual], floors: Sequence[R.NoiseFloor | None]) -> np.ndarray:
    """The noise floor of each (phase, axis) block in physical units (N, N m RMS), pooled over the trials."""
    num = np.zeros((len(R.PHASES), 6))
    cnt = np.zeros((len(R.PHASES), 6))
    for r, f in zip(rs, floors):
        w = R.weights(r)
        fl = floor_of(f)
        for pi in range(len(R.PHASES)):
            m = (r.phase == pi)[:, None] & (w > 0)
            with np.errstate(divide="ignore", invalid="ignore"):
                unit = np.where(m, 1.0 / np.where(w > 0, w, 1.0), 0.0)  # weighted -> physical
            num[pi] += np.sum((unit**2) * fl[pi][None, :], axis=0)
            cnt[pi] += np.count_nonzero(m, axis=0)
    return np.sqrt(np.where(cnt > 0, num / np.maximum(cnt, 1), np.nan))
