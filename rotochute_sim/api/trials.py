"""Trials for the API: ``load_trial`` and the one way every API function accepts trials (objects or paths)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rotochute_sim.errors import TrialError
from rotochute_sim.trials.format import Trial

__all__ = ["load_trial", "as_trials"]

TrialLike = Trial | str | Path


def load_trial(
    path: str | Path, format: str | None = None, commands: str | Path | None = None, **options: Any
) -> Trial:
    """A measured trial from a trial directory, a rosbag2 recording, or (with ``format``) a motion-capture export.

    ``format`` is an importer name (``vicon-nexus``, ``motive``, ``vicon-tracker``) and then
    ``commands`` the commands.csv of the take (time s, rpm, deg) is required; ``options`` are
    the importer's (``marker_map``, ``layout``, ``up``, ``units``, ``t0`` in s, ``rotation``),
    as ``rotochute import`` takes them. The trial holds SI values (m, s, rad, rad/s).
    """
    from rotochute_sim.trials.load import load_trial as _load

    if format is not None and commands is None:
        raise TrialError(f"{path}: format={format!r} needs commands= the commands.csv sent during the take")
    return _load(path, fmt=format, commands=commands, **options)


def as_trials(trials: TrialLike | Sequence[TrialLike]) -> list[Trial]:
    """A list of Trials from one trial, one path, or a sequence of trials and paths (paths loaded with load_trial)."""
    items = [trials] if isinstance(trials, (Trial, str, Path)) else list(trials)
    if not items:
        raise TrialError("give at least one trial")
    return [t if isinstance(t, Trial) else load_trial(t) for t in items]
