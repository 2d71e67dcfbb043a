"""The Python API of rotochute_sim (``import rotochute_sim as rs``): the engine the ``rotochute`` commands use.

    import rotochute_sim as rs

    model = rs.build_model(effects=["climb_inflow:k=0.15"])        # the shipped model + an effect
    run = rs.simulate(model, [(0, 0, 180), (0.3, 2800, 180), (1.3, 0, 180)], trial=True)
    base = rs.build_model()
    comp = rs.compare(base, [run.trial])                            # rotochute compare
    print(comp.summary()); comp.to_dataframe(); comp.plot()
    diag = rs.diagnose(base, [run.trial])                           # rotochute diagnose: diag.best
    f = rs.fit(base, [run.trial], effect=diag.best)                 # rotochute fit
    rs.compare(f.model, [run.trial]).rms_position_mm                # the error falls
    f.write_overlay("fitted.yaml")                                  # for --params of compare, sim-node

Every result has ``summary()`` (the command's text), ``to_dict()`` (its ``--json``),
``to_dataframe()`` (pandas; series with the phase as a column) and ``plot()`` (a matplotlib
Figure). Units: SI inside the model and trials (m, s, rad, rad/s); the paper's units in the
results (mm, deg, m/s, deg/s, rpm), named in every column and key.

Modules: trials (load_trial), model (build_model), simulate (simulate, Simulation),
analysis (compare, diagnose, fit, calibrate, plan).
"""

from rotochute_sim.api.analysis import calibrate, compare, diagnose, fit, plan
from rotochute_sim.api.model import build_model
from rotochute_sim.api.simulate import Simulation, simulate
from rotochute_sim.api.trials import load_trial

__all__ = ["load_trial", "build_model", "simulate", "Simulation", "compare", "diagnose", "fit", "calibrate", "plan"]
