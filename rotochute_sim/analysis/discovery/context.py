"""What every output-error evaluation needs, shared with the worker processes once.

The measured trials, their poses, residuals and noise floors, the restart policy and the
base model's replays are written to a temporary context file; each worker reads it once
(``_context``), so a job sends only a model and trial indices.
"""

from __future__ import annotations

import os
import pickle
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from rotochute_sim.analysis import residuals as R


@dataclass
class Context:
    """What every output-error evaluation needs: the measured trials, poses, residuals, noise floors, restart policy."""

    measured: list[Any]
    poses: list[R.MarkerPose]
    rs: list[R.TrialResidual]
    floors: list[R.NoiseFloor | None]
    restart: str = "landings"
    grid_dt: float = 0.01
    path: str = ""
    runs: list[Any] = field(default_factory=list)  # the base model's replays (their actuators)
    #: this process's judged replays already made, by (model, values, trial): a search asks for the same model
    #: again (a screen's start after choosing it, the block-balanced pass after the by-size one); never pickled
    memo: dict[tuple, Any] = field(default_factory=dict, repr=False, compare=False)

    def __getstate__(self) -> dict[str, Any]:
        return {**self.__dict__, "memo": {}}

    @property
    def trials(self) -> list[Any]:
        """The trials (as loaded)."""
        return [m.trial for m in self.measured]


_CONTEXTS: dict[str, Context] = {}


def share(
    measured: Sequence[Any], poses, rs, floors, restart: str = "landings", grid_dt: float = 0.01, runs=()
) -> Context:
    """A context for the workers: written to a temporary file once, read once per worker process."""
    light = [replace(r, snap_data=[]) for r in rs]
    ctx = Context(list(measured), list(poses), light, list(floors), restart, grid_dt, "", list(runs))
    fd, path = tempfile.mkstemp(prefix="rotochute-discovery-", suffix=".pkl")
    with os.fdopen(fd, "wb") as f:
        pickle.dump(ctx, f, protocol=pickle.HIGHEST_PROTOCOL)
    ctx.path = path
    _CONTEXTS[path] = ctx
    return ctx


def release(ctx: Context) -> None:
    """Remove the context file (the workers' copies go with the pool)."""
    _CONTEXTS.pop(ctx.path, None)
    try:
        os.unlink(ctx.path)
    except OSError:
        pass


def _context(path: str) -> Context:
    if path not in _CONTEXTS:
        with open(path, "rb") as f:
            _CONTEXTS[path] = pickle.load(f)
    return _CONTEXTS[path]
