"""The effect library: contract, equations/references, loads that point where the physics says."""

import numpy as np
import pytest

import rotochute_sim.effects.library as lib
from rotochute_sim.effects import EffectError, load_effect, moves_motor
from rotochute_sim.model import dynamics as dyn
from rotochute_sim.model.simulator import Simulator
from rotochute_sim.model.vehicle import build_model

REQUIRED = {
    "climb_inflow",
    "rotor_drag",
    "thrust_misalignment",
    "yaw_torque",
    "hardening_cushion",
    "room_draft",
    "battery_sag",
}


def test_library_has_the_required_effects_documented():
    names = {c.name for c in lib.LIBRARY}
    assert REQUIRED <= names
    for cls in lib.LIBRARY:
        assert cls.equation and cls.reference and cls.__doc__
        assert set(cls.typical) == set(cls.params)
        assert all(v == 0.0 for v in cls.params.values()), "effects are off by default"
        assert load_effect(cls.name).name == cls.name


def _snap(rotor=320.0, vel=(0.5, -0.3, -1.0), alt=None):
    sim = Simulator(build_model())
    x, a = sim.state()
    if alt is not None:
        x[2] = -alt
    x[6:9] = vel
    a[0] = rotor
    sim.set_state(x, a)
    sim.set_commands(rotor, np.pi)
    return sim.snapshot()


def test_default_values_give_no_load():
    s = _snap()
    for cls in lib.LIBRARY:
        f, m = cls().loads(s)
        assert np.allclose(f, 0) and np.allclose(m, 0), cls.name


def test_loads_have_the_physical_sign():
    s = _snap(alt=1.0)  # airborne, climbing (w < 0, z down), moving forward
    f, _ = lib.ClimbInflow(k=0.15).loads(s)
    assert f @ s.thrust_dir_B < 0, "climbing lowers the thrust"
    f, _ = lib.RotorDrag(c_h=2e-4).loads(s)
    assert f[0] < 0 and f[1] > 0, "H-force opposes in-plane airspeed"
    _, m = lib.YawTorque(c_q=2e-9).loads(s)
    assert m[2] > 0 and abs(m[2] - 2e-9 * 320**2) < 1e-6
    assert 0.0 < lib.BatterySag(r_int=0.2).motor_target_factor(s) < 1.0, "a sagging supply slows the motor"
    f, _ = lib.RoomDraft(wind_x=1.0, wind_y=0.0).loads(_snap(vel=(0, 0, 0), alt=1.0))
    assert f[0] > 0, "a draft along +x pushes a still body along +x"


def test_hardening_cushion_pushes_out_of_the_ground_only_in_contact():
    _snap(rotor=0.0, vel=(0, 0, 0))
    s_pen = Simulator(build_model()).snapshot()
    f, _ = lib.HardeningCushion(k3=4e5).loads(s_pen)
    assert f[2] < 0, "up is -z in body axes of an upright vehicle"
    f, m = lib.HardeningCushion(k3=4e5).loads(_snap(rotor=0.0, alt=1.0))
    assert np.allclose(f, 0) and np.allclose(m, 0)


def test_user_effect_file_works_like_a_library_one(tmp_path):
    p = tmp_path / "mine.py"
    p.write_text(
        "import numpy as np\nfrom rotochute_sim.effects import Effect\n"
        "class Push(Effect):\n    name='push'\n    params={'fz': 0.0}\n"
        "    def loads(self, s):\n        return np.array([0,0,-self.p['fz']]), np.zeros(3)\n"
    )
    e = load_effect(f"{p}:Push:fz=0.1")
    assert e.p["fz"] == 0.1
    m = build_model(effects=[e])
    tr = Simulator(m).run(None, 0.2, record_dt=0.01)
    assert np.isfinite(tr.pos_I).all()
    with pytest.raises(EffectError):
        load_effect("no_such_effect")


def _random_states(x0, a0, rng, n, near_ground):
    """n random (x, a, rotor_cmd) about the settled state (x0, a0): airborne, or pressed into the cushion."""
    for _ in range(n):
        x, a = x0.copy(), a0.copy()
        x[0:2] += rng.normal(0, 0.5, 2)
        x[2] += rng.uniform(0.0, 4e-3) if near_ground else -rng.uniform(0.5, 3.0)
        x[3:6] += rng.normal(0, 0.05 if near_ground else 0.6, 3)
        x[6:9] = rng.normal(0, 1.5, 3)
        x[9:12] = rng.normal(0, 2.0, 3)
        x[12:14] = x[3:5] + rng.normal(0, 0.05, 2)
        a[dyn.A_OMEGA] = rng.uniform(0, 420)
        a[dyn.A_PSI] = rng.uniform(-np.pi, np.pi)
        yield x, a, rng.choice([0.0, 335.0])


