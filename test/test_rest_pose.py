"""The rest pose on the cushion (Simulator.reset_on_ground, run.settled_state): the compiled settle is the chunked
one, and the pose shared by models that differ only in what acts through the rotor."""

from __future__ import annotations

import math

import numpy as np
import pytest

import rotochute_sim.effects.library as lib
from rotochute_sim.model import dynamics as dyn
from rotochute_sim.model import run
from rotochute_sim.model.simulator import Simulator, step_control
from rotochute_sim.model.vehicle import InitialCondition, build_model


def _rest(model, psi: float) -> np.ndarray:
    """The settled paper and actuator states, computed afresh (no cache)."""
    sim = Simulator(model, settle=False)
    sim.reset_on_ground(psi_im=psi)
    return np.concatenate(sim.state())


def _rest_by_chunks(model, psi: float) -> np.ndarray:
    """The same kinetic damping written out with Simulator.advance: 2 ms chunks over 80 % of the settle time,
    velocities zeroed after each peak of kinetic energy, then the rest of the time."""
    sim = Simulator(model, settle=False)
    sim.reset(InitialCondition(altitude=model.resting_altitude(psi) + 1e-4, psi_im=psi))
    sim.dt, sim.ctl = model.dt, step_control(model.params, model.dt)
    t_settle = float(model.params.get("integrator.settle_time"))
    n_chunk = max(int(round(0.002 / sim.dt)), 1)
    mp = model.mass_properties(psi)
    e_prev = 0.0
    for _ in range(int(0.8 * t_settle / (n_chunk * sim.dt))):
        sim.advance(n_chunk)
        w, v = sim.x[9:12], sim.x[6:9]
        e = 0.5 * w @ mp.inertia @ w + 0.5 * mp.mass * v @ v
        if e < e_prev:
            sim.x[6:12] = 0.0
            e = 0.0
        e_prev = e
    sim.advance(int(round(0.2 * t_settle / sim.dt)))
    x, a = sim.state()
    a[dyn.A_CHARGE] = a[dyn.A_PHASE] = 0.0
    return np.concatenate([x, a])


@pytest.mark.parametrize("effects", [[], [lib.HardeningCushion(k3=2e6)]], ids=["bare", "hardening"])
@pytest.mark.parametrize("psi", [math.pi, 0.3])
def test_compiled_settle_is_the_chunked_one_to_the_bit(effects, psi):
    model = build_model(effects=effects)
    np.testing.assert_array_equal(_rest(model, psi), _rest_by_chunks(model, psi))


@pytest.mark.parametrize("psi", [math.pi, 0.3])
def test_rest_pose_does_not_depend_on_what_acts_through_the_rotor(psi):
    """Each constant of dynamics.ROTOR_ONLY_PRM changed by 37 % and each rotor-driven library effect at three times
    its typical size leave the rest pose unchanged to the bit; a contact constant and a wind do not."""
    ref = _rest(build_model(), psi)
    for name in dyn.ROTOR_ONLY_PRM:
        m = build_model()
        i = dyn.PRM[name]
        m.prm[i] = 1.37 * m.prm[i] if m.prm[i] != 0.0 else 0.01
        np.testing.assert_array_equal(_rest(m, psi), ref, err_msg=name)
    driven = [c for c in lib.LIBRARY if c.rotor_driven]
    assert {c.name for c in driven} == {
        "climb_inflow",
        "rotor_drag",
        "thrust_misalignment",
        "yaw_torque",
        "battery_sag",
    }
    for cls in driven:
        m = build_model(effects=[cls(**{k: 3.0 * v for k, v in cls.typical.items()})])
        np.testing.assert_array_equal(_rest(m, psi), ref, err_msg=cls.name)
    m = build_model()
    m.prm[dyn.PRM["k1n"]] *= 1.37
    assert np.max(np.abs(_rest(m, psi) - ref)) > 1e-5  # the cushion's stiffness sets how far it sinks
    assert np.max(np.abs(_rest(build_model(effects=[lib.RoomDraft(**lib.RoomDraft.typical)]), psi) - ref)) > 1e-5


def _scaled(model, key: str, factor: float):
    """The model with one constant (section.key) scaled."""
    p = model.params.copy()
    p.set(key, factor * p.display(key))
    return model.with_params(p)


def test_models_differing_in_thrust_and_rotor_effects_settle_once(monkeypatch):
    calls = []
    settle = Simulator._settle
    monkeypatch.setattr(Simulator, "_settle", lambda self, psi: calls.append(psi) or settle(self, psi))
    monkeypatch.setattr(run, "_SETTLED", {})
    base = build_model()
    thrust = _scaled(base, "rotor.thrust_lin", 1.2)
    yaw = build_model(effects=[lib.YawTorque(**lib.YawTorque.typical)])
    states = [run.settled_state(m, math.pi, x=0.1, yaw=0.4) for m in (base, thrust, yaw)]
    assert len(calls) == 1
    for x, a in states[1:]:
        np.testing.assert_array_equal(x, states[0][0])
        np.testing.assert_array_equal(a, states[0][1])
    run.settled_state(_scaled(base, "contact.k1n", 1.2), math.pi)
    assert len(calls) == 2  # the cushion's own constant: a pose of its own
