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
from rotochute_sim.analysis.residuals import param_scale
from rotochute_sim.effects import load_effect
from rotochute_sim.model.params import get_param, range_of, set_param
from rotochute_sim.model.vehicle import Model, effect_class, effect_key


def effect_name(model: Model, name: str) -> str:
    """The name effect ``name`` (one the model has, a library name, or file.py:Class) goes by in a model: the key
    prefix of its parameters (effect.param)."""
    if effect_class(model, name) is not None:
        return name
    return load_effect(name.split(":")[0] if ".py:" not in name else name).name


def value_of(model: Model, key: str) -> float:
    """SI value of a model parameter (section.key[i]) or of an effect's parameter (effect.param: as the model has it,
    else the effect's default, 0 for the library's)."""
    ek = effect_key(model, key)
    if ek is None:
        return get_param(model.params, key)
    mine = next((e for e in model.effects if e.name == ek[0]), None)
    return float(mine.p[ek[1]]) if mine is not None else float(effect_class(model, ek[0]).params[ek[1]])


def step_of(model: Model, key: str, value: float, rel: float) -> float:
    """A finite-difference step (SI) on ``key`` at ``value``: ``rel`` of the value; at zero, ``rel`` of an effect
    parameter's typical size or of half a parameter's plausible range (params/), else ``rel`` itself."""
    if value:
        return rel * abs(value)
    ek = effect_key(model, key)
    if ek is not None:
        return rel * param_scale(effect_class(model, ek[0]), ek[1])
    rng = range_of(model.params, key)
    return rel * 0.5 * (rng[1] - rng[0]) if rng is not None else rel


def with_effect(model: Model, name: str, values: dict[str, float]) -> Model:
    """The model with effect ``name`` (one it has, a library name or file.py:Class) at ``values`` (SI; its other
    parameters as the model has them, else the effect's defaults), added if the model lacks it."""
    mine = next((e for e in model.effects if e.name == name), None)
    eff = type(mine)() if mine is not None else load_effect(name.split(":")[0] if ".py:" not in name else name)
    mine = mine or next((e for e in model.effects if e.name == eff.name), None)
    if mine is not None:
        eff.p.update(mine.p)
    eff.p.update(values)
    effs = [type(e)(**e.p) for e in model.effects if e.name != eff.name] + [eff]
    P = model.params.copy()
    P.effects = {}
    return Model(P, effs)


def with_values(model: Model, values: dict[str, float]) -> Model:
    """The model with parameters ``section.key`` (or a vector's component ``section.key[i]``) and effect parameters
    ``effect.param`` set to SI values (effects kept; an effect named here is added if the model lacks it)."""
    P = model.params.copy()
    effects: dict[str, dict[str, float]] = {}
    for key, v in values.items():
        ek = effect_key(model, key)
        if ek is None:
            set_param(P, key, v, where="plan")
        else:
            effects.setdefault(ek[0], {})[ek[1]] = float(v)
    out = model.with_params(P)
    for name, vals in effects.items():
        out = with_effect(out, name, vals)
    return out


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
        v = value_of(model, key)
        h = step_of(model, key, v, rel)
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
