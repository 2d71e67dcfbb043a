"""The mismatch world (rotochute_sim/worlds): physical, sane, independent of the model, and different from it."""

from __future__ import annotations

import ast
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from rotochute_sim.errors import UserError
from rotochute_sim.worlds import kernel as K
from rotochute_sim.worlds.build import load_world_params, world_names
from rotochute_sim.worlds.mismatch import (
    EFFECTS,
    MismatchWorld,
    WorldRun,
    parse_effects,
    parse_world_spec,
    simulate_trial,
    world_params_path,
)

RPM = math.pi / 30.0
HOP_2800 = [(0.0, 0.0, 0.0), (0.3, 2800.0, 0.0), (1.3, 0.0, 0.0)]  # paper H1: 1 s pulse, mass along I_B
WORLDS = Path(__file__).resolve().parents[1] / "rotochute_sim" / "worlds"


@pytest.fixture(scope="module")
def world() -> MismatchWorld:
    return MismatchWorld()


def _truth(effects=None, commands=HOP_2800, init=None, duration=3.0, world=None):
    tr = simulate_trial(
        commands, init=init, effects=effects, duration=duration, noise_mm=0.0, occlusion=0.0, world=world
    )
    return tr.time, tr.truth


# ---- the world's numbers and its independence -----------------------------------------------
def test_every_world_number_has_a_unit_and_a_reason():
    base = yaml.safe_load(world_params_path().read_text())
    assert len(base) > 40
    for name in world_names():
        data = yaml.safe_load(world_params_path(name).read_text())
        assert set(data) <= set(base), name  # another world lists only numbers of the base world
        for key, entry in data.items():
            assert set(entry) == {"value", "unit", "source"}, (name, key)
            assert str(entry["source"]).strip(), f"{name}: {key} has no reason"


def test_another_world_amends_the_base_worlds_numbers(tmp_path):
    """second_build changes the numbers its file lists and keeps the others; a key the base lacks is refused by name."""
    base = load_world_params()
    other = load_world_params(world_params_path("second_build"))
    listed = set(yaml.safe_load(world_params_path("second_build").read_text()))
    assert set(other) == set(base) and len(listed) >= 10
    for key in base:
        same = np.allclose(other[key], base[key])
        assert same != (key in listed), key  # every listed number differs, every other is the base world's
    assert other["pad_curvature_radius"] == pytest.approx(0.20)  # cm -> m by the project's loader
    bad = tmp_path / "w.yaml"
    bad.write_text('thrust_exponnt: {value: 2.0, unit: "-", source: "typo"}\n')
    with pytest.raises(UserError, match="w.yaml.*thrust_exponnt"):
        MismatchWorld(params_file=bad)
    w = MismatchWorld.from_spec("second_build:yaw_torque", seed=3)
    assert (w.name, w.seed, w.spec) == ("second_build", 3, "second_build:yaw_torque:c_q=2e-09")
    assert (
        MismatchWorld.from_spec(w.spec).stamp() == w.stamp() != MismatchWorld.from_spec("mismatch:yaw_torque").stamp()
    )


def test_world_does_not_import_the_models_loads():
    forbidden = {
        "rotochute_sim.model.dynamics",
        "rotochute_sim.model.vehicle",
        "rotochute_sim.model.simulator",
        "rotochute_sim.model.hull",
        "rotochute_sim.model.massprops",
        "rotochute_sim.effects.library",
        "rotochute_sim.effects",
    }
    for path in WORLDS.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                names = {node.module} | {f"{node.module}.{a.name}" for a in node.names}
            elif isinstance(node, ast.Import):
                names = {a.name for a in node.names}
            else:
                continue
            assert not names & forbidden, f"{path.name} imports {names & forbidden}"


def test_hidden_effects_mean_the_library_effects():
    """Same names, parameters and typical sizes as effects/library.py (the test may read the library; the world does not)."""
    from rotochute_sim.effects.library import LIBRARY

    lib = {cls.name: cls for cls in LIBRARY}
    assert set(EFFECTS) == set(lib)
    for name, cls in lib.items():
        assert set(EFFECTS[name]) == set(cls.params), name
        assert parse_effects({name: {}})[name] == pytest.approx(cls.typical), name


