"""The effect library: contract, equations/references, loads that point where the physics says."""

import numpy as np
import pytest

import rotochute_sim.effects.library as lib
from rotochute_sim.effects import EffectError, load_effect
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
    f, _ = lib.BatterySag(r_int=0.2).loads(s)
    assert f @ s.thrust_dir_B < 0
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
