"""rotochute_sim: a simulator of the hopping rotochute and the tools that hold it against measured motion.

From Python (``import rotochute_sim as rs``)::

    model = rs.build_model()                          # the paper's model (params/*.yaml)
    trials = [rs.load_trial("T1"), rs.load_trial("flight_bag")]
    comp = rs.compare(model, trials)                  # comp.summary(), .to_dict(), .to_dataframe(), .plot()
    diag = rs.diagnose(model, trials)                 # diag.best: the missing effect (or None)
    f = rs.fit(model, trials, effect=diag.best)       # f.model: the fitted model; f.write_overlay(path)
    cal = rs.calibrate(model, trials)                 # the uncertain constants within their ranges
    nxt = rs.plan(model, trials, between=["climb_inflow", "rotor.thrust_lin"])  # what to fly next: nxt.ranked[0]
    run = rs.simulate(f.model, [(0, 0, 180), (0.3, 2800, 180), (1.3, 0, 180)])
    world = rs.MismatchWorld(effects="climb_inflow")  # an independent vehicle to test against

The names below are loaded on first use (PEP 562), so ``import rotochute_sim`` stays cheap
for the command line and the ROS nodes. See rotochute_sim.api for the functions and units.
"""

from __future__ import annotations

import importlib

TYPE_CHECKING = False  # typing.TYPE_CHECKING without importing typing (this module must stay cheap)

#: public name -> (module, attribute); the module is imported on first access
_LAZY: dict[str, tuple[str, str | None]] = {
    "load_trial": ("rotochute_sim.api.trials", "load_trial"),
    "build_model": ("rotochute_sim.api.model", "build_model"),
    "simulate": ("rotochute_sim.api.simulate", "simulate"),
    "compare": ("rotochute_sim.api.analysis", "compare"),
    "diagnose": ("rotochute_sim.api.analysis", "diagnose"),
    "fit": ("rotochute_sim.api.analysis", "fit"),
    "calibrate": ("rotochute_sim.api.analysis", "calibrate"),
    "plan": ("rotochute_sim.api.analysis", "plan"),
    "Simulation": ("rotochute_sim.api.simulate", "Simulation"),
    "Comparison": ("rotochute_sim.analysis.compare", "Comparison"),
    "Replay": ("rotochute_sim.analysis.replay", "Replay"),
    "Diagnosis": ("rotochute_sim.analysis.diagnose", "Diagnosis"),
    "FitResult": ("rotochute_sim.analysis.fit", "FitResult"),
    "Calibration": ("rotochute_sim.analysis.calibrate", "Calibration"),
    "PlanResult": ("rotochute_sim.analysis.plan.planner", "PlanResult"),
    "Model": ("rotochute_sim.model.vehicle", "Model"),
    "InitialCondition": ("rotochute_sim.model.vehicle", "InitialCondition"),
    "Commands": ("rotochute_sim.model.simulator", "Commands"),
    "Trial": ("rotochute_sim.trials.format", "Trial"),
    "Effect": ("rotochute_sim.effects", "Effect"),
    "UserError": ("rotochute_sim.errors", "UserError"),
    "effects": ("rotochute_sim.effects", None),
    "MismatchWorld": ("rotochute_sim.worlds.mismatch", "MismatchWorld"),
}

__all__ = [
    "load_trial",
    "build_model",
    "simulate",
    "compare",
    "diagnose",
    "fit",
    "calibrate",
    "plan",
    "Simulation",
    "Comparison",
    "Replay",
    "Diagnosis",
    "FitResult",
    "Calibration",
    "PlanResult",
    "Model",
    "InitialCondition",
    "Commands",
    "Trial",
    "Effect",
    "UserError",
    "effects",
    "MismatchWorld",
]

if TYPE_CHECKING:  # pragma: no cover - for type checkers and editors; at run time __getattr__ loads them
    from rotochute_sim import effects
    from rotochute_sim.analysis.calibrate import Calibration
    from rotochute_sim.analysis.compare import Comparison
    from rotochute_sim.analysis.diagnose import Diagnosis
    from rotochute_sim.analysis.fit import FitResult
    from rotochute_sim.analysis.plan.planner import PlanResult
    from rotochute_sim.analysis.replay import Replay
    from rotochute_sim.api.analysis import calibrate, compare, diagnose, fit, plan
    from rotochute_sim.api.model import build_model
    from rotochute_sim.api.simulate import Simulation, simulate
    from rotochute_sim.api.trials import load_trial
    from rotochute_sim.effects import Effect
    from rotochute_sim.errors import UserError
    from rotochute_sim.model.simulator import Commands
    from rotochute_sim.model.vehicle import InitialCondition, Model
    from rotochute_sim.trials.format import Trial
    from rotochute_sim.worlds.mismatch import MismatchWorld


def __getattr__(name: str) -> object:
    """Load a public name on first use (PEP 562)."""
    try:
        module, attr = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'rotochute_sim' has no attribute {name!r}") from None
    mod = importlib.import_module(module)
    value = mod if attr is None else getattr(mod, attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    """The public names with the module's own."""
    return sorted(set(globals()) | set(__all__))
