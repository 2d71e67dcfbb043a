"""The model driven along a prescribed motion (model/along.py) against the model's own run."""

from __future__ import annotations

import numpy as np
import pytest

from rotochute_sim.model import dynamics as dyn
from rotochute_sim.model import frames
from rotochute_sim.model.along import loads_along, rotor_lag_along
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


@pytest.mark.parametrize("inertial", [0.0, 1.0])
def test_rotor_lag_along_the_models_own_turn_is_the_models(inertial):
    """Driven by the attitude and yaw rate of the model's own flight (in the air, the rotor spinning, the body
    rolled and yawing fast, frames every 2 ms), the tip-path-plane filters come back as the model integrated them,
    in either lag form: a frame's step is exact for the relaxation on the mean attitude and second order in the
    turn term, so they agree to 0.01 mrad (measured 2e-6 rad either way; splitting the turn term off to first order
    gave 1e-3 rad), where the other lag form along the same motion is off by more than 10 mrad."""
    m = build_model(sets=[f"vehicle.rotor_lag_inertial={inertial}"])
    sim = Simulator(m)
    sim.reset(InitialCondition(altitude=50.0, roll=0.3, pitch=-0.2, r=4.0, rotor_speed=300.0))
    traj = sim.run(None, 1.0, record_dt=0.002)
    X = np.ascontiguousarray(traj.x[:, : dyn.N_RIGID])
    psi_dot = frames.euler_rates(X[:, 3:6], X[:, 9:12])[:, 2]
    assert abs(X[-1, 5] - X[0, 5]) > 1.0  # it turns by more than a radian
    tau = m.params.get("vehicle.rotor_lag_tau")
    errs = {}
    for w in (0.0, 1.0):
        lag = np.zeros((len(X), 2))
        rotor_lag_along(np.ascontiguousarray(X[:, 3:6]), psi_dot, 1.0 - np.exp(-0.002 / tau), 0.002, tau, w, lag)
        errs[w] = np.abs(lag - traj.x[:, 12:14]).max()
    assert errs[inertial] < 1e-5, errs
    assert errs[1.0 - inertial] > 1e-2, errs
