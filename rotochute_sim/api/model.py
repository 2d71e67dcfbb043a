"""The model for the API: ``build_model`` from the shipped parameters, overlays, changes and effects."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from rotochute_sim.effects import Effect
from rotochute_sim.model.vehicle import Model

__all__ = ["build_model"]


def _list(x: Any) -> list:
    if x is None:
        return []
    if isinstance(x, (str, Path, Mapping, Effect)):
        return [x]
    return list(x)


def build_model(
    params: str | Path | Mapping[str, Any] | Sequence[str | Path | Mapping[str, Any]] | None = None,
    effects: str | Effect | Sequence[str | Effect] | None = None,
    set: Mapping[str, Any] | str | Sequence[str] | None = None,  # noqa: A002 - the CLI's --set
) -> Model:
    """The vehicle model: shipped parameters, then overlays ``params`` (files or dicts, as ``--params``), then ``set``
    changes (``{"contact.mu": 2.5}`` or ``"contact.mu=2.5"``, in the unit of the key's params/*.yaml file, as ``--set``),
    with ``effects`` (library names ``"climb_inflow:k=0.15"``, ``"file.py:Class"`` or Effect instances, as ``--effect``)."""
    from rotochute_sim.model.vehicle import build_model as _build

    if isinstance(set, Mapping):
        sets = [f"{k}={','.join(map(str, v)) if isinstance(v, (list, tuple)) else v}" for k, v in set.items()]
    else:
        sets = _list(set)
    return _build(overlays=_list(params), sets=sets, effects=_list(effects))
