"""Model discrimination (Box and Hill 1967): how surely a flight tells two explanations apart.

With Gaussian marker noise sigma_n and a chaos floor sigma_c(t) (the scatter of repeated flights),
the expected log-likelihood ratio between the explanations' predicted marker tracks a and b is

    D = 1/2 sum_k |a_k - b_k|^2 / (sigma_n^2 + sigma_c(t_k)^2)

summed over the samples k of the flight (one marker position a sample: the mean over the six
markers). D of a few units is a flight that settles the question; D << 1 cannot.

Each explanation was fitted to the trials already flown, and will be fitted again once the new
flight is in: a difference its parameters can absorb without spoiling the flown trials is no
evidence. With the sensitivities J of an explanation's markers to its parameters on the new
flight and the information F0 the flown trials hold on them (both weighted as D), refitting
removes (linearised) g^T (F0 + J^T W J)^-1 g of 2 D, g = J^T W (a - b) (Box and Hill's
predictive variance in another guise). The score is the mean of what is left with either
explanation refitted to the other's prediction: what diagnose, refitting both, can still tell.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rotochute_sim.analysis.plan.predict import marker_separation


@dataclass
class Separation:
    """How a flight separates two explanations: score, visible separation (mm) and where it happens."""

    score: float
    separation_mm: float  # the largest separation above the chaos floor
    window: tuple[float, float]  # s: the span holding 80 % of the score
    per_sample: np.ndarray  # the score's summand at each sample
    raw_score: float = 0.0  # D before either explanation is refitted


def weighted(markers: np.ndarray) -> np.ndarray:
    """Marker tracks (N, M, 3) as one vector a sample (N, 3M) whose squared length is the mean over the M markers."""
    n, m = markers.shape[:2]
    return markers.reshape(n, -1) / np.sqrt(m)


def information(J: np.ndarray, w: np.ndarray) -> np.ndarray:
    """J^T W J (p x p) of sensitivities J (N, 3M, p) of the weighted marker vector and sample weights w (N,)."""
    return np.einsum("n,nkp,nkq->pq", w, J, J)


def _refit(r: np.ndarray, w: np.ndarray, J: np.ndarray, F0: np.ndarray) -> np.ndarray:
    """The residual r (N, 3M) left after the least-squares step of J (N, 3M, p) penalised by the flown trials' F0."""
    g = np.einsum("n,nkp,nk->p", w, J, r)
    F = F0 + information(J, w)
    try:
        step = np.linalg.lstsq(F, g, rcond=1e-12)[0]
    except np.linalg.LinAlgError:
        return r
    return r - np.einsum("nkp,p->nk", J, step)


def separation(
    a,
    b,
    floor: np.ndarray,
    noise: float,
    refit: tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None,
) -> Separation:
    """Discrimination score of two predictions of one flight against marker noise (m) and chaos floor (m).

    ``refit``: ((J_a, F0_a), (J_b, F0_b)), each explanation's sensitivities on this flight (N, 3M, p_i) and the
    flown trials' information on its parameters (p_i x p_i): the score is then what is left after refitting.
    """
    d = marker_separation(a, b)
    n = len(d)
    var = noise**2 + floor[:n] ** 2
    contrib = 0.5 * d**2 / var
    raw = float(contrib.sum())
    if refit is not None:
        w = 1.0 / var
        r = weighted(a.markers[:n]) - weighted(b.markers[:n])
        left = [_refit(r, w, J[:n], F0) for J, F0 in refit]
        contrib = 0.25 * w * sum(np.sum(x**2, axis=1) for x in left)
    score = float(contrib.sum())
    visible = d > floor[:n]
    sep = float(d[visible].max()) if visible.any() else 0.0
    if score > 0:
        c = np.cumsum(contrib) / score
        i0 = int(np.searchsorted(c, 0.1))
        i1 = min(int(np.searchsorted(c, 0.9)), n - 1)
        window = (float(a.t[i0]), float(a.t[i1]))
    else:
        window = (0.0, 0.0)
    return Separation(score, sep * 1e3, window, contrib, raw)


def upper_bound(a, b, floor: np.ndarray, noise: float) -> float:
    """A bound on separation()'s score however much is added to the floor or refitted: 1/2 sum |a - b|^2 / (sigma_n^2
    + floor^2), |a - b| the RMS over the markers (at least their mean distance)."""
    n = min(len(a.t), len(b.t), len(floor))
    r = weighted(a.markers[:n]) - weighted(b.markers[:n])
    return float(0.5 * np.sum(np.sum(r**2, axis=1) / (noise**2 + floor[:n] ** 2)))
