"""The competing explanations a plan tells apart: named candidates, each fitted to the flown trials first."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from rotochute_sim.analysis.plan.design import with_values
from rotochute_sim.effects import library_effects, load_effect
from rotochute_sim.errors import UserError
from rotochute_sim.model.vehicle import Model


def is_parameter(model: Model, name: str) -> bool:
    """True if ``name`` is one of the model's own parameters (section.key), not an effect."""
    if ".py:" in name or "." not in name:
        return False
    try:
        model.params.entry(name.split("[")[0])
        return True
    except UserError:
        return False


def check_candidate(model: Model, name: str) -> None:
    """A clear error unless ``name`` is a library effect, a user effect file.py:Class or a model parameter."""
    if is_parameter(model, name) or ".py:" in name or name.split(":")[0] in library_effects():
        return
    raise UserError(
        f"'{name}' is neither an effect (library: {', '.join(sorted(library_effects()))}; or file.py:Class) "
        "nor a model parameter (section.key, e.g. vehicle.cd_powered)"
    )


def fitted_model(trials: Sequence[Any], model: Model, name: str, quiet: bool = True) -> tuple[Model, dict[str, float]]:
    """The model with candidate ``name`` added (an effect) or freed (a parameter), fitted to the trials by output error."""
    from rotochute_sim.analysis.fit import fit

    check_candidate(model, name)
    if is_parameter(model, name):
        res = fit(trials, model, free=[name], quiet=quiet)
        return with_values(model, res.free_values), res.free_values
    res = fit(trials, model, effect=name, quiet=quiet)
    return varied(model, name, res.effect_values), res.effect_values


def varied(model: Model, name: str, values: dict[str, float]) -> Model:
    """The model with candidate ``name``'s values set (SI): a parameter's {section.key: v}, an effect's {param: v}
    (the effect added if the model lacks it)."""
    if is_parameter(model, name):
        return with_values(model, values)
    eff = load_effect(name.split(":")[0] if ".py:" not in name else name)
    mine = next((e for e in model.effects if e.name == eff.name), None)
    if mine is not None:
        eff.p.update(mine.p)
    eff.p.update(values)
    effs = [type(e)(**e.p) for e in model.effects if e.name != eff.name] + [eff]
    P = model.params.copy()
    P.effects = {}
    return Model(P, effs)


#: a regime (phase, rotor on or off) counts as flown with at least this many samples of the replays
MIN_REGIME_SAMPLES = 20


def misfit(trials: Sequence[Any], model: Model) -> np.ndarray:
    """How far a fitted explanation still misses the flown trials, per regime: RMS position error (m) of diagnose's
    replay (its restart policy), [rotor off, rotor on] x analysis.phases.PHASES; NaN for a regime not flown.

    A difference two explanations predict for a new flight, smaller than what both miss the
    flown ones by in that regime, is no evidence: the model's other errors can hide or fake it.
    """
    from rotochute_sim.analysis.phases import PHASES
    from rotochute_sim.analysis.replay import DEFAULT_RESTART, measure, replay

    sq = np.zeros((2, len(PHASES)))
    n = np.zeros((2, len(PHASES)))
    for tr in trials:
        r = replay(model, measure(tr, model), DEFAULT_RESTART["diagnose"])
        e2 = np.sum(r.error_matrix()[:, :3] ** 2, axis=1)
        ok = r.valid & np.isfinite(e2)
        on = (np.asarray(r.rotor_cmd_rpm) > 0).astype(int)
        np.add.at(sq, (on[ok], r.phase[ok]), e2[ok])
        np.add.at(n, (on[ok], r.phase[ok]), 1.0)
    out = np.full(sq.shape, np.nan)
    seen = n >= MIN_REGIME_SAMPLES
    out[seen] = np.sqrt(sq[seen] / n[seen]) * 1e-3
    return out
