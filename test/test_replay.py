"""The analysis core against closed forms: the replay of a model through a trial and the residual-load path.

- needed loads along a parabola (free flight in vacuum) are m g and nothing else, and the
  model (gravity only there) leaves no residual;
- a pure yaw spin at constant angular acceleration needs M_z = I_zz r-dot (Eq. 5);
- a trial made by the model and replayed through the same model gives ~zero error under
  every restart policy;
- compare, diagnose and fit report the same before-error for the same trials and policy;
- the phase debounce.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rotochute_sim.analysis import residuals as R
from rotochute_sim.analysis.phases import CONTACT, PHASES, POWERED, RESTING, UNPOWERED, debounce
from rotochute_sim.analysis.replay import RESTART_POLICIES, error_summary, measure, replay
from rotochute_sim.cli.main import main as cli_main
from rotochute_sim.model.frames import T_IB
from rotochute_sim.model.params import RPM
from rotochute_sim.model.simulator import Commands
from rotochute_sim.model.vehicle import InitialCondition, build_model
from rotochute_sim.sensing.markers import MarkerLayout, marker_positions_world_batch
from rotochute_sim.trials.format import InternalMass, Trial, write_trial
from rotochute_sim.trials.synthetic import simulate_run, simulate_trial

#: no air: no drag, no aerodynamic damping; in free flight the model's only load is gravity
VACUUM = ("environment.air_density=0",)
#: the smoothing of the needed loads (Gaussian, truncated at 4 sigma, "nearest" ends) spoils this much of each end, s
EDGE_S = 4 * R.SMOOTH_LOAD_S + 0.01


def _interior(t: np.ndarray) -> np.ndarray:
    return (t > t[0] + EDGE_S) & (t < t[-1] - EDGE_S)


@pytest.fixture(scope="module")
def vacuum():
    return build_model(sets=list(VACUUM))


def test_needed_load_along_a_parabola_is_m_g(vacuum):
    """Free flight in vacuum from 3 m: needed force = m a = m g (down), no moment, and no residual against the model."""
    init = InitialCondition(altitude=3.0, vx=2.0, vy=-0.5, vz=3.0)
    trial = simulate_trial(vacuum, Commands.constant(0.0, math.pi), init=init, noise_m=0.0, duration=0.5)
    assert trial.truth["z_m"].min() > 2.5  # airborne throughout: no contact
    m = measure(trial, vacuum)
    (r,) = R.prepare([m], vacuum, [replay(vacuum, m, "none")])
    k = _interior(r.t)
    g = vacuum.params.get("environment.gravity")
    mass = vacuum.mass_properties(math.pi).mass
    # noise-free markers on an exact parabola: the rigid fit is exact to ~1e-12 m and Gaussian smoothing and
    # central differences keep a quadratic's second derivative; 1e-4 of the weight covers float round-off
    tol = 1e-4 * mass * g
    np.testing.assert_allclose(r.needed[k, :3], np.tile([0.0, 0.0, mass * g], (k.sum(), 1)), atol=tol)
    np.testing.assert_allclose(r.needed[k, 3:], 0.0, atol=tol * 0.1)
    np.testing.assert_allclose(r.residual[k, :3], 0.0, atol=tol)
    np.testing.assert_allclose(r.mass[k], mass, rtol=1e-12)


def _spin_trial(model, alpha: float, duration: float = 0.6, rate_hz: float = 500.0) -> Trial:
    """Markers of a body held 1 m up, upright, turning about its axis with yaw = alpha t^2 / 2 (rad)."""
    layout = MarkerLayout.default()
    t = np.arange(int(duration * rate_hz) + 1) / rate_hz
    n = len(t)
    psi = math.pi
    pos = np.tile([0.0, 0.0, -1.0], (n, 1))
    euler = np.column_stack([np.zeros(n), np.zeros(n), 0.5 * alpha * t**2])
    markers = marker_positions_world_batch(pos, T_IB(euler), model.cg_F(psi), np.zeros(n), layout)
    return Trial(
        name="spin",
        description="test: pure yaw spin",
        frame_rate_hz=rate_hz,
        layout=layout,
        internal_mass=InternalMass(float(model.params.get("vehicle.internal_mass_d_ref")), psi),
        frame=np.arange(n, dtype=np.int64),
        time=t,
        markers=markers,
        marker_names=tuple(layout.names),
        cmd_time=np.array([0.0]),
        rotor_cmd=np.array([0.0]),
        servo_cmd=np.array([psi]),
        truth=None,
        extra={},
        source="test",
        length_unit="mm",
    )


def test_pure_yaw_spin_needs_I_zz_r_dot(vacuum):
    """yaw = alpha t^2/2 about the body axis: needed moment (Eq. 5) = I r-dot + w x I w, M_z = I_zz alpha."""
    alpha = 20.0  # rad/s^2: 12 rad/s after 0.6 s
    m = measure(_spin_trial(vacuum, alpha), vacuum)
    (r,) = R.prepare([m], vacuum, [replay(vacuum, m, "none")])
    k = _interior(r.t)
    inertia = vacuum.mass_properties(math.pi).inertia
    rate = alpha * r.t[k]
    # w = (0, 0, r): I w-dot = alpha * I[:, 2]; w x I w = r^2 (-I_yz, I_xz, 0)
    want = np.column_stack(
        [
            inertia[0, 2] * alpha - inertia[1, 2] * rate**2,
            inertia[1, 2] * alpha + inertia[0, 2] * rate**2,
            np.full(k.sum(), inertia[2, 2] * alpha),
        ]
    )
    # exact kinematics (noise-free, quadratic yaw) and the model's own inertia: 1e-3 of I_zz alpha is float round-off
    # through the rigid fit, the Euler-angle unwrap and two differences
    np.testing.assert_allclose(r.needed[k, 3:], want, atol=1e-3 * inertia[2, 2] * alpha)
    np.testing.assert_allclose(r.needed[k, 5], inertia[2, 2] * alpha, rtol=1e-3)
    np.testing.assert_allclose(r.needed[k, :3], 0.0, atol=1e-6)  # the mass center does not move


@pytest.mark.parametrize("inertial", [0.0, 1.0])
def test_the_rotor_lag_along_a_measured_turn_is_the_models_own(inertial):
    """The residual path drives the tip-path-plane filters along the measured motion in the model's own lag form
    (vehicle.rotor_lag_inertial): on the model's own noise-free flight, rolled and turning fast, they follow the
    run's filter states within 0.1 mrad (measured 0.003 mrad: the state smoothing of the measured attitude), where
    the other form's filter parts from them by more than 100 mrad within the second (measured 175 mrad)."""
    m = build_model(sets=[*VACUUM, f"vehicle.rotor_lag_inertial={inertial}"])
    init = InitialCondition(altitude=50.0, roll=0.3, pitch=-0.2, r=4.0, rotor_speed=300.0)
    run, trial = simulate_run(m, Commands.constant(300.0, math.pi), init=init, noise_m=0.0, duration=1.0, radio=False)
    meas = measure(trial, m)
    (r,) = R.prepare([meas], m, [replay(m, meas, "none")])
    k = _interior(r.t)
    want = np.array([np.interp(r.t, run.t, run.x[:, i]) for i in (12, 13)]).T
    assert abs(run.x[-1, 5] - run.x[0, 5]) > 1.0  # it turns by more than a radian
    err = np.abs(r.x[k, 12:14] - want[k]).max()
    assert err < 1e-4, err
    other = build_model(sets=[*VACUUM, f"vehicle.rotor_lag_inertial={1.0 - inertial}"])
    (r2,) = R.prepare([meas], other, [replay(other, meas, "none")])
    assert np.abs(r2.x[k, 12:14] - want[k]).max() > 0.1


