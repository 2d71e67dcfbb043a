"""D-optimal design: how much a flight shrinks the joint interval of poorly identified parameters.

The marker tracks y(theta) of a flight, weighted by the noise and chaos floor of each sample,
give the Fisher information F = J^T W J of the parameters theta (J = dy/dtheta by central
differences). The flights already flown give F0; adding a flight gives F0 + F. The joint
interval (the confidence ellipsoid's volume) scales with sqrt(det F^-1), so a flight shrinks it
by the factor sqrt(det F0 / det(F0 + F)): D-optimal design picks the flight with the smallest.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rotochute_sim.analysis.plan.discriminate import information, observed, sample_weights
from rotochute_sim.analysis.plan.menu import Flight
from rotochute_sim.analysis.plan.predict import chaos_floor, predict
from rotochute_sim.model.params import get_param, set_param
from rotochute_sim.model.vehicle import Model


def with_values(model: Model, values: dict[str, float]) -> Model:
    """The model with parameters ``section.key`` (or a vector's component ``section.key[i]``) set to SI values
    (effects kept)."""
    P = model.params.copy()
    for key, v in values.items():
        set_param(P, key, v, where="plan")
    return model.with_params(P)


def fisher(
    model: Model,
    flight: Flight,
    keys: Sequence[str],
    noise: float,
    chaos_roll: float,
    record_dt: float,
    rel: float = 0.05,
    rotor_noise: float | None = None,
) -> np.ndarray:
    """Fisher information (p x p, per SI unit^2 of the parameters) of one flight's marker tracks (m; the mean over
    the markers, as discriminate.weighted) and, with ``rotor_noise`` (rad/s), of its rotor speed too."""
    rotor = rotor_noise is not None
    base = predict(model, flight, record_dt=record_dt)
    floor = chaos_floor(model, flight, base, chaos_roll, record_dt)
    n = len(base.t)
    W = sample_weights(floor, noise, np.full(n, rotor_noise) if rotor else None)
    cols = []
    for key in keys:
        v = get_param(model.params, key)
        h = rel * abs(v) if v else rel
        hi = predict(with_values(model, {key: v + h}), flight, record_dt=record_dt)
        lo = predict(with_values(model, {key: v - h}), flight, record_dt=record_dt)
        m = min(n, len(hi.t), len(lo.t))
        d = np.zeros_like(observed(base, rotor))
        d[:m] = (observed(hi, rotor)[:m] - observed(lo, rotor)[:m]) / (2.0 * h)
        cols.append(d)
    J = np.stack(cols, axis=-1)  # (n, K, p)
    return information(J, W)


def interval_shrink(F0: np.ndarray, F: np.ndarray) -> float:
    """Factor by which adding information F shrinks the joint interval of F0 (1 = not at all, 0.5 = halved)."""
    s0, ld0 = np.linalg.slogdet(F0)
    s1, ld1 = np.linalg.slogdet(F0 + F)
    if s1 <= 0:
        return 1.0
    if s0 <= 0:  # nothing identified yet: any information is an infinite gain
        return 0.0
    return float(np.exp(0.5 * (ld0 - ld1)))
