"""Motion-capture exports read as trials: Vicon Nexus, OptiTrack Motive, Vicon Tracker.

``IMPORTERS`` maps a format name (as ``rotochute import FORMAT`` and ``--format`` take it) to a
function ``(path, commands, **options) -> Trial``. :func:`import_trial` is the one entry point.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from rotochute_sim.errors import TrialError
from rotochute_sim.trials.format import Trial

#: format name -> importer (path, commands=..., **options) -> Trial
IMPORTERS: dict[str, Callable[..., Trial]] = {}


def import_trial(fmt: str, path: str | Path, commands: str | Path | None = None, **options: Any) -> Trial:
    """Read a motion-capture export ``path`` of format ``fmt`` (with the commands sent) as a Trial in SI units."""
    if fmt not in IMPORTERS:
        known = ", ".join(sorted(IMPORTERS)) or "none yet"
        raise TrialError(f"{path}: unknown measurement format '{fmt}' (known: {known})")
    return IMPORTERS[fmt](Path(path), commands=commands, **options)