def test_world_spec_parsing():
    assert parse_world_spec("mismatch") == ("mismatch", {})
    name, eff = parse_world_spec("mismatch:climb_inflow:k=0.2,thrust_misalignment:tilt_x=0.01,tilt_y=-0.02,yaw_torque")
    assert name == "mismatch"
    assert eff["climb_inflow"] == {"k": 0.2}
    assert eff["thrust_misalignment"] == {"tilt_x": 0.01, "tilt_y": -0.02}
    assert eff["yaw_torque"] == {"c_q": pytest.approx(2e-9)}  # named alone: typical size
    assert parse_effects({"room_draft": {"wind_x": 1.0}})["room_draft"] == {"wind_x": 1.0, "wind_y": 0.0}
    assert parse_world_spec("second_build:rotor_drag")[0] == "second_build"
    with pytest.raises(UserError, match="worlds: mismatch, second_build"):
        parse_world_spec("earth")
    for bad in ("earth", "mismatch:no_such_effect", "mismatch:climb_inflow:kk=1", "mismatch:climb_inflow:k=abc"):
        with pytest.raises(UserError):
            parse_world_spec(bad)
    # an effect's second value after a colon instead of a comma: the error says how to write it
    with pytest.raises(UserError, match="separated by commas: room_draft:wind_x=V1,OTHER=V2"):
        parse_world_spec("mismatch:room_draft:wind_x=1.6:wind_y=-1.0")


# ---- physics: closed forms and conservation ---------------------------------------------------
def test_free_fall_conserves_energy_and_follows_the_closed_form():
    """No air, no rotor, spinning while it falls, before contact: z = z0 + g t^2 / 2 exactly (RK4 is exact on a
    quadratic), x = vx t; rotational energy and the angular momentum in inertial axes constant (torque-free Eq. 5)."""
    w = MismatchWorld(overrides={"air_density": 0.0})
    w.reset({"altitude": 3.0, "vx": 0.4, "p": 2.0, "q": -1.5, "r": 4.0, "psi_im": 0.7})
    run = w.run(np.array([0.0]), np.array([0.0]), np.array([0.7]), 0.5, 0.01)
    g = w.prm[K.G]
    t = run.t
    assert np.all(run.col("n_contact") == 0)
    np.testing.assert_allclose(run.pos_I[:, 2], -3.0 + 0.5 * g * t**2, atol=1e-9)
    np.testing.assert_allclose(run.pos_I[:, 0], 0.4 * t, atol=1e-9)
    _, _, inertia = w.mass_properties(0.7)
    om = run.omega_B
    e_rot = 0.5 * np.einsum("ni,ij,nj->n", om, inertia, om)
    h_I = np.einsum("nij,nj->ni", run.R, om @ inertia.T)
    # RK4 at 0.25 ms on a 4 rad/s spin: relative drift ~ (omega dt)^4 per step, far below 1e-8
    np.testing.assert_allclose(e_rot, e_rot[0], rtol=1e-8)
    np.testing.assert_allclose(h_I, np.broadcast_to(h_I[0], h_I.shape), atol=1e-10)
    e_tot = 0.5 * w.mass_properties(0.7)[0] * np.sum(run.s[:, K.S_VEL : K.S_VEL + 3] ** 2, axis=1) + e_rot
    e_tot -= w.mass_properties(0.7)[0] * g * run.pos_I[:, 2]
    np.testing.assert_allclose(e_tot, e_tot[0], rtol=1e-9)


def test_resting_vehicle_settles_on_its_static_balance(world):
    """Dropped 3 mm onto the cushion it comes to rest where weight = the vertices' spring forces (solved apart by
    least squares); the penetration matches the paraboloid's closed form (n+1) m g A d_ref^n / (2 pi R_c F_ref) = d^(n+1)."""
    psi = math.pi
    z, phi, theta = world.rest_pose(psi)
    world.reset({"altitude": -z + 3e-3, "roll": phi, "pitch": theta, "psi_im": psi})
    world.set_commands(0.0, psi)
    world.advance(int(round(3.0 / world.dt)))
    x = world.x
    assert x[2] == pytest.approx(z, abs=2e-5)  # 0.02 mm: the rocking has died out
    assert x[3] == pytest.approx(phi, abs=math.radians(0.05))
    assert x[4] == pytest.approx(theta, abs=math.radians(0.05))
    m = world.mass_properties(psi)[0]
    assert world.diagnostics()["normal_force"] == pytest.approx(m * world.prm[K.G], rel=5e-3)
    # penetration of the pad's continuous surface at its lowest point (tilted paraboloid, fine sampling)
    wp = world.wp
    r = np.linspace(0, wp["pad_radius"], 400)[:, None]
    a = np.linspace(0, 2 * np.pi, 720)[None, :]
    surf = np.stack(
        [r * np.cos(a), r * np.sin(a), wp["bottom_wl"] - r**2 / (2 * wp["pad_curvature_radius"]) + 0 * a], -1
    )
    rel = surf.reshape(-1, 3) - world.cg_F_at(psi)
    depth = (x[2] + rel @ world.R[2]).max()
    n, fref, dref = wp["contact_exponent"], wp["contact_force_ref"], wp["contact_depth_ref"]
    closed = (
        (n + 1) * m * wp["gravity"] * world.shape.pad_area * dref**n / (2 * np.pi * wp["pad_curvature_radius"] * fref)
    ) ** (1 / (n + 1))
    # ~25 vertices carry the weight: the lattice's discreteness and the tilt allow ~10 %
    assert depth == pytest.approx(closed, rel=0.10)
    assert 0.5e-3 < depth < 3e-3


