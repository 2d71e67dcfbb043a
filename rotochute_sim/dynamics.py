"""Moved to `rotochute_sim.model.dynamics`; this name stays so that users' effect files keep importing it."""

from rotochute_sim.model.dynamics import *  # noqa: F401,F403
