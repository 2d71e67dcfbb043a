"""Motion-capture exports read as trials: Vicon Nexus, OptiTrack Motive, Vicon Tracker.

``IMPORTERS`` maps a format name (as ``rotochute import FORMAT`` and ``--format`` take it) to a
function ``(path, commands, **options) -> Trial``. :func:`import_trial` is the one entry point.
The options (``marker_map``, ``layout``, ``up``, ``units``, ``t0``, ``rotation``) and the conventions
shared by all formats are in :mod:`.options`, :mod:`.names` and :mod:`.common`; one module a format.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from rotochute_sim.errors import TrialError
from rotochute_sim.trials.format import Trial
from rotochute_sim.trials.importers.motive import import_motive
from rotochute_sim.trials.importers.vicon_nexus import import_vicon_nexus
from rotochute_sim.trials.importers.vicon_tracker import import_vicon_tracker

#: format name -> importer (path, commands=..., **options) -> Trial
IMPORTERS: dict[str, Callable[..., Trial]] = {
    "vicon-nexus": import_vicon_nexus,
    "motive": import_motive,
    "vicon-tracker": import_vicon_tracker,
}


def import_trial(fmt: str, path: str | Path, commands: str | Path | None = None, **options: Any) -> Trial:
    """Read a motion-capture export ``path`` of format ``fmt`` (with the commands sent) as a Trial in SI units."""
    if fmt not in IMPORTERS:
        known = ", ".join(sorted(IMPORTERS)) or "none yet"
        raise TrialError(f"{path}: unknown measurement format '{fmt}' (known: {known})")
    return IMPORTERS[fmt](Path(path), commands=commands, **options)