@pytest.mark.parametrize("name", world_names())
def test_hops_reach_the_papers_apexes(name):
    """Paper H1 (2800 rpm, 1 s, 1.07 m) and H4 (4000 rpm, 3.11 m): within the stated 20 % band, in every world."""
    w = MismatchWorld(params_file=world_params_path(name))
    for rpm, psi, target in ((2800.0, 0.0, 1.07), (4000.0, 90.0, 3.11)):
        _, T = _truth(commands=[(0, 0, psi), (0.3, rpm, psi), (1.3, 0, psi)], duration=2.5, world=w)
        assert T["z_m"].max() == pytest.approx(target, rel=0.20), rpm


@pytest.mark.parametrize("name", world_names())
def test_drop_bounces_like_the_paper(name):
    """Paper D1: a 1.2 m drop bounces to 13-14 cm (mass centre); within 20 %, in every world."""
    w = MismatchWorld(params_file=world_params_path(name))
    _, T = _truth(commands=[(0, 0, 180)], init={"altitude": 1.2, "roll": math.radians(1.5)}, duration=1.2, world=w)
    nc = T["n_contact"]
    k1 = int(np.argmax(nc > 0))
    k2 = k1 + int(np.argmax(nc[k1:] == 0))
    k3 = k2 + int(np.argmax(nc[k2:] > 0))
    assert T["z_m"][k2:k3].max() == pytest.approx(0.135, rel=0.20)


def test_halving_the_step_moves_apex_and_bounce_less_than_half_a_millimetre():
    out = []
    for dt in (2.5e-4, 1.25e-4):
        w = MismatchWorld(dt=dt)
        _, T = _truth(duration=2.0, world=w)
        _, D = _truth(commands=[(0, 0, 180)], init={"altitude": 1.2}, duration=0.75, world=w)
        out.append((T["z_m"].max(), D["z_m"][375:].max()))
    assert abs(out[0][0] - out[1][0]) < 5e-4
    assert abs(out[0][1] - out[1][1]) < 5e-4


def test_servo_and_motor_follow_their_own_laws(world):
    """The ESC slew limit: the rotor speed can never rise faster than motor_slew_up; the servo turns at <= servo_rate."""
    world.reset_on_ground(psi_im=0.0)
    world.set_commands(4000 * RPM, math.pi / 2)
    speeds, psis = [], []
    for _ in range(200):
        world.advance(4)  # 1 ms
        speeds.append(world.rotor_speed)
        psis.append(world.psi_im)
    assert speeds[-1] > 0
    assert np.max(np.diff(speeds)) / 1e-3 <= world.wp["motor_slew_up"] * (1 + 1e-6)
    assert np.max(np.abs(np.diff(psis))) / 1e-3 <= world.wp["servo_rate"] * (1 + 1e-6)
    assert world.t == pytest.approx(0.2)


# ---- different from the model -----------------------------------------------------------------
def test_the_shipped_model_is_clearly_wrong_on_world_trials(tmp_path):
    from rotochute_sim.analysis.compare import compare_trials
    from rotochute_sim.model.vehicle import build_model

    trial = simulate_trial(HOP_2800, duration=3.0, seed=3)
    comp = compare_trials([trial], build_model())
    # measured: ~300 mm on this hop; the marker noise alone gives < 1 mm
    assert comp.rms_position_mm > 50.0