@pytest.mark.parametrize("cls", lib.LIBRARY, ids=lambda c: c.name)
def test_compiled_load_equals_the_python_reference(cls):
    """Every library effect, evaluated inside the compiled right-hand side, gives its Python loads(s) to ~1e-12."""
    rng = np.random.default_rng(abs(hash(cls.name)) % 2**32)
    e = cls(**cls.typical)
    sim = Simulator(build_model(effects=[e]))
    eff, python = sim.model.effect_block()
    assert not python and eff[dyn.EFF[cls.name]] == 1.0
    n_loaded = 0
    x0, a0 = sim.state()
    for near in (False, True):
        for x, a, cmd in _random_states(x0, a0, rng, 25, near):
            sim.set_state(x, a)
            sim.set_commands(cmd, a[dyn.A_PSI])
            s = sim.snapshot()  # the compiled right-hand side at this state: its effect loads into out
            compiled = sim.out[dyn.O_EF : dyn.O_EF + 6].copy()
            f, m = e.loads(s)
            ref = np.concatenate([f, m])
            # scale: the effect's size at this state; 1e-12 of it covers rounding in sums of a few terms
            scale = max(np.abs(ref).max(), 1e-300)
            np.testing.assert_allclose(compiled, ref, rtol=1e-12, atol=1e-12 * scale)
            # an effect on the motor: the compiled motor rate is the first-order motor toward its Python target
            target = cmd * e.motor_target_factor(s)
            tau = sim.model.params.get("rotor.motor_tau_up" if target >= a[dyn.A_OMEGA] else "rotor.motor_tau_down")
            rate = (target - a[dyn.A_OMEGA]) / tau
            assert s.rotor_accel == pytest.approx(rate, rel=1e-12, abs=1e-9)
            n_loaded += np.abs(ref).max() > 0 or (moves_motor(cls) and cmd > 0 and target < cmd)
    assert n_loaded >= 10, "the states must exercise the effect (non-zero loads, or a lowered motor target)"


def test_battery_sag_steady_rotor_speed_is_the_fixed_point_of_the_sagging_motor():
    """Held at a command on the ground, the rotor settles where Omega = cmd (1 - r I(Omega) / V): solved by brentq."""
    from scipy.optimize import brentq

    from rotochute_sim.model.params import RPM

    r_int = 0.08
    cmd = 1500.0 * RPM  # rad/s: below lift-off, so the vehicle rests and only the motor moves
    m = build_model(effects=[lib.BatterySag(r_int=r_int)])
    P = m.params
    i0, i1, i2 = P.get("rotor.current_0"), P.get("rotor.current_lin"), P.get("rotor.current_quad")  # SI: A, A s, A s^2
    v = P.get("rotor.battery_voltage")

    def gap(om):
        return cmd * (1.0 - r_int * (i0 + i1 * om + i2 * om * om) / v) - om

    steady = brentq(gap, 0.5 * cmd, cmd, xtol=1e-12)
    sim = Simulator(m)
    sim.set_commands(cmd, sim.psi_cmd)
    tau = max(P.get("rotor.motor_tau_up"), P.get("rotor.motor_tau_down"))
    sim.advance(int(round(30 * tau / sim.dt)))  # 30 time constants: e^-30 of the start is left (the loop gain < 1)
    omega = sim.a[dyn.A_OMEGA]
    assert steady < 0.97 * cmd  # the sag is a few percent at this current
    assert omega == pytest.approx(steady, rel=1e-9)
    # and the model's own laws give the thrust at the speed reached (no load of the effect's own)
    thrust = sim.diagnostics()[dyn.O_THRUST]
    ref = build_model()
    sim0 = Simulator(ref)
    x, a = sim.state()
    sim0.set_state(x, a)
    sim0.set_commands(cmd, sim.psi_cmd)
    assert thrust == pytest.approx(sim0.diagnostics()[dyn.O_THRUST], rel=1e-12)


