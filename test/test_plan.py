"""rotochute plan: the menu, its feasibility, the discrimination score and the D-optimal interval shrink; in the
mismatch world (slow): the planned flight halves a joint interval, and breaks (or not) a tie diagnose reports."""

from __future__ import annotations

import functools
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from shared_runs import RUN_OPEN

from rotochute_sim.analysis.plan.design import interval_shrink
from rotochute_sim.analysis.plan.discriminate import separation
from rotochute_sim.analysis.plan.menu import Room, build_menu
from rotochute_sim.analysis.plan.planner import Limits
from rotochute_sim.analysis.plan.predict import Prediction, predict
from rotochute_sim.model.params import RPM
from rotochute_sim.model.vehicle import build_model
from rotochute_sim.trials.commands import read_commands


@pytest.fixture(scope="module")
def model():
    return build_model()


def test_menu_has_every_kind_and_at_least_200_flights(model):
    menu = build_menu(model.params)
    kinds = {f.kind for f in menu}
    assert kinds == {"hop", "two_step", "drop"}
    assert len(menu) >= 200
    # every internal-mass angle is one the servo can be sent (the radio takes (-pi, pi])
    assert all(-math.pi <= f.settings["psi_im"] <= math.pi for f in menu)
    assert len({f.describe() for f in menu}) == len(menu)  # no flight twice


def test_written_commands_read_back_as_the_flight(tmp_path, model):
    f = next(f for f in build_menu(model.params) if f.kind == "two_step")
    back = read_commands(f.write_commands(tmp_path / "commands.csv"))
    np.testing.assert_allclose(back.time_s, f.commands.time_s, atol=1e-3)
    np.testing.assert_allclose(back.rotor, f.commands.rotor, atol=0.1 * RPM)
    np.testing.assert_allclose(np.cos(back.psi - f.commands.psi), 1.0, atol=1e-9)


def test_a_high_hop_does_not_fit_a_low_room(model):
    hop = next(
        f for f in build_menu(model.params, ("hop",)) if f.settings["rpm"] == 4000 * RPM and f.settings["pulse_s"] > 1.2
    )
    p = predict(model, hop)
    assert p.apex_m > 2.0  # the paper's 4000 rpm hop reaches about 3 m (H4)
    lim = Limits.from_params(model.params, "6x6x2")
    why = p.feasible(lim.room, lim.ceiling_margin, lim.wall_margin, lim.charge_mAh, lim.tilt_deg)
    assert "ceiling" in why
    lim = Limits.from_params(model.params, "20x20x10")
    assert p.feasible(lim.room, lim.ceiling_margin, lim.wall_margin, lim.charge_mAh, lim.tilt_deg) == ""


def test_room_option_is_checked(model):
    assert Room.from_params(model.params, "5x4x3") == Room(5.0, 4.0, 3.0)
    with pytest.raises(Exception, match="LENGTHxWIDTHxHEIGHT"):
        Room.from_params(model.params, "5x4")


def _pred(markers: np.ndarray) -> Prediction:
    n = len(markers)
    return Prediction(np.arange(n) * 0.01, markers, None, 0.0, 0.0, 0.0, 0.0)


def test_discrimination_score_is_the_closed_form():
    """A constant offset d on every marker for N samples, no chaos: D = N d^2 / (2 sigma^2)."""
    n, d, sigma = 200, 2e-3, 5e-4
    a = np.zeros((n, 6, 3))
    b = a.copy()
    b[..., 0] += d
    s = separation(_pred(a), _pred(b), np.zeros(n), sigma)
    assert s.score == pytest.approx(n * d**2 / (2 * sigma**2), rel=1e-12)
    assert s.separation_mm == pytest.approx(2.0)
    # the same offset under a chaos floor of 10 mm counts for (almost) nothing, and is not visible
    s2 = separation(_pred(a), _pred(b), np.full(n, 1e-2), sigma)
    assert s2.score == pytest.approx(n * d**2 / (2 * (sigma**2 + 1e-4)), rel=1e-12)
    assert s2.separation_mm == 0.0
    # identical predictions: nothing to tell apart
    assert separation(_pred(a), _pred(a), np.zeros(n), sigma).score == 0.0