@pytest.mark.parametrize(
    ("name", "what", "minimum"),
    [
        ("climb_inflow", "apex_mm", 100.0),  # measured 373 mm lower
        ("battery_sag", "apex_mm", 100.0),  # measured 323 mm lower
        ("rotor_drag", "flight_deg", 3.0),  # measured 10 deg of pitch before landing
        ("thrust_misalignment", "flight_mm", 50.0),  # measured 190 mm RMS in flight
        ("yaw_torque", "yaw_deg", 4.0),  # measured 12 deg of yaw before landing
        ("room_draft", "flight_mm", 50.0),  # measured 220 mm RMS in flight
        ("hardening_cushion", "drop_mm", 10.0),  # measured 55 mm RMS over a drop
    ],
)
def test_each_hidden_effect_changes_the_motion_at_its_typical_size(name, what, minimum):
    """At the library's typical size every effect moves the world far more than the 0.5 mm marker noise."""
    if what == "drop_mm":
        kw = {"commands": [(0, 0, 180)], "init": {"altitude": 1.2, "roll": math.radians(1.5)}, "duration": 2.0}
    else:
        kw = {"duration": 1.9}  # to just before the hop lands
    t, base = _truth(**kw)
    _, eff = _truth(effects={name: {}}, **kw)
    dp = np.linalg.norm(np.column_stack([eff[k] - base[k] for k in ("x_m", "y_m", "z_m")]), axis=1) * 1e3
    size = {
        "apex_mm": abs(eff["z_m"].max() - base["z_m"].max()) * 1e3,
        "flight_mm": float(np.sqrt(np.mean(dp**2))),
        "drop_mm": float(np.sqrt(np.mean(dp**2))),
        "flight_deg": float(np.max(np.abs(eff["pitch_deg"] - base["pitch_deg"]))),
        "yaw_deg": float(np.max(np.abs(eff["yaw_deg"] - base["yaw_deg"]))),
    }[what]
    assert size > minimum


# ---- trials -----------------------------------------------------------------------------------
def test_world_trials_load_and_the_estimator_reads_rotor_speed(tmp_path):
    from rotochute_sim.sensing.estimator import estimate_trial
    from rotochute_sim.trials.format import write_trial
    from rotochute_sim.trials.load import load_trial

    trial = simulate_trial(HOP_2800, effects="climb_inflow:k=0.15", duration=2.0, seed=5)
    back = load_trial(write_trial(trial, tmp_path / "t"))
    assert back.n_frames == 1001 and back.frame_rate_hz == 500.0
    assert np.isnan(back.markers).any()  # 2 % occlusions
    np.testing.assert_allclose(back.rotor_cmd, np.array([0.0, 2800.0, 0.0]) * RPM)  # as sent, not as acted
    assert back.extra["simulated"]["world"] == "mismatch:climb_inflow:k=0.15"
    est = estimate_trial(back)
    k = (back.time > 1.0) & (back.time < 1.25)  # powered, near full speed
    true_rpm = back.truth["rotor_speed_rpm"][k]
    assert np.nanmean(est.rotor_speed[k] / RPM) == pytest.approx(true_rpm.mean(), rel=0.02)
    assert true_rpm.mean() > 2000


def test_simulate_trial_is_deterministic_for_a_seed():
    a = simulate_trial(HOP_2800, duration=0.5, seed=7)
    b = simulate_trial(HOP_2800, duration=0.5, seed=7)
    c = simulate_trial(HOP_2800, duration=0.5, seed=8)
    np.testing.assert_array_equal(a.markers, b.markers)
    assert not np.array_equal(np.nan_to_num(a.markers), np.nan_to_num(c.markers))


def test_standard_trials_are_cached_and_deterministic(tmp_path):
    from rotochute_sim.trials.load import load_trial
    from rotochute_sim.worlds.trialsets import STANDARD, standard_trials

    assert sum(s.duration for s in STANDARD) == pytest.approx(19.5)
    paths = standard_trials(None, tmp_path)
    assert [p.name for p in paths] == [s.name for s in STANDARD]
    stamp = [(p / "markers.csv").stat().st_mtime_ns for p in paths]
    again = standard_trials("mismatch", tmp_path)
    assert [(p / "markers.csv").stat().st_mtime_ns for p in again] == stamp  # reused, not re-simulated
    other = standard_trials("mismatch:yaw_torque", tmp_path / "yaw")
    drop = load_trial(paths[0])
    assert drop.truth["z_m"][0] == pytest.approx(1.2)
    hop = load_trial(other[2])
    assert np.abs(hop.truth["yaw_deg"]).max() > 4.0


