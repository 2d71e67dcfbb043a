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

Where the flown trials measure the rotor speed and diagnose judges it (analysis.residuals), each
sample also carries the rotor speed omega (rad/s, Prediction.rotor), judged against its own floor
sigma_r(t) (the measurement's noise, what the explanations miss it by, the constants' spread):
D gains 1/2 sum (omega_a - omega_b)^2 / sigma_r^2, and the information its J^T W J.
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
    rotor_rpm: float | None = None  # the largest rotor speed difference above its floor (rpm; None: not judged)


def weighted(markers: np.ndarray) -> np.ndarray:
    """Marker tracks (N, M, 3) as one vector a sample (N, 3M) whose squared length is the mean over the M markers."""
    n, m = markers.shape[:2]
    return markers.reshape(n, -1) / np.sqrt(m)


def observed(p, rotor: bool = False) -> np.ndarray:
    """What one sample of a prediction shows (N, K): the weighted marker vector (3M, m) and, with ``rotor``, the rotor
    speed (rad/s) as its last column."""
    y = weighted(p.markers)
    return np.concatenate([y, np.asarray(p.rotor, dtype=float)[: len(y), None]], axis=1) if rotor else y


def sample_weights(floor: np.ndarray, noise: float, rotor_floor: np.ndarray | None = None) -> np.ndarray:
    """W (N, K) of observed(): 1 / (noise^2 + floor^2) (m) on each marker component and, with ``rotor_floor`` (rad/s,
    the rotor speed's whole floor, its noise in), 1 / rotor_floor^2 on the rotor speed."""
    w = 1.0 / (noise**2 + np.asarray(floor, dtype=float) ** 2)
    return (
        np.column_stack([w, 1.0 / np.asarray(rotor_floor, dtype=float)[: len(w)] ** 2])
        if rotor_floor is not None
        else w[:, None]
    )


def _expand(W: np.ndarray, J: np.ndarray) -> np.ndarray:
    """Weights (N,), (N, 1) or (N, 2) (markers, rotor speed) spread over the K components of J (N, K, ...); (N, K)
    as it is."""
    W = np.asarray(W, dtype=float)
    W = W[:, None] if W.ndim == 1 else W
    n, k = J.shape[:2]
    if W.shape[1] == k:  # spread already
        return W[:n]
    if W.shape[1] == 1:
        return np.broadcast_to(W[:n], (n, k))
    return np.concatenate([np.broadcast_to(W[:n, :1], (n, k - 1)), W[:n, 1:]], axis=1)


def information(J: np.ndarray, W: np.ndarray) -> np.ndarray:
    """J^T W J (p x p) of sensitivities J (N, K, p) of observed() and the weights W (sample_weights, or (N,) for the
    markers alone)."""
    return np.einsum("nk,nkp,nkq->pq", _expand(W, J), J, J)


def _refit(r: np.ndarray, W: np.ndarray, J: np.ndarray, F0: np.ndarray) -> np.ndarray:
    """The residual r (N, K) left after the least-squares step of J (N, K, p) penalised by the flown trials' F0."""
    g = np.einsum("nk,nkp,nk->p", _expand(W, J), J, r)
    F = F0 + information(J, W)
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
    rotor_floor: np.ndarray | None = None,
) -> Separation:
    """Discrimination score of two predictions of one flight against marker noise (m) and chaos floor (m).

    ``refit``: ((J_a, F0_a), (J_b, F0_b)), each explanation's sensitivities on this flight (N, K, p_i) and the
    flown trials' information on its parameters (p_i x p_i): the score is then what is left after refitting.
    ``rotor_floor`` (N,) rad/s: the rotor speeds are compared too, against this floor (noise in); J then has the
    rotor speed as its last component (observed(p, rotor=True)).
    """
    d = marker_separation(a, b)
    n = len(d)
    var = noise**2 + floor[:n] ** 2
    contrib = 0.5 * d**2 / var
    rotor = rotor_floor is not None
    if rotor:
        contrib = contrib + 0.5 * (np.asarray(a.rotor[:n]) - np.asarray(b.rotor[:n])) ** 2 / rotor_floor[:n] ** 2
    raw = float(contrib.sum())
    if refit is not None:
        r = observed(a, rotor)[:n] - observed(b, rotor)[:n]
        W = _expand(sample_weights(floor[:n], noise, rotor_floor), r)
        left = [_refit(r, W, J[:n], F0) for J, F0 in refit]
        contrib = 0.25 * sum(np.sum(W * x**2, axis=1) for x in left)
    score = float(contrib.sum())
    visible = d > floor[:n]
    sep = float(d[visible].max()) if visible.any() else 0.0
    rotor_rpm = None
    if rotor:
        dw = np.abs(np.asarray(a.rotor[:n]) - np.asarray(b.rotor[:n]))
        above = dw > rotor_floor[:n]
        rotor_rpm = float(dw[above].max()) * 30.0 / np.pi if above.any() else 0.0
    if score > 0:
        c = np.cumsum(contrib) / score
        i0 = int(np.searchsorted(c, 0.1))
        i1 = min(int(np.searchsorted(c, 0.9)), n - 1)
        window = (float(a.t[i0]), float(a.t[i1]))
    else:
        window = (0.0, 0.0)
    return Separation(score, sep * 1e3, window, contrib, raw, rotor_rpm)


def upper_bound(a, b, floor: np.ndarray, noise: float, rotor_floor: np.ndarray | None = None) -> float:
    """A bound on separation()'s score however much is added to the floor or refitted: 1/2 sum |a - b|^2 / (sigma_n^2
    + floor^2), |a - b| the RMS over the markers (at least their mean distance), and with ``rotor_floor`` (rad/s) the
    rotor speeds' 1/2 sum (omega_a - omega_b)^2 / rotor_floor^2."""
    rotor = rotor_floor is not None
    n = min(len(a.t), len(b.t), len(floor), *([len(rotor_floor)] if rotor else []))
    r = observed(a, rotor)[:n] - observed(b, rotor)[:n]
    W = _expand(sample_weights(floor[:n], noise, rotor_floor), r)
    return float(0.5 * np.sum(W * r**2))