class _PythonClimb(lib.ClimbInflow):
    """The library's climb inflow as a user's subclass: evaluated from Python (the slow path)."""

    def loads(self, s):
        return super().loads(s)


def test_compiled_and_python_paths_agree_in_a_hop_with_a_user_effect(tmp_path):
    """climb_inflow compiled + a user Python effect == both in Python, through a hop (same RK4 steps)."""
    from rotochute_sim.model.simulator import Commands

    p = tmp_path / "push.py"
    p.write_text(
        "import numpy as np\nfrom rotochute_sim.effects import Effect\n"
        "class Push(Effect):\n    name='push'\n    params={'fx': 0.0}\n"
        "    def loads(self, s):\n        return np.array([self.p['fx'], 0.0, 0.0]), np.zeros(3)\n"
    )
    cmd = Commands.pulse(3000 * np.pi / 30, 0.5)
    sets = ["integrator.adaptive=0"]
    mix = build_model(sets=sets, effects=[lib.ClimbInflow(k=0.15), load_effect(f"{p}:Push:fx=0.01")])
    slow = build_model(sets=sets, effects=[_PythonClimb(k=0.15), load_effect(f"{p}:Push:fx=0.01")])
    assert mix.effect_block()[1][0].name == "push" and len(slow.effect_block()[1]) == 2
    a = Simulator(mix).run(cmd, 0.8, record_dt=0.01)
    b = Simulator(slow).run(cmd, 0.8, record_dt=0.01)
    assert a.altitude.max() > mix.resting_altitude() + 0.05  # it flew
    # the same arithmetic up to the order of the sums: differences at rounding level, grown by the contact
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.col("eff_F_z"), b.col("eff_F_z"), rtol=0, atol=1e-9)


class _PythonSag(lib.BatterySag):
    """The library's battery sag as a user's subclass: its motor hook asked from Python (the slow path)."""

    def motor_target_factor(self, s):
        return super().motor_target_factor(s)


def test_compiled_and_python_paths_agree_on_an_effect_on_the_motor():
    """battery_sag compiled == the same sag through the Python path's motor hook, through a hop (same RK4 steps)."""
    from rotochute_sim.model.simulator import Commands

    cmd = Commands.pulse(3000 * np.pi / 30, 0.5)
    sets = ["integrator.adaptive=0"]
    fast = build_model(sets=sets, effects=[lib.BatterySag(r_int=0.08)])
    slow = build_model(sets=sets, effects=[_PythonSag(r_int=0.08)])
    plain = build_model(sets=sets)
    assert not fast.effect_block()[1] and len(slow.effect_block()[1]) == 1
    a = Simulator(fast).run(cmd, 0.8, record_dt=0.01)
    b = Simulator(slow).run(cmd, 0.8, record_dt=0.01)
    c = Simulator(plain).run(cmd, 0.8, record_dt=0.01)
    assert a.rotor_speed.max() < 0.97 * c.rotor_speed.max()  # the sag slowed the rotor by a few percent
    np.testing.assert_allclose(a.rotor_speed, b.rotor_speed, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-9)


def test_fitted_values_reach_the_compiled_model():
    """A value set through effect.p after the model is built is what the next run uses (never stale)."""
    from rotochute_sim.model.simulator import Commands

    cmd = Commands.pulse(3000 * np.pi / 30, 0.6)
    m = build_model(effects=["climb_inflow:k=0.0"])
    sim = Simulator(m)
    x0, a0 = sim.state()
    base = sim.run(cmd, 1.0, record_dt=0.01)
    m.effects[0].p["k"] = 0.3
    sim.set_state(x0, a0)
    changed = sim.run(cmd, 1.0, record_dt=0.01)
    fresh = Simulator(build_model(effects=["climb_inflow:k=0.3"])).run(cmd, 1.0, record_dt=0.01)
    assert changed.altitude.max() < base.altitude.max() - 0.01  # climb inflow takes thrust away
    np.testing.assert_allclose(changed.x, fresh.x, rtol=0, atol=1e-12)


def test_a_non_finite_library_value_is_a_clear_error():
    m = build_model(effects=["climb_inflow:k=0.1"])
    m.effects[0].p["k"] = float("nan")
    with pytest.raises(EffectError, match="climb_inflow.*'k'"):
        Simulator(m, settle=False).advance(2)
