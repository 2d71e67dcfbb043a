"""Moved to `rotochute_sim.model.params`; this name stays so that users' effect files keep importing it."""

from rotochute_sim.model.params import *  # noqa: F401,F403
