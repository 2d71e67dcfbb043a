"""The vehicle model: parameters, mass properties, hull, the compiled equations of motion and the simulator.

The model imports nothing above it (no sensing, trials, analysis or ROS).
"""

from rotochute_sim.model.vehicle import InitialCondition, Model, build_model, pack_params

__all__ = ["InitialCondition", "Model", "build_model", "pack_params"]
