"""Moved to `rotochute_sim.model.frames`; this name stays so that users' effect files keep importing it."""

from rotochute_sim.model.frames import *  # noqa: F401,F403