def test_rotor_speed_evidence_is_its_closed_form_beside_the_markers():
    """Predictions apart only in rotor speed, by dw for N samples against a floor sigma_r: D = N dw^2 / (2 sigma_r^2),
    none when the rotor speed is not judged; refitting a value that moves exactly that absorbs it."""
    from rotochute_sim.analysis.plan.discriminate import observed, upper_bound

    n, sigma, sigma_r, dw = 120, 5e-4, 12 * RPM, 30 * RPM
    a = _pred(np.zeros((n, 6, 3)))
    b = _pred(np.zeros((n, 6, 3)))
    a.rotor, b.rotor = np.full(n, 300.0), np.full(n, 300.0 + dw)
    floor_r = np.full(n, sigma_r)
    s = separation(a, b, np.zeros(n), sigma, rotor_floor=floor_r)
    assert s.score == pytest.approx(n * dw**2 / (2 * sigma_r**2), rel=1e-12)
    assert s.rotor_rpm == pytest.approx(30.0) and s.separation_mm == 0.0
    assert separation(a, b, np.zeros(n), sigma).score == 0.0  # markers alone: nothing
    assert upper_bound(a, b, np.zeros(n), sigma, floor_r) == pytest.approx(s.score, rel=1e-12)
    J = (observed(a, True) - observed(b, True))[..., None]  # a's change for a unit of its value: the rotor offset
    free = separation(a, b, np.zeros(n), sigma, refit=((J, np.zeros((1, 1))),) * 2, rotor_floor=floor_r)
    assert free.score == pytest.approx(0.0, abs=1e-9)


def test_a_plan_counts_the_rotor_speed_where_diagnose_judges_it(model, monkeypatch):
    """plan judges the rotor speed as diagnose does: on by default where the trial measures it, not where the trial
    says it is absent, nor with ROTOCHUTE_JUDGE_ROTOR_SPEED=0."""
    import copy

    from rotochute_sim.analysis.plan.competitors import judges_rotor_speed
    from rotochute_sim.model.simulator import Commands
    from rotochute_sim.trials.synthetic import simulate_trial

    monkeypatch.delenv("ROTOCHUTE_JUDGE_ROTOR_SPEED", raising=False)
    tr = simulate_trial(model, Commands.pulse(2600 * RPM, 0.3, start=0.1), seed=2, duration=0.6)
    without = copy.copy(tr)
    without.extra = {**tr.extra, "channels_absent": ["rotor_speed"]}
    assert judges_rotor_speed([tr], model)
    assert judges_rotor_speed([without, tr], model)  # one trial that measures it is enough
    assert not judges_rotor_speed([without], model)
    monkeypatch.setenv("ROTOCHUTE_JUDGE_ROTOR_SPEED", "0")
    assert not judges_rotor_speed([tr], model)


