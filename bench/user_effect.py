"""A user's Python effect for the benchmark: the library's climb inflow as a user would write it in a file.

A subclass is not the library's own class, so the model asks it from Python at every RK4
stage (the slow path), while the library's ClimbInflow runs compiled: the same physics
through both paths (bench/bench_simulate.py).
"""

from rotochute_sim.effects.library import ClimbInflow


class UserClimbInflow(ClimbInflow):
    """climb_inflow from a user's file."""

    name = "user_climb_inflow"

    def loads(self, s):
        """Extra force (N) and moment about the mass center (N m), body axes B."""
        return super().loads(s)
