"""Trials: the rotochute-trial/1 files, rosbag2 recordings, command files and profiles.

``rotochute_sim.trials`` keeps the names of the former ``trials`` module (Trial, load_trial, write_trial, ...).
"""

from rotochute_sim.trials.format import *  # noqa: F401,F403  (the former module's names)
from rotochute_sim.trials.format import InternalMass, Trial, write_trial  # noqa: F401
from rotochute_sim.trials.load import load_trial  # noqa: F401
