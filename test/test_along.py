"""The model driven along a prescribed motion (model/along.py) against the model's own run."""

from __future__ import annotations

import numpy as np
import pytest

from rotochute_sim.model import dynamics as dyn
from rotochute_sim.model.along import loads_along
from rotochute_sim.model.simulator import Simulator
from rotochute_sim.model.vehicle import InitialCondition, build_model


def _along(m, traj, x0, every):
    """loads_along over every ``every``-th recorded frame of a run."""
    X, act = traj.x[::every].copy(), traj.a[::every].copy()
    cmd = np.stack([traj.rotor_cmd[::every], traj.psi_cmd[::every]], axis=1).astype(float)
    n, nv = len(X), m.n_vertices
    outs, das = np.zeros((n, dyn.N_OUT)), np.zeros((n, dyn.N_AUX))
    vd, vf, vv = np.zeros((n, nv)), np.zeros((n, nv)), np.zeros((n, nv, 3))
    dt_f = every * m.dt
    loads_along(X, act, cmd, x0, dt_f, every, m.prm, m.verts, m.rmax, True, outs, das, vd, vf, vv)
    return outs


@pytest.mark.parametrize("every, tol", [(1, 0.01), (4, 0.05)])
def test_contact_force_along_the_models_own_drop_is_the_models(every, tol):
    """Driven along its own recorded drop (frames every 0.25 or 1 ms, the springs integrated at the model's step
    between them), the model gives back the contact force of its run: the springs are the only state integrated
    here, and the rigid motion between frames is the run's within the linear interpolation's error, which grows
    with the frame interval (measured: 0.17 % of the 40 N peak at 0.25 ms, 2.9 % at 1 ms, 12 % at 2 ms)."""
    m = build_model()
    sim = Simulator(m)
    sim.reset(InitialCondition(altitude=0.25, roll=np.radians(8.0), pitch=np.radians(-5.0)))
    x0 = sim.x.copy()
    assert not np.any(x0[dyn.N_RIGID :])  # in the air: every spring relaxed
    traj = sim.run(None, 1.5, record_dt=m.dt)
    outs = _along(m, traj, x0, every)
    fc_run = np.linalg.norm(traj.out[::every, dyn.O_FC : dyn.O_FC + 3], axis=1)
    fc_along = np.linalg.norm(outs[:, dyn.O_FC : dyn.O_FC + 3], axis=1)
    weight = m.mass_properties(np.pi).mass * m.params.get("environment.gravity")
    assert fc_run.max() > 10.0 * weight  # there was an impact
    assert np.abs(fc_along - fc_run).max() < tol * fc_run.max(), np.abs(fc_along - fc_run).max() / fc_run.max()
    # after the bounces it rocks on the cushion carrying about its weight
    assert abs(fc_along[-1] - weight) < 0.05 * weight, (fc_along[-1], weight)
