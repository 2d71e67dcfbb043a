"""Moved to `rotochute_sim.model.simulator`; this name stays so that users' effect files keep importing it."""

from rotochute_sim.model.simulator import *  # noqa: F401,F403
