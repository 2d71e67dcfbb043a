"""Model discrimination (Box and Hill 1967): how surely a flight tells two explanations apart.

With Gaussian marker noise sigma_n and a chaos floor sigma_c(t) (the scatter of repeated flights),
the expected log-likelihood ratio between the explanations' predicted marker tracks a and b is

    D = 1/2 sum_k |a_k - b_k|^2 / (sigma_n^2 + sigma_c(t_k)^2)

summed over the samples k of the flight (one marker position a sample: the mean over the six
markers). D of a few units is a flight that settles the question; D << 1 cannot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rotochute_sim.analysis.plan.predict import Prediction, marker_separation


@dataclass
class Separation:
    """How a flight separates two explanations: score, visible separation (mm) and where it happens."""

    score: float
    separation_mm: float  # the largest separation above the chaos floor
    window: tuple[float, float]  # s: the span holding 80 % of the score
    per_sample: np.ndarray  # the score's summand at each sample


def separation(a: Prediction, b: Prediction, floor: np.ndarray, noise: float) -> Separation:
    """Discrimination score of two predictions of one flight against marker noise (m) and chaos floor (m)."""
    d = marker_separation(a, b)
    n = len(d)
    var = noise**2 + floor[:n] ** 2
    contrib = 0.5 * d**2 / var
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
    return Separation(score, sep * 1e3, window, contrib)