# ---- a trial made by the model, replayed through the model ---------------------------------------
HOP_RPM = 4000.0


@pytest.fixture(scope="module")
def model():
    return build_model()


@pytest.fixture(scope="module")
def own_trials(model):
    """Noise-free trials of the shipped model: two hops 7.4 s apart (it comes to rest between them) and a drop."""
    hops = Commands(
        np.array([0.0, 0.2, 0.6, 8.0, 8.4]),
        np.array([0.0, HOP_RPM * RPM, 0.0, HOP_RPM * RPM, 0.0]),
        np.full(5, math.pi),
    )
    two = simulate_trial(model, hops, noise_m=0.0, duration=9.5, name="two-hops")
    drop = simulate_trial(
        model,
        Commands.constant(0.0, math.pi),
        init=InitialCondition.parse("altitude=1.2,roll=4,pitch=-3"),
        noise_m=0.0,
        duration=1.0,
        name="drop",
    )
    return two, drop


@pytest.mark.parametrize("restart", RESTART_POLICIES)
def test_model_against_itself_gives_zero_error(model, own_trials, restart):
    """Same model both sides, noise-free markers: the replay's error is ~0 under every restart policy.

    Tolerances: with no restart the settled hop trial is the same run (only x, y, yaw set from the
    estimate, 1e-9 m off): < 0.01 mm. A start from a measured state (the drop; a landing) takes
    the state from a quadratic fit of 80-100 ms of flight, which misses the drag's jerk: < 1.5 mm,
    0.5 deg RMS. A hop restart settles the vehicle anew, dropping what is left of the rocking of the
    landing before it (~0.1 deg after 7 s), which the second hop turns into a few mm: < 3 mm RMS.
    """
    two, drop = own_trials
    r_two, r_drop = replay(model, two, restart), replay(model, drop, restart)
    for r in (r_two, r_drop):
        assert r.diverged is None and r.restart == restart
        assert r.valid.all()
    kinds = [s.kind for s in r_two.starts]
    assert kinds[0] == "trial"
    if restart == "none":
        assert len(kinds) == 1
        assert r_two.position_error["all"].rms < 0.01 and r_two.attitude_error["all"].rms < 0.01
    else:
        assert "hop" in kinds  # the second hop, after 7 s at rest
        assert ("landing" in kinds) == (restart == "landings")
        assert r_two.position_error["all"].rms < 3.0 and r_two.attitude_error["all"].rms < 0.5
    assert r_drop.position_error["all"].rms < 1.5 and r_drop.attitude_error["all"].rms < 0.5
    summary = error_summary([r_two, r_drop])
    assert summary["restart"] == restart and summary["rms_position_mm"] < 3.0


