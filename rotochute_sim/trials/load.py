"""One entry point for every form of a trial: a trial directory or a rosbag2 recording."""

from __future__ import annotations

from pathlib import Path

from rotochute_sim.errors import TrialError
from rotochute_sim.trials.format import Trial, is_bag_path, read_trial_dir


def load_trial(path: str | Path) -> Trial:
    """Load a trial directory (trial.yaml, markers.csv, commands.csv [, truth.csv]) or a rosbag2 recording into SI units."""
    p = Path(path)
    if is_bag_path(p):
        try:
            from rotochute_sim.trials.bags import load_bag_trial
        except ImportError as exc:
            raise TrialError(f"{p}: is a rosbag2 recording but the bag reader is not available ({exc})") from None
        return load_bag_trial(p)
    return read_trial_dir(p)
