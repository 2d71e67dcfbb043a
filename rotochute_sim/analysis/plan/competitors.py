"""The competing explanations a plan tells apart: named candidates, each fitted to the flown trials first."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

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
    eff = load_effect(name.split(":")[0] if ".py:" not in name else name)
    eff.p.update(res.effect_values)
    effs = [type(e)(**e.p) for e in model.effects if e.name != eff.name] + [eff]
    P = model.params.copy()
    P.effects = {}
    return Model(P, effs), res.effect_values