# ---- one before-error in three commands -----------------------------------------------------------
@pytest.fixture(scope="module")
def hidden_dir(tmp_path_factory):
    """A hop of a vehicle with an effect the model lacks (the demo's climb_inflow), 0.5 mm noise, written to disk."""
    real = build_model(effects=["climb_inflow:k=0.15"])
    c = Commands(np.array([0.0, 0.2, 1.2]), np.array([0.0, 3000 * RPM, 0.0]), np.full(3, math.pi))
    d = tmp_path_factory.mktemp("hidden") / "hop"
    write_trial(simulate_trial(real, c, noise_m=5e-4, seed=1, duration=2.5, name="hop"), d)
    return d


@pytest.fixture(scope="module")
def two_hops_dir(tmp_path_factory):
    """Two short hops 2.8 s apart (the internal mass at 180 then 0 deg) of a vehicle with the demo's hidden climb_inflow."""
    real = build_model(effects=["climb_inflow:k=0.15"])
    c = Commands(
        np.array([0.0, 0.2, 0.7, 2.5, 3.5, 4.0]),
        np.array([0.0, 3600 * RPM, 0.0, 0.0, 3600 * RPM, 0.0]),
        np.array([math.pi, math.pi, math.pi, 0.0, 0.0, 0.0]),
    )
    d = tmp_path_factory.mktemp("hidden2") / "two-hops"
    write_trial(simulate_trial(real, c, noise_m=5e-4, occlusion=0.02, seed=3, duration=5.5, name="two-hops"), d)
    return d


@pytest.mark.slow
@pytest.mark.parametrize("restart", RESTART_POLICIES)
def test_compare_diagnose_fit_report_the_same_before_error(hidden_dir, two_hops_dir, restart, capsys, monkeypatch):
    """Under the same --restart the three commands print the same before-error for the same trials, to the digit."""
    from rotochute_sim.analysis.discovery import candidates as C

    monkeypatch.setattr(C, "library", lambda *a, **k: [])  # the before-error comes before any candidate
    trials = [str(hidden_dir), str(two_hops_dir)]
    assert cli_main(["compare", *trials, "--restart", restart, "--json"]) == 0
    comp = json.loads(capsys.readouterr().out)
    assert cli_main(["diagnose", *trials, "--restart", restart, "--no-params", "--json"]) == 0
    diag = json.loads(capsys.readouterr().out)
    free = ["--free", "vehicle.cd_unpowered", "--max-iter", "1"]
    assert cli_main(["fit", *trials, "--restart", restart, *free, "--json"]) == 0
    fit = json.loads(capsys.readouterr().out)
    kinds = {k for tr in comp["trials"] for k in tr["restart_kinds"]}
    assert kinds == {"none": set(), "hops": {"hop"}, "landings": {"hop", "landing"}}[restart]
    before = (comp["overall"]["rms_position_mm"], comp["overall"]["rms_attitude_deg"])
    print(f"\nBEFORE restart={restart}: {before[0]:.6f} mm, {before[1]:.6f} deg")
    assert before[0] > 10.0  # the hidden effect shows
    for doc in (diag["before"], fit["before"]):
        assert (doc["rms_position_mm"], doc["rms_attitude_deg"]) == before
        assert doc["restart"] == restart
    assert comp["restart"] == diag["restart"] == fit["restart"] == restart


