"""Worlds: independent implementations of the vehicle that make trials for testing the model and discovery.

``mismatch``: the paper's vehicle built apart from the model, different in form (thrust law,
motor, cushion, contact law, a 1 mm mass-centre offset), with the library's effects as
hidden physics (rotochute_sim.worlds.mismatch; numbers in params/worlds/mismatch.yaml).
``second_build``: the same forms with other components (a flatter thrust curve, a quicker ESC
and slower motor, a flatter linear-foam pad, the mass centre and the drag off the other way):
a mismatch of another pattern (params/worlds/second_build.yaml lists how it differs).
``third_build``: the same forms again with a third set of components (a steeper thrust curve, a slower ESC ramp and
quicker motor, a rounder pad of a softer foam that stiffens more, less friction, the mass centre up the shaft),
written after the search's rules were set on the other two, to judge them on a pattern none was tuned on.
"""

from rotochute_sim.worlds.mismatch import MismatchWorld, parse_world_spec, simulate_trial

__all__ = ["MismatchWorld", "parse_world_spec", "simulate_trial"]
