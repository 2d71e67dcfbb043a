"""Worlds: independent implementations of the vehicle that make trials for testing the model and discovery.

``mismatch``: the paper's vehicle built apart from the model, different in form (thrust law,
motor, cushion, contact law, a 1 mm mass-centre offset), with the library's effects as
hidden physics (rotochute_sim.worlds.mismatch; numbers in params/worlds/mismatch.yaml).
``second_build``: the same forms with other components (a flatter thrust curve, a quicker ESC
and slower motor, a flatter linear-foam pad, the mass centre and the drag off the other way):
a mismatch of another pattern (params/worlds/second_build.yaml lists how it differs).
"""

from rotochute_sim.worlds.mismatch import MismatchWorld, parse_world_spec, simulate_trial

__all__ = ["MismatchWorld", "parse_world_spec", "simulate_trial"]