def test_rotor_speed_information_is_the_first_order_motors_closed_form(model):
    """The Fisher information a hop's rotor speed holds on motor_tau_up is sum (dOmega/dtau)^2 / sigma_r^2, dOmega/dtau
    from the first-order motor's exponentials over the commands as the radio delivers them (not from the kernel)."""
    from rotochute_sim.analysis.plan.design import fisher
    from rotochute_sim.trials.commands import through_radio

    hop = next(
        f
        for f in build_menu(model.params, ("hop",))
        if f.settings["rpm"] == 2800 * RPM and f.settings["pulse_s"] == pytest.approx(0.9) and f.settings["psi_im"] == 0
    )
    lim = Limits.from_params(model.params)
    keys, sigma_r = ["rotor.motor_tau_up"], 12 * RPM
    args = (model, hop, keys, lim.noise, lim.chaos_roll, lim.record_dt)
    F_rotor = fisher(*args, rotor_noise=sigma_r) - fisher(*args)
    t = predict(model, hop, record_dt=lim.record_dt).t
    acted = through_radio(hop.commands, hop.duration + 0.1)
    tau_down = float(model.params.get("rotor.motor_tau_down"))

    def omega(tau_up: float) -> np.ndarray:  # piecewise-constant targets, exponential approach within each
        out, w, t0 = np.zeros(len(t)), 0.0, 0.0
        edges = [*acted.time_s[1:], np.inf]
        for target, t1 in zip(acted.rotor, edges):
            tau = tau_up if target >= w else tau_down
            sel = (t >= t0) & (t < t1)
            out[sel] = target + (w - target) * np.exp(-(t[sel] - t0) / tau)
            if np.isfinite(t1):
                w = target + (w - target) * np.exp(-(t1 - t0) / tau)
            t0 = t1
        return out

    tau, h = float(model.params.get("rotor.motor_tau_up")), 0.05 * float(model.params.get("rotor.motor_tau_up"))
    d = (omega(tau + h) - omega(tau - h)) / (2 * h)
    expect = float(np.sum(d**2)) / sigma_r**2
    assert expect > 0
    # RK4 at 0.25 ms on an exponential of tau >= 79 ms: a relative error far below 1e-6 (7e-10 measured)
    assert F_rotor[0, 0] == pytest.approx(expect, rel=1e-6)


def test_an_effects_parameter_is_set_read_and_stepped_like_a_model_parameter(model):
    """--identify's effect.param: with_values adds the effect at that value (keeping the others it has), value_of
    reads it back (0, the library's default, where the model lacks it), step_of takes a share of its typical size
    at zero and of half a parameter's range; a parameter the effect lacks is named with those it has."""
    from rotochute_sim.analysis.plan.design import effect_key, step_of, value_of, with_values
    from rotochute_sim.errors import UserError

    assert effect_key(model, "contact.k1n") is None and effect_key(model, "vehicle.cg_F[1]") is None
    assert effect_key(model, "hardening_cushion.k3") == ("hardening_cushion", "k3")
    assert value_of(model, "hardening_cushion.k3") == 0.0
    m = with_values(model, {"hardening_cushion.k3": 7.0e5, "contact.k1n": 111.0})
    (eff,) = [e for e in m.effects if e.name == "hardening_cushion"]
    assert eff.p["k3"] == 7.0e5 and value_of(m, "hardening_cushion.k3") == 7.0e5
    assert value_of(m, "contact.k1n") == pytest.approx(111.0)
    two = with_values(with_values(model, {"room_draft.wind_x": 0.3}), {"room_draft.wind_y": -0.2})
    (draft,) = [e for e in two.effects if e.name == "room_draft"]
    assert draft.p == {"wind_x": 0.3, "wind_y": -0.2}  # the first value kept beside the second
    assert not [e for e in model.effects if e.name == "hardening_cushion"]  # the model itself untouched
    assert step_of(model, "hardening_cushion.k3", 0.0, 0.05) == pytest.approx(0.05 * 1.2e6)  # its typical k3
    assert step_of(m, "hardening_cushion.k3", 7.0e5, 0.05) == pytest.approx(0.05 * 7.0e5)
    assert step_of(model, "vehicle.cg_F[1]", 0.0, 0.05) == pytest.approx(0.05 * 0.01)  # Table 1 +-1 cm
    with pytest.raises(UserError, match="hardening_cushion.*no parameter 'k4'.*k3"):
        effect_key(model, "hardening_cushion.k4")