def test_stepping_interface_is_the_simulators(world):
    """The names the sim node uses: reset_on_ground, set_commands, advance, t, dt, x[0:12], a[A_*], cg_F_at."""
    world.reset_on_ground(psi_im=math.pi, settle=True)
    assert world.t == 0.0 and world.x.shape == (12,) and world.a.shape == (4,)
    z, _, _ = world.rest_pose(math.pi)
    assert world.x[2] == pytest.approx(z)
    world.set_commands(2000 * RPM, math.pi)
    world.advance(400)
    assert world.t == pytest.approx(0.1)
    assert world.a[0] == world.rotor_speed > 0 and world.a[1] == world.rotor_phase > 0
    assert world.cg_F_at(math.pi)[2] == pytest.approx(0.20, abs=1e-3)
    assert isinstance(world.run(np.array([0.0]), np.array([0.0]), np.array([math.pi]), 0.2, 0.002), WorldRun)


def test_cli_simulate_world(tmp_path):
    cmd = tmp_path / "commands.csv"
    cmd.write_text("time_s,rotor_speed_cmd_rpm,servo_cmd_deg\n0,0,180\n0.3,2540,180\n1.3,0,180\n")
    apex = {}
    for world in ("mismatch", "second_build"):
        out = tmp_path / world
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "rotochute_sim.cli",
                "simulate",
                "--world",
                f"{world}:climb_inflow:k=0.15",
                "--commands",
                str(cmd),
                "--duration",
                "2.0",
                "--out",
                str(out),
            ],
            capture_output=True,
            text=True,
        )
        assert r.returncode == 0, r.stderr
        meta = yaml.safe_load((out / "trial.yaml").read_text())
        assert meta["simulated"]["world"] == f"{world}:climb_inflow:k=0.15"
        assert meta["simulated"]["world_stamp"] == MismatchWorld.from_spec(f"{world}:climb_inflow:k=0.15").stamp()
        apex[world] = np.loadtxt(out / "truth.csv", delimiter=",", skiprows=1, usecols=3).max()
    assert apex["mismatch"] != pytest.approx(apex["second_build"], rel=0.05)  # the other build flew, not the first
    bad = subprocess.run(
        [
            sys.executable,
            "-m",
            "rotochute_sim.cli",
            "simulate",
            "--world",
            "venus",
            "--commands",
            str(cmd),
            "--out",
            str(tmp_path / "venus"),
        ],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "unknown world 'venus'" in bad.stderr


# ---- the ROS sim node drives the world in place of the model -----------------------------------
@pytest.mark.timeout(120)
def test_sim_node_flies_the_world(ros_context):
    from rotochute_sim.nodes.sim_node import SimNode

    world = MismatchWorld(effects={"yaw_torque": {}})
    node = SimNode(ros_context, None, world=world, seed=2)
    try:
        assert node.sim is world and node.substeps * world.dt == pytest.approx(1e-3)
        assert world.t == 0.0 and world.x[2] == pytest.approx(world.rest_pose(math.pi)[0])
        z_max = 0.0
        for k in range(1000):  # 2 s of simulated time, the throttle sent at 50 Hz for 1 s
            if k % 10 == 0 and world.t < 1.0:
                node.link.command(world.t, rotor=2800 * RPM, servo=math.pi)
            node.step_frame()
            z_max = max(z_max, -world.x[2])
        assert world.t == pytest.approx(2.0)
        assert z_max > 0.4  # it hopped
        assert abs(math.degrees(world.x[5])) > 3.0  # the hidden yaw torque turned it
        assert "world: MismatchWorld(mismatch, yaw_torque" in node.vehicle_text
        node.reset()  # the ~/reset service: back to rest on the cushion, simulation time runs on
        assert world.t == 0.0 and node.now() == pytest.approx(2.0)
        assert world.x[2] == pytest.approx(world.rest_pose(math.pi)[0]) and world.rotor_speed == 0.0
    finally:
        node.destroy()


@pytest.mark.timeout(90)
def test_sim_node_cli_takes_a_world():
    env = dict(__import__("os").environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    args = [sys.executable, "-m", "rotochute_sim.cli.main", "sim-node", "--duration", "0.2", "--real-time-factor", "0"]
    r = subprocess.run([*args, "--world", "mismatch:climb_inflow:k=0.15"], env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "stopped at t=0.2" in r.stderr and "MismatchWorld(mismatch, climb_inflow:k=0.15)" in r.stderr
    r = subprocess.run(
        [*args, "--world", "mismatch", "--effect", "yaw_torque"], env=env, capture_output=True, text=True
    )
    assert r.returncode == 2 and "--world" in r.stderr
