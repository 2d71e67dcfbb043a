"""What to fly next: the trial of a menu that best tells competing explanations apart.

- ``menu``: the flights the vehicle can fly and the lab can record, and their feasibility;
- ``predict``: one flight predicted by one model as Vicon marker tracks, and the landing-chaos floor;
- ``discriminate``: how far two models' predicted markers part against noise and chaos (Box and Hill 1967);
- ``design``: how much a flight shrinks the joint interval of poorly identified parameters (D-optimal);
- ``planner``: the whole search, its result and what is written;
- ``run``: the plan as the command and the API make it (competitors fitted, limits, menu, ranking).
"""

from rotochute_sim.analysis.plan.menu import Flight, build_menu
from rotochute_sim.analysis.plan.planner import PlanResult, plan_discrimination, plan_parameters

__all__ = ["Flight", "PlanResult", "build_menu", "plan_discrimination", "plan_parameters"]