def test_parameters_are_ranked_by_the_information_they_reach_even_where_nothing_flown_identifies_one(
    model, monkeypatch
):
    """D-optimal with an effect's parameter the flown trials say nothing of (F0 singular: every shrink would be 0):
    the flight that informs it ranks first by 1/2 log det(F0 + F), one that leaves it unknown last; a constant's
    plausible range (params/) enters as a prior, so its shrink is finite."""
    from rotochute_sim.analysis.plan import planner
    from rotochute_sim.analysis.plan.planner import plan_parameters, prior_information

    keys = ["contact.k1n", "hardening_cushion.k3"]
    prior = prior_information(model, keys)
    lo, hi = model.params.entry("contact.k1n").range
    assert prior[0, 0] == pytest.approx(4.0 / (hi - lo) ** 2) and prior[1, 1] == 0.0  # the effect has no range
    F_known = np.diag([1e2, 0.0])  # more of what is known: k3 stays unidentified
    F_new = np.diag([0.0, 1e-12])  # the first information on k3
    F_more = np.diag([0.0, 4e-12])
    menu = build_menu(model.params, ("drop",))[:3]
    monkeypatch.setattr(planner, "information", lambda *a, **k: [F_known, F_new, F_more])
    res = plan_parameters(keys, model, np.diag([1e2, 0.0]), menu, Limits.from_params(model.params), 3, 1, False)
    assert [s.flight for s in res.ranked] == [menu[2], menu[1], menu[0]]
    assert res.ranked[0].score - res.ranked[1].score == pytest.approx(0.5 * math.log(4.0))
    assert res.ranked[-1].score == -math.inf
    # with k1n alone its range is a prior: a regular F0, and the shrink is the determinant ratio
    monkeypatch.setattr(planner, "information", lambda *a, **k: [np.array([[3.0 * prior[0, 0]]])])
    one = plan_parameters(keys[:1], model, np.zeros((1, 1)), menu[:1], Limits.from_params(model.params), 1, 1, False)
    assert one.ranked[0].shrink == pytest.approx(0.5)  # sqrt(prior / (prior + 3 prior))


def test_interval_shrink_is_the_determinant_ratio():
    F0 = np.diag([4.0, 1.0])
    assert interval_shrink(F0, 3.0 * F0) == pytest.approx(0.25)  # sqrt(det F0 / det 4F0) = 1/4 in 2-D
    assert interval_shrink(F0, np.zeros((2, 2))) == pytest.approx(1.0)
    # information along the poorly known direction only: the volume shrinks by sqrt(1/(1+3))
    assert interval_shrink(F0, np.diag([0.0, 3.0])) == pytest.approx(0.5)


