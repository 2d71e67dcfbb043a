"""One entry point for every form of a trial: a trial directory, a rosbag2 recording, a motion-capture export."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rotochute_sim.errors import TrialError
from rotochute_sim.trials.format import Trial, is_bag_path, read_trial_dir


def load_trial(path: str | Path, fmt: str | None = None, commands: str | Path | None = None, **options: Any) -> Trial:
    """Load a trial directory, a rosbag2 recording, or (with ``fmt``) a motion-capture export plus its commands.csv."""
    p = Path(path)
    if fmt is not None:
        from rotochute_sim.trials.importers import import_trial

        return import_trial(fmt, p, commands=commands, **options)
    if commands is not None or options:
        given = ", ".join((["commands"] if commands is not None else []) + sorted(options))
        raise TrialError(f"{p}: {given}: only for a motion-capture export; give its format (fmt=...)")
    if is_bag_path(p):
        try:
            from rotochute_sim.trials.bags import load_bag_trial
        except ImportError as exc:
            raise TrialError(f"{p}: is a rosbag2 recording but the bag reader is not available ({exc})") from None
        return load_bag_trial(p)
    if p.is_dir() and not (p / "trial.yaml").exists():  # a bag its recorder never closed: say so, not "no trial.yaml"
        from rotochute_sim.trials.bags import unfinished_bag_error

        err = unfinished_bag_error(p)
        if err is not None:
            raise err
    return read_trial_dir(p)