def test_no_restart_is_restart_none(hidden_dir, capsys):
    """compare --no-restart (the former option) is --restart none, and says so in its JSON and text."""
    assert cli_main(["compare", str(hidden_dir), "--no-restart", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["restart"] == "none" and doc["trials"][0]["restarts_s"] == []
    assert cli_main(["compare", str(hidden_dir)]) == 0
    assert "RMS (restart: hops)" in capsys.readouterr().out


# ---- phases ----------------------------------------------------------------------------------------
def test_debounce_keeps_a_still_vehicle_resting():
    """Noise pushing a still vehicle's rates over the rest threshold for a few frames does not make it 'contact'."""
    t = np.arange(200) * 0.002
    code = np.full(200, RESTING)
    code[[20, 21, 50, 51, 52, 90, 140, 141]] = CONTACT  # flickers of 2-6 ms
    code[100:104] = CONTACT
    assert (debounce(t, code) == RESTING).all()
    # without the ground debounce the 8 ms flicker would stay (longer than MIN_PHASE_S)
    assert (debounce(t, code, ground_s=0.0)[100:104] == CONTACT).all()


def test_debounce_keeps_rocking_contact_and_impacts():
    """A short quiet moment while rocking stays 'contact'; a landing's impact between flight and rest stays."""
    t = np.arange(300) * 0.002
    code = np.full(300, CONTACT)
    code[60:70] = RESTING  # 20 ms of apparent rest at a turning point of the rocking
    assert (debounce(t, code) == CONTACT).all()
    code = np.r_[np.full(100, POWERED), np.full(100, UNPOWERED), np.full(8, CONTACT), np.full(92, RESTING)]
    out = debounce(t, code)
    assert [PHASES[c] for c in out[[50, 150, 203, 250]]] == ["powered_flight", "unpowered_flight", "contact", "resting"]
    # a long stay at rest between two rocking spells is real rest
    code = np.full(300, CONTACT)
    code[100:200] = RESTING
    assert (debounce(t, code)[100:200] == RESTING).all()


def test_debounce_starts_a_record_at_rest_resting():
    """The estimate's first and last frames are extrapolated by the differentiation, so a vehicle at rest reads as
    moving there for a few frames: a short contact run at the record's edge beside rest takes the rest's label (a
    start there is settled), while a contact longer than GROUND_DEBOUNCE_S at the edge is a real one and stays."""
    from rotochute_sim.analysis.phases import GROUND_DEBOUNCE_S

    t = np.arange(200) * 0.002
    code = np.r_[np.full(11, CONTACT), np.full(179, RESTING), np.full(10, CONTACT)]  # 22 and 20 ms at the edges
    assert (debounce(t, code) == RESTING).all()
    n = int(GROUND_DEBOUNCE_S / 0.002) + 5  # a real contact at the start: longer than the debounce
    code = np.r_[np.full(n, CONTACT), np.full(200 - n, RESTING)]
    assert (debounce(t, code) == code).all()
    # a flight before the edge run: not two ground runs, nothing merged
    code = np.r_[np.full(100, UNPOWERED), np.full(100, CONTACT)]
    assert (debounce(t, code) == code).all()


def test_a_trial_replays_alike_in_memory_and_from_its_files(model, tmp_path):
    """A hop that starts at rest, in memory and read back from its files (markers rounded to 1e-6 m), starts settled
    both ways and replays alike: before the record's edge was debounced (phases.debounce), its first 22 ms read as
    contact in memory and 18 ms from the files, 58 % and 65 % of the rest window, so one started from the measured
    state (17.7 mm RMS) and the other settled (4.0 mm)."""
    from test_diagnose import hidden_trials

    from rotochute_sim.analysis.replay import replay_trials
    from rotochute_sim.trials.load import load_trial

    hop = hidden_trials(None)[1]
    back = load_trial(write_trial(hop, tmp_path / "hop"))
    runs = [replay_trials(model, [measure(t, model)], "landings")[0] for t in (hop, back)]
    assert [r.start.mode for r in runs] == ["settled", "settled"]
    a, b = (error_summary([r])["rms_position_mm"] for r in runs)
    assert b == pytest.approx(a, rel=0.02), (a, b)


def test_hop_parts_are_the_trials_own_runs(model):
    """A recording of three hops cut at its hops' starts: the rest before the first hop joins it, each part's
    replay under a policy that restarts at hops is the whole trial's replay there to the bit, and a trial with
    one hop stays whole."""
    from rotochute_sim.analysis.replay import hop_parts

    c = Commands(
        np.array([0.0, 0.5, 1.0, 3.5, 4.0, 6.5, 6.9]),
        np.array([0.0, 2800, 0.0, 3000, 0.0, 2600, 0.0]) * RPM,
        np.radians([180.0, 180.0, 180.0, 90.0, 90.0, 0.0, 0.0]),
    )
    m = measure(simulate_trial(model, c, noise_m=5e-4, occlusion=0.02, seed=3, duration=8.5, name="three"), model)
    parts = hop_parts(m)
    assert [p.name for p in parts] == ["three-part1", "three-part2", "three-part3"]
    assert parts[0].t[0] == m.t[0] and sum(len(p.t) for p in parts) == len(m.t)
    for p, on in zip(parts[1:], (3.5, 6.5)):  # each later part starts before its hop, at rest
        assert on - 0.5 < p.t[0] < on and not np.any(p.rotor_cmd[p.t < on - 0.05] > 0)
    assert math.isclose(parts[2].trial.internal_mass.psi_im, math.radians(90.0))  # the servo in force at its start
    for policy in ("hops", "landings"):
        whole = replay(model, m, policy)
        for p in parts:
            r = replay(model, p, policy)
            at = (whole.t >= p.t[0]) & (whole.t <= p.t[-1])
            assert r.name == p.name and len(r.t) == int(at.sum())
            for key, v in r.simulated.items():
                assert np.array_equal(v, whole.simulated[key][at], equal_nan=True), (policy, p.name, key)
    one = measure(simulate_trial(model, Commands(c.time_s[:3], c.rotor[:3], c.psi[:3]), duration=2.5), model)
    assert hop_parts(one) == [one]


def test_fig20s_hops_start_settled_and_one_started_rocking_is_said(model):
    """The Fig. 20 profile waits until the vehicle is at rest (profiles.fig20_settle_time): the model replaying its own
    noiseless sequence starts every hop settled and follows it; with the old 5 s wait hop 2 begins while the vehicle
    still rocks from hop 1's landing on its side, its run starts in contact, the replay loses it and says so."""
    from rotochute_sim.model.params import load_params
    from rotochute_sim.trials.profiles import fig20_commands

    def trial(settle: float) -> Trial:
        P = load_params(sets=[f"profiles.fig20_settle_time={settle}"])
        t, rot, psi = fig20_commands(P)
        k = int(np.searchsorted(t, t[4] + 1.0))  # hops 1 and 2, and hop 2's landing
        return simulate_trial(model, Commands(t[:k], rot[:k], psi[:k]), noise_m=0.0, duration=float(t[4] + 4.0))

    now = replay(model, trial(float(load_params().get("profiles.fig20_settle_time"))), "hops")
    assert [st.mode for st in now.starts if st.kind == "hop"] == ["settled", "settled"], now.summary()
    assert not now.unsettled_hops and "still moves" not in now.summary()
    # mm: the model against itself from settled starts, hop 2's landing its own sensitivity (5.6 mm on 2026-12-25;
    # started rocking 163.5 mm)
    assert now.position_error["all"].rms < 15.0, now.summary()
    old = replay(model, trial(5.0), "hops")
    assert len(old.unsettled_hops) == 1 and "start while the vehicle still moves on the ground" in old.summary()
    assert old.to_json()["hops_started_moving_s"] == [round(old.unsettled_hops[0], 4)]
    # diagnose's verdict says it of the trial, in the same words (what such a run misses is no missing physics)
    from rotochute_sim.analysis.discovery.explain import Explanation
    from rotochute_sim.analysis.discovery.verdict import finding

    exp = Explanation([], {"rms_position_mm": 10.0, "rms_attitude_deg": 1.0}, {}, None, [], [], "", [], [], {})
    text = finding(exp, None, trial_notes=[f"trial {old.name}: {old.unsettled_text()}"])
    assert f"Trial {old.name}: the hop(s) at {old.unsettled_hops[0]:.2f} s start while the vehicle" in text, text
    assert now.unsettled_text() == "" and "still moves" not in finding(exp, None)
    assert old.position_error["all"].rms > 10 * now.position_error["all"].rms, (old.summary(), now.summary())