def test_plan_cli_refuses_bad_input(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "rotochute_sim.cli", "plan", str(tmp_path / "none"), "--between", "climb_inflow", "x"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2
    assert "error" in r.stderr and len(r.stderr.strip().splitlines()) <= 3
    r = subprocess.run(
        [sys.executable, "-m", "rotochute_sim.cli", "plan", "T", "--budget", "0"], capture_output=True, text=True
    )
    assert r.returncode == 2 and "--budget" in r.stderr


def test_json_document_shape(model, tmp_path):
    """plan --json lists trials best first with commands, score, why and predicted separation."""
    from rotochute_sim.analysis.plan.planner import plan_discrimination

    menu = [f for f in build_menu(model.params, ("hop",)) if f.settings["pulse_s"] == 0.5 and f.settings["psi_im"] == 0]
    a = build_model(sets=["rotor.thrust_lin=0.40e-3"])
    b = build_model(sets=["rotor.motor_tau_up=0.36"])
    lim = Limits.from_params(model.params)
    res = plan_discrimination(["thrust", "motor"], [a, b], model, menu, lim, budget=3, workers=1, progress=False)
    doc = json.loads(json.dumps(res.to_dict()))
    assert doc["between"] == ["thrust", "motor"] and "identify" not in doc
    scores = [t["score"] for t in doc["trials"]]
    assert scores == sorted(scores, reverse=True) and len(scores) == 3
    for t in doc["trials"]:
        assert {"commands", "duration_s", "score", "why", "predicted_separation_mm"} <= set(t)
        assert t["commands"][0]["time_s"] == 0.0
        assert t["duration_s"] > t["commands"][-1]["time_s"]  # recorded past the last command (the landing)
    assert "mm" in doc["trials"][0]["why"]
    assert all(t["predicted_rotor_separation_rpm"] is None for t in doc["trials"])  # the markers alone
    # the rotor speed recorded too: the motor's lag parts the rotor speeds, more evidence for every flight
    rot = plan_discrimination(
        ["thrust", "motor"],
        [a, b],
        model,
        menu,
        Limits.from_params(model.params, rotor=True),
        budget=3,
        workers=1,
        progress=False,
    )
    by = {t.flight.describe(): t.score for t in res.ranked}
    assert all(t.score > by[t.flight.describe()] for t in rot.ranked if t.flight.describe() in by)
    best = rot.to_dict()["trials"][0]
    assert best["predicted_rotor_separation_rpm"] > 0 and "rpm above their floor" in best["why"]
    # two explanations of the airframe alone: their rotors spin alike, and the text says so (not "by up to 0 rpm")
    drag = build_model(sets=["vehicle.cd_powered=1.3"])
    same = plan_discrimination(
        ["thrust", "drag"], [a, drag], model, menu[:1], Limits.from_params(model.params, rotor=True), 1, 1, False
    ).to_dict()["trials"][0]
    assert same["predicted_rotor_separation_rpm"] == 0 and "rotor speeds stay within their floor" in same["why"]
    # the figure of the best flight: altitude, ground track, separation and, judged, the rotor speeds
    assert [len(r.plot().axes) for r in (res, rot)] == [3, 4]
    frame = rot.to_dataframe()
    assert list(frame["score"]) == [t["score"] for t in rot.to_dict()["trials"]] and frame["rpm"].notna().all()


def _joint_interval(res) -> float:
    """sqrt(det C) of a fit's covariance: the volume of its joint confidence region, up to a constant."""
    c = np.asarray(res.covariance["matrix"], dtype=float)
    return float(np.sqrt(np.linalg.det(c)))


#: the planner's tests on the world judge the pose alone: with the rotor speed (judged by default since 2026-12-24)
#: the recorded hop alone pins the motor's spin-up, the joint interval 7.3e-9 before the planned flight and 7.5e-9
#: after, and the tie of the two vertical hops is told apart without a flight: no question left for a plan (the
#: planner counts the rotor speed where it is judged: test_rotor_speed_information_is_the_first_order_motors_...)
POSE_ONLY = ("ROTOCHUTE_JUDGE_ROTOR_SPEED", "0")


@pytest.mark.slow
def test_planned_flight_shrinks_the_joint_interval_more_than_random_ones(monkeypatch):
    """Thrust and motor spin-up trade on one hop; the planned flight, flown in the mismatch world, pins them down.

    The world (rotochute_sim.worlds) is not the model: its thrust law, motor, cushion and contact
    differ, so the fit's intervals come from real misfit as well as from noise. Judged on the pose
    alone (POSE_ONLY), the question the rotor speed would settle without a flight. Measured 2026-12-25 (fit on
    discovery.optimize's least squares): the planned flight's joint interval 0.77 of the one hop's, the ten random
    flights' 0.38 to 7.4 (median 2.5: a flight the model misses widens the interval by its misfit); with fit's own
    loop before (free, then bounded; scipy's 3 % differences) 0.497, which the test's bar of 0.5 then asked.
    """
    monkeypatch.setenv(*POSE_ONLY)
    from rotochute_sim.analysis.fit import fit
    from rotochute_sim.analysis.plan.menu import flight_of_trial
    from rotochute_sim.analysis.plan.planner import information, plan_parameters
    from rotochute_sim.worlds.mismatch import MismatchWorld
    from rotochute_sim.worlds.mismatch import simulate_trial as world_trial

    world = MismatchWorld(seed=3)
    flown = [world_trial([(0.0, 0, 180), (0.3, 2800, 180), (1.3, 0, 180)], world=world, seed=1, duration=3.0)]
    model = build_model()
    keys = ["rotor.thrust_lin", "rotor.motor_tau_up"]
    before = _joint_interval(fit(flown, model, free=keys, quiet=True))
    menu = [f for f in build_menu(model.params, ("hop", "two_step")) if f.settings["psi_im"] == pytest.approx(math.pi)]
    lim = Limits.from_params(model.params)
    F0 = sum(information(model, keys, [flight_of_trial(t) for t in flown], lim, workers=1))
    res = plan_parameters(keys, model, F0, menu, lim, budget=len(menu), progress=False)

    def after(flight, seed):
        tr = world_trial(flight.commands, init=flight.init, world=world, seed=seed, duration=flight.duration)
        return _joint_interval(fit([*flown, tr], model, free=keys, quiet=True))

    planned = after(res.ranked[0].flight, 11)
    rng = np.random.default_rng(7)
    feasible = [s.flight for s in res.ranked]
    randoms = [after(feasible[i], 20 + j) for j, i in enumerate(rng.choice(len(feasible), 10, replace=False))]
    assert planned < before, (planned, before)
    assert planned < np.median(randoms), (planned, sorted(randoms))


# ---- the tie made on purpose -----------------------------------------------------------------------
HIDDEN = "climb_inflow"
WORLD_EFFECTS = {HIDDEN: {"k": 0.15}}
CACHE = Path(tempfile.gettempdir()) / "rotochute-test-plan"


@functools.cache
def tie_trials() -> tuple[Path, ...]:
    """Two vertical hops of the mismatch world with a hidden climb inflow (k = 0.15 s/m), cached on disk."""
    from rotochute_sim.worlds.trialsets import VERTICAL_HOPS, standard_trials

    return tuple(standard_trials("mismatch:climb_inflow:k=0.15", CACHE / "tie", specs=VERTICAL_HOPS, seed=2))


def _pairs(d) -> set[frozenset]:
    return {frozenset(p) for p in d.explanation.confounded}


@pytest.mark.slow
@pytest.mark.skipif(
    not RUN_OPEN, reason="three whole searches and a plan (160 s): make test-open runs it (the suite's 15 minutes)"
)
def test_planned_flight_breaks_a_tie_diagnose_reports(monkeypatch):
    """diagnose -> a confounded pair (with the hidden effect if one has it) -> plan --between the pair -> fly the
    winner in the same world -> diagnose the enlarged set: the hidden effect is chosen and the pair no longer
    confounded. The pose alone judged (POSE_ONLY): with the rotor speed these two hops name the climb inflow and
    leave no tie (2026-12-24); on the pose alone the tie the planner breaks is rotor.thrust_lin's and the battery
    sag's, the climb inflow already named beside it."""
    monkeypatch.setenv(*POSE_ONLY)
    from rotochute_sim.analysis import diagnose as D
    from rotochute_sim.trials.commands import read_commands
    from rotochute_sim.trials.load import load_trial
    from rotochute_sim.worlds.mismatch import MismatchWorld
    from rotochute_sim.worlds.mismatch import simulate_trial as world_trial

    paths = tie_trials()
    trials = [load_trial(p) for p in paths]
    model = build_model()
    d0 = D.diagnose(trials, model, quiet=True)
    ties = sorted(d0.explanation.confounded, key=lambda p: HIDDEN not in p)  # the hidden effect's first
    assert ties, D.format_text(d0)  # the tie is there to break
    pair = ties[0]

    out = CACHE / "tie-plan"
    r = subprocess.run(
        [sys.executable, "-m", "rotochute_sim.cli", "plan", *map(str, paths), "--between", *pair]
        + ["--budget", "1", "--json", "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    best = json.loads(r.stdout)["trials"][0]
    init = best["init"]
    if init is not None:
        init = {
            "altitude": init["altitude_m"],
            "roll": math.radians(init["roll_deg"]),
            "pitch": math.radians(init["pitch_deg"]),
        }
    cmds = read_commands(out / "commands.csv")
    world = MismatchWorld(effects=WORLD_EFFECTS, seed=2)
    new = world_trial(cmds, init=init, world=world, seed=7, duration=best["duration_s"], name="planned")

    d1 = D.diagnose([*trials, new], model, quiet=True)
    names = [s.candidate.name for s in d1.explanation.steps]
    print(
        f"tie: {pair}; planned: {best['settings']} ({best['why']}); after: {names}, confounded {d1.explanation.confounded}"
    )
    assert HIDDEN in names, D.format_text(d1)
    assert frozenset(pair) not in _pairs(d1), D.format_text(d1)


def test_refit_removes_what_an_explanations_own_values_absorb():
    """A difference along the sensitivity J is absorbed by refitting unless the flown trials pin the value (F0)."""
    rng = np.random.default_rng(4)
    n, sigma = 150, 5e-4
    a = rng.normal(0.0, 1e-3, (n, 6, 3))
    b = a.copy()
    b[..., 2] += 2e-3 * np.linspace(0.0, 1.0, n)[:, None]  # b climbs away from a
    from rotochute_sim.analysis.plan.discriminate import upper_bound, weighted

    J = (weighted(a) - weighted(b))[..., None]  # a's change for a unit of its value: exactly the difference
    free, pinned = np.zeros((1, 1)), np.full((1, 1), 1e30)
    zero = np.zeros(n)
    raw = separation(_pred(a), _pred(b), zero, sigma).score
    assert separation(_pred(a), _pred(b), zero, sigma, refit=((J, free), (J, free))).score == pytest.approx(
        0.0, abs=1e-9
    )
    held = separation(_pred(a), _pred(b), zero, sigma, refit=((J, pinned), (J, pinned)))
    assert held.score == pytest.approx(raw, rel=1e-9)  # a uniform offset: RMS and mean over markers agree
    # with the flown trials' information equal to the new flight's, refitting goes half way: a quarter is left
    F = (J[..., 0] ** 2).sum() / sigma**2 * np.eye(1)
    half = separation(_pred(a), _pred(b), zero, sigma, refit=((J, F), (J, F)))
    assert half.score == pytest.approx(0.25 * raw, rel=1e-9)
    # the bound holds whatever is added to the floor or refitted
    assert upper_bound(_pred(a), _pred(b), zero, sigma) >= max(raw, held.score, half.score) * (1 - 1e-12)


def test_misfit_of_a_regime_not_flown_grows_with_the_bands_away():
    from rotochute_sim.analysis.plan.competitors import Misfit

    band = 400 * RPM
    m = Misfit({(8, 2): 0.06, (9, 2): 0.05, (0, 3): 0.15}, band)  # 2800-3200 rpm flown in powered flight
    rotor = np.array([2900, 3300, 3700, 1900, 0.0, 2900]) * RPM  # bands [2800, 3200), [3200, 3600), ...
    phase = np.array([2, 2, 2, 2, 3, 1])
    np.testing.assert_allclose(m.at(rotor, phase), [0.06, 0.05, 2 * 0.15, 4 * 0.15, 0.15, 0.15])


def test_a_model_restarted_from_its_own_prediction_flies_the_same(model):
    """The landing restarts copy the state just before touchdown: the model restarted from itself is itself."""
    from rotochute_sim.analysis.plan.predict import landing_restarts, marker_separation, predict_restarted

    hop = next(
        f
        for f in build_menu(model.params, ("hop",))
        if f.settings["rpm"] == 2800 * RPM and f.settings["pulse_s"] > 0.85
    )
    pa = predict(model, hop)
    starts = landing_restarts(model, pa)
    assert len(starts) >= 1  # a 1 m hop lands once at least
    k = starts[0]
    assert pa.trajectory.altitude[k] > model.resting_altitude(hop.settings["psi_im"])  # still in the air
    again = predict_restarted(model, hop, pa, starts)
    assert len(again.t) == len(pa.t)
    np.testing.assert_allclose(again.t, pa.t, atol=1e-9)
    # the same run (m) through the first landing; a restart after a bounce drops the contact springs' relaxing
    # states, as the replay's landing restart does (they are not measured), so only up to the next one
    end = starts[1] + 1 if len(starts) > 1 else len(pa.t)
    assert marker_separation(pa, again)[:end].max() < 1e-9
