"""diagnose on data with a hidden effect: simulated trials (a drop test and two hops of ~0.8 and ~1 m apex, the
rotor speed found from the model by bisection, so a recalibration does not change the hops) with the effect on
at a realistic magnitude (``typical`` of each library effect), 0.5 mm marker noise, 2 % occlusions and a
small unrelated parameter error (C_D unpowered 0.60 -> 0.63 in the data); the model diagnosing them lacks
the effect. Trials are cached per process (lru_cache), so test_fit.py reuses them and their diagnosis.
Run both files in one pytest process."""

import functools
import json

import numpy as np
import pytest
from shared_runs import once_per_run

import rotochute_sim.effects.library as lib
from rotochute_sim.analysis import diagnose as D
from rotochute_sim.cli.simulate import simulate_trial
from rotochute_sim.effects import Effect
from rotochute_sim.model.simulator import Commands
from rotochute_sim.model.vehicle import InitialCondition, build_model

RPM = np.pi / 30
UNRELATED = ("vehicle.cd_unpowered=0.63",)
EFFECTS = {c.name: c for c in lib.LIBRARY}


class AltitudeRoll(Effect):
    """Test-only, not in the library: a roll moment growing with altitude (nothing in the library makes it)."""

    name = "altitude_roll"
    params = {"k": 0.0}

    def loads(self, s):
        return np.zeros(3), np.array([self.p["k"] * max(-s.pos_I[2] - 0.2, 0.0), 0.0, 0.0])


#: the hops: (pulse width s, internal mass rad, apex m); the rotor speed is chosen from the model (hop_rpm)
HOPS = ((1.0, np.pi, 0.8), (0.9, np.pi / 2, 1.0))
PULSE_AT = 0.1  # s: rotor on
HOP_S = 2.5  # s: each hop trial's length (lands at ~4 m/s and comes to rest)


@functools.cache
def hop_speed(width: float, psi: float, apex: float) -> float:
    """Rotor command (rad/s) whose pulse of ``width`` s lifts the shipped model to ``apex`` m (bisection on the
    simulated apex; the thrust and motor calibration may change, the hops should not)."""
    from rotochute_sim.model import dynamics as dyn
    from rotochute_sim.model.simulator import Simulator

    m = build_model()
    w_g = m.mass_properties(psi).mass * 9.81
    lo = hi = None

    # bracket: thrust out of ground effect 1.2 .. 2.4 x weight
    def ratio_speed(r):
        a, b = 50.0, 2000.0
        for _ in range(40):
            c = 0.5 * (a + b)
            a, b = (c, b) if dyn.rotor_thrust(m.prm, c, 10.0)[0] < r * w_g else (a, c)
        return 0.5 * (a + b)

    lo, hi = ratio_speed(1.2), ratio_speed(2.4)

    def cmd(w):
        return Commands(np.array([0.0, PULSE_AT, PULSE_AT + width]), np.array([0.0, w, 0.0]), np.array([psi] * 3))

    for _ in range(12):
        mid = 0.5 * (lo + hi)
        sim = Simulator(m)
        sim.reset_on_ground(psi_im=psi, settle=True)
        tr = sim.run(cmd(mid), PULSE_AT + width + 0.8, record_dt=0.01)
        z0 = -tr.pos_I[0, 2]
        lo, hi = (mid, hi) if np.max(-tr.pos_I[:, 2]) - z0 < apex else (lo, mid)
    return 0.5 * (lo + hi)


@functools.cache
def hidden_trials(effect: str | None, k: float = 0.0) -> tuple:
    """A drop from 1.2 m and two hops (~0.8 m apex, psi 180 deg; ~1 m, psi 90 deg) with one hidden effect."""
    if effect is None:
        effs = []
    elif effect == "altitude_roll":
        effs = [AltitudeRoll(k=k)]
    else:
        cls = EFFECTS[effect]
        effs = [cls(**cls.typical)]
    m = build_model(sets=list(UNRELATED), effects=effs)
    kw = dict(noise_m=5e-4, occlusion=0.02)
    drop = simulate_trial(
        m,
        Commands(np.array([0.0]), np.array([0.0]), np.array([np.pi])),
        init=InitialCondition(altitude=1.2, roll=0.05, pitch=-0.04, vx=0.1),
        seed=1,
        duration=1.0,
        name="drop",
        **kw,
    )
    hops = []
    for n, (width, psi, apex) in enumerate(HOPS):
        w = hop_speed(width, psi, apex)
        c = Commands(np.array([0.0, PULSE_AT, PULSE_AT + width]), np.array([0.0, w, 0.0]), np.array([psi] * 3))
        hops.append(simulate_trial(m, c, seed=2 + n, duration=HOP_S, name=f"hop{'AB'[n]}", **kw))
    return (drop, *hops)


@functools.cache
def diagnosed(effect: str | None, k: float = 0.0) -> D.Diagnosis:
    """diagnose of the hidden-effect trials with the shipped model (effect hidden), once per test run (test_fit asks
    for the same searches, maybe on the other xdist worker)."""
    return once_per_run(
        f"diagnosed {effect} {k!r}", lambda: D.diagnose(hidden_trials(effect, k), build_model(), quiet=True)
    )


#: measured 2026-12-15 with the stepwise explanation (issue 10 stays open on it)
CONFOUNDED_NOW: dict[str, str] = {}


@pytest.mark.slow
@pytest.mark.parametrize(
    "effect",
    [
        pytest.param(n, marks=pytest.mark.xfail(strict=True, reason=CONFOUNDED_NOW[n])) if n in CONFOUNDED_NOW else n
        for n in sorted(EFFECTS)
    ],
)
def test_hidden_library_effect_ranks_first(effect):
    d = diagnosed(effect)
    top = d.candidates[0]
    assert top.name == effect, D.format_text(d)
    assert d.best == effect, D.format_text(d)
    cls = EFFECTS[effect]
    for k, v in cls.typical.items():  # the regression on the residual loads is a start for fit, which tightens it
        assert 0.5 * abs(v) < abs(top.params[k]) < 2.0 * abs(v) and top.params[k] * v > 0, (k, top.params[k], v)
    assert effect in d.verdict
    from rotochute_sim.effects import load_effect

    load_effect(top.name)  # every printed name is accepted by fit --effect


@pytest.mark.slow
def test_no_hidden_effect_is_not_blamed_on_an_effect():
    d = diagnosed(None)
    assert d.best is None or "." in d.best, D.format_text(d)
    top_effects = [c for c in d.candidates if c.kind == "effect"]
    assert all(c.error_drop < D.MIN_DROP for c in top_effects), D.format_text(d)


@pytest.mark.slow
def test_unknown_effect_is_not_explained_but_located():
    """A roll moment growing with altitude, which no candidate has: nothing is blamed, and the residual's signature
    puts it on M_x in flight (one search for both claims: two tests would each run it on their own xdist worker)."""
    d = diagnosed("altitude_roll", 4e-3)
    assert d.best is None, D.format_text(d)
    assert "No candidate explains" in d.verdict
    assert d.signature["axis"] == "M_x"
    assert d.signature["phase"] in ("powered_flight", "unpowered_flight")
    assert "roll" in d.verdict


def test_the_signature_reports_a_force_in_the_axes_its_block_and_floor_were_judged_in():
    """The residual's forces are inertial (as their noise floors): a steady 0.05 N along inertial x in powered
    flight, the body turned 90 deg in yaw, is reported on F_x at 0.05 N RMS (in body axes it would lie on F_y),
    with its floor beside it and the multiple of it the verdict prints."""
    from dataclasses import replace

    from rotochute_sim.analysis import residuals as R
    from rotochute_sim.analysis.discovery import verdict as V
    from rotochute_sim.analysis.replay import measure

    model = build_model()
    (r,) = R.prepare([measure(hidden_trials(None)[1], model)], model)
    pi = R.PHASES.index("powered_flight")
    res = np.zeros_like(r.residual)
    res[r.phase == pi, 0] = 0.05
    yaw90 = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    r2 = replace(r, residual=res, T=np.repeat(yaw90[None], len(r.t), axis=0))
    floor_rms = np.full((len(R.PHASES), 6), 0.01)
    sig = D.signature([r2], None, floor_rms)
    assert (sig["phase"], sig["axis"]) == ("powered_flight", "F_x")
    assert sig["rms"] == pytest.approx(0.05, rel=1e-12) and sig["mean"] == pytest.approx(0.05, rel=1e-12)
    assert abs(r2.residual_body()[r2.phase == pi, 0]).max() < 1e-12  # the body-axis view would have shown nothing
    exp = type("E", (), {"evidence": [{"after_over_floor": 5.0}]})()
    text = V._unexplained(exp, sig, none_found=True)
    assert "force along inertial x" in text and "rms 0.05 N against a noise floor of 0.01 N (5.0x)" in text, text


def test_the_signature_is_where_the_residual_was_before_the_explanation_too():
    """After the explanation's loads are taken off, a pitch moment the explanation's constants made up (0.02 N m
    where the measurement had none) outranks the roll moment left of what was there (0.008 of 0.01 N m); the
    signature, judging each block by the lower of before and after, names the roll moment."""
    from dataclasses import replace

    from rotochute_sim.analysis import residuals as R
    from rotochute_sim.analysis.replay import measure

    model = build_model()
    (r,) = R.prepare([measure(hidden_trials(None)[1], model)], model)
    pi = R.PHASES.index("powered_flight")
    m = r.phase == pi
    res0, res1 = np.zeros_like(r.residual), np.zeros_like(r.residual)
    res0[m, 3] = 0.01
    res1[m, 3], res1[m, 4] = 0.008, 0.02
    before, after = replace(r, residual=res0), replace(r, residual=res1)
    floor_rms = np.full((len(R.PHASES), 6), 0.001)
    assert D.signature([after], None, floor_rms)["axis"] == "M_y"
    sig = D.signature([after], None, floor_rms, before=[before])
    assert (sig["phase"], sig["axis"]) == ("powered_flight", "M_x")
    assert sig["rms"] == pytest.approx(0.008, rel=1e-12)  # the level after the explanation, as the verdict says it


@pytest.mark.slow
def test_json_shape():
    doc = diagnosed("climb_inflow").to_json()
    json.dumps(doc)
    assert {"best", "candidates", "where", "verdict", "refused"} <= set(doc)
    assert all(isinstance(why, str) and name in why for name, why in doc["refused"].items())
    c = doc["candidates"][0]
    assert {"effect", "params", "explained", "error_drop", "replayed"} <= set(c)
    assert {"phase", "channel", "share"} <= set(doc["where"][0])
    assert abs(sum(w["share"] for w in doc["where"]) - 1.0) < 0.01
    # the table: the candidates the first step replayed (its shortlist) first, the rest ranked by their loads after
    # them, with no output-error drop claimed for what was not replayed ("-" in the text, not "0.0%")
    flags = [c["replayed"] for c in doc["candidates"]]
    assert flags[0] and not flags[-1] and flags == sorted(flags, reverse=True), flags
    assert all(c["error_drop"] == 0.0 for c in doc["candidates"] if not c["replayed"])
    rows = D.format_text(diagnosed("climb_inflow")).split("search stopped")[0].splitlines()
    name = next(c["effect"] for c in doc["candidates"] if not c["replayed"])
    row = next(r for r in rows if f" {name} " in r and r.split()[0].isdigit())
    assert row.split()[3] == "-" and row.endswith("(by loads)"), row
    # a constant's value in its file's unit, named (the JSON keeps SI): vehicle.mass in g, not 0.094 kg
    from rotochute_sim.model.params import in_unit

    d = diagnosed("climb_inflow")
    c = next(c for c in d.candidates if c.kind == "param" and c.units.get(c.name) not in (None, "", "-"))
    assert f"{c.name}={in_unit(c.units[c.name], c.params[c.name])}" in D.format_text(d)
    assert in_unit(c.units[c.name], c.params[c.name]).endswith(f" {c.units[c.name]}")
    # and so in the report's candidate table (reports.adapters: the page shows what the view gives)
    from rotochute_sim.reports.adapters import diagnosis_view

    shown = next(x["shown"] for x in diagnosis_view(d).candidates if x["name"] == c.name)
    assert f"{c.name} = {in_unit(c.units[c.name], c.params[c.name], digits=3)}" in shown, shown


@pytest.mark.slow
def test_one_recording_of_three_hops_is_checked_hop_by_hop(capsys, tmp_path):
    """`rotochute diagnose --folds hops` on one recording of three hops: the search holds each hop out in turn
    (the recording cut at its hops' starts), so its terms are checked against over-fitting as with three trials:
    the held-out errors are those of hops the fits did not see, not the fitted ones. What is judged is what the
    whole recording gives (the same replays, the noise floors of the whole trial over each part): the error
    before is the one-trial diagnosis's, and the hidden climb inflow is found as there. Wrong uses are refused."""
    from rotochute_sim.cli.main import main as cli_main
    from rotochute_sim.model.params import RPM
    from rotochute_sim.trials.format import write_trial

    m = build_model(effects=[lib.ClimbInflow(**lib.ClimbInflow.typical)])
    c = Commands(
        np.array([0.0, 0.2, 1.0, 2.8, 3.4, 5.3, 5.9]),
        np.array([0.0, 2800, 0.0, 3200, 0.0, 3600, 0.0]) * RPM,
        np.radians([180.0, 180.0, 90.0, 90.0, 0.0, 0.0, 0.0]),
    )
    rec = simulate_trial(m, c, noise_m=5e-4, occlusion=0.02, seed=5, duration=7.8, name="three-hops")
    path = write_trial(rec, tmp_path / "three-hops")
    docs = {}
    for folds in ("hops", "trials"):
        assert cli_main(["diagnose", str(path), "--folds", folds, "--no-params", "--json"]) == 0
        docs[folds] = json.loads(capsys.readouterr().out)
    doc, one = docs["hops"], docs["trials"]
    assert doc["folds"] == "hops" and doc["held_out"] is True and one["held_out"] is False
    assert doc["trials"] == ["three-hops-part1", "three-hops-part2", "three-hops-part3"], doc["trials"]
    assert "One trial" not in doc["verdict"] and "leave-one-out" in doc["verdict"] and "One trial" in one["verdict"]
    for k in ("rms_position_mm", "rms_attitude_deg"):  # the parts' replays are the recording's to the bit
        assert doc["before"][k] == pytest.approx(one["before"][k], rel=1e-6), k
    for k in ("weighted_position_mm", "weighted_attitude_deg"):  # smoothed per record: the parts' edges move it
        assert doc["before"][k] == pytest.approx(one["before"][k], rel=0.02), k  # parts' own replicas: +18 %, 9x
    steps = doc["explanation"]
    assert doc["best"] == "climb_inflow" == steps[0]["name"], doc["verdict"]
    k = steps[0]["params"]["k"]
    assert abs(k - lib.ClimbInflow.typical["k"]) < 0.15 * lib.ClimbInflow.typical["k"], k
    for s in steps:  # each term judged on hops it was not fitted to: not the error it was fitted to
        assert s["heldout_after"]["weighted_position_mm"] != s["error_after"]["weighted_position_mm"], s
    with pytest.raises(SystemExit):
        cli_main(["diagnose", str(path), "--folds", "segments"])
    assert "invalid choice: 'segments'" in capsys.readouterr().err
    with pytest.raises(D.R.DiagnoseError, match="restarts at the hops"):
        D.diagnose([rec], build_model(), quiet=True, restart="none", folds="hops")


def test_constants_moved_beyond_their_calibration_are_named_with_how_far():
    """A constant the explanation moves by more than 3 of its calibration's 1-sigma is named in the verdict with the
    move and the multiple (in its file's unit); one within 3 sigma and one the calibration did not fit are not."""
    from types import SimpleNamespace

    from rotochute_sim.analysis.discovery import verdict as V

    def const(name, old, new, unit):
        cand = SimpleNamespace(kind="parameter", params=(name,), neutral=np.array([old]), units={name: unit})
        return SimpleNamespace(candidate=cand, params={name: new})

    steps = [
        const("vehicle.cg_F[1]", 0.000581, -0.00419, "cm"),  # 4.8 mm at a 0.39 mm sigma: 12x
        const("vehicle.cg_F[0]", -0.003245, -0.003, "cm"),  # 0.25 mm at 0.1 mm: 2.5x, within
        const("contact.mu", 3.0, 0.5, "-"),  # not in the calibration
    ]
    exp = SimpleNamespace(steps=steps + [SimpleNamespace(candidate=SimpleNamespace(kind="effect"))])
    cal = {"vehicle.cg_F[1]": 0.00039, "vehicle.cg_F[0]": 0.0001}
    rows = V.beyond_calibration(exp, cal)
    assert [r["name"] for r in rows] == ["vehicle.cg_F[1]"]
    assert rows[0]["sigmas"] == pytest.approx((0.000581 + 0.00419) / 0.00039)
    line = V._beyond_line(rows)
    assert "vehicle.cg_F[1] 0.0581 -> -0.419 cm, 12x its calibrated 1 sigma (0.039 cm)" in line, line
    assert V.beyond_calibration(exp, None) == []


def test_a_calibration_is_a_prior_on_trials_it_was_not_fitted_on(tmp_path):
    """auto: an overlay naming the trials it was fitted on is a prior on others (one shared of its three: still),
    not on the same (two of its three); without the names, not (on: still); off: never; a bad mode and a bad list
    of trials are errors naming what is wrong."""
    from rotochute_sim.analysis.discovery.prior import calibration_prior
    from rotochute_sim.analysis.residuals import DiagnoseError
    from rotochute_sim.errors import ParamError
    from rotochute_sim.model.params import write_overlay

    drop, a, b = hidden_trials(None)
    c, d = hidden_trials("climb_inflow")[1:]  # the same commands, another motion
    assert len({t.fingerprint() for t in (drop, a, b, c, d)}) == 5
    sig = {"contact.k1n": 20.0, "vehicle.cg_F[1]": 1e-4}
    cov = {"params": list(sig), "matrix": [[400.0, 0.0], [0.0, 1e-8]]}
    cal = tmp_path / "cal.yaml"
    write_overlay(cal, {"contact.k1n": 150.0}, covariance={**cov, "trials": [t.fingerprint() for t in (drop, a, b)]})
    unnamed = tmp_path / "unnamed.yaml"
    write_overlay(unnamed, {"contact.k1n": 150.0}, covariance=cov)
    other = calibration_prior([cal], [c, d])
    assert other.sigmas == pytest.approx(sig) and "2 constant(s) held" in other.notes[0]
    one_shared = calibration_prior([cal], [drop, c, d])
    assert one_shared.sigmas == pytest.approx(sig) and "1 of its 3 trial(s) among these" in one_shared.notes[0]
    same = calibration_prior([cal], [drop, a, c])
    assert same.sigmas == {} and "2 of the 3 trial(s) it was fitted on are among these" in same.notes[0]
    assert calibration_prior([cal], [drop, a, c], "on").sigmas == pytest.approx(sig)
    assert calibration_prior([cal], [c, d], "off").sigmas == {}
    assert calibration_prior([unnamed], [c, d]).sigmas == {}
    assert "does not name the trials" in calibration_prior([unnamed], [c, d]).notes[0]
    assert calibration_prior([unnamed], [c, d], "on").sigmas == pytest.approx(sig)
    # a fit's overlay: its effect's parameter is no constant of the model, not held
    fitted = tmp_path / "fitted.yaml"
    eff = {"params": ["effects.climb_inflow.k", "contact.k1n"], "matrix": [[1e-4, 0.0], [0.0, 400.0]]}
    write_overlay(fitted, {"contact.k1n": 150.0}, covariance={**eff, "trials": [drop.fingerprint()]})
    held = calibration_prior([fitted], [c, d])
    assert held.sigmas == pytest.approx({"contact.k1n": 20.0}) and "1 constant(s) held" in held.notes[0]
    with pytest.raises(DiagnoseError, match="prior must be one of auto, on, off, got 'yes'"):
        calibration_prior([cal], [c], "yes")
    bad = tmp_path / "bad.yaml"
    bad.write_text(cal.read_text().replace("  trials:\n", "  trials: 3\n  old:\n"))
    with pytest.raises(ParamError, match="bad.yaml: covariance: trials must be a list of trial fingerprints"):
        calibration_prior([bad], [c])


def test_diagnose_command_takes_the_calibrations_sigmas_from_its_overlays(tmp_path, monkeypatch, capsys):
    """`diagnose --params cal.yaml` hands the 1-sigma of the overlay's covariance to the search (as calibrate writes
    it); an overlay without a covariance gives none; the same constant's covariance twice is an error naming it."""
    from rotochute_sim.analysis import diagnose as D
    from rotochute_sim.cli.main import main as cli_main
    from rotochute_sim.model.params import write_overlay
    from rotochute_sim.trials.format import write_trial

    seen = {}

    def fake(trials, model, *a, **kw):
        seen["calibrated"], seen["prior"] = kw.get("calibrated"), kw.get("prior")
        raise SystemExit(0)

    monkeypatch.setattr(D, "diagnose", fake)
    path = write_trial(hidden_trials(None)[1], tmp_path / "hop")
    cov = {"params": ["contact.k1n", "vehicle.cg_F[1]"], "matrix": [[400.0, 0.0], [0.0, 1e-8]]}
    write_overlay(tmp_path / "cal.yaml", {"contact.k1n": 150.0}, covariance=cov)
    write_overlay(tmp_path / "plain.yaml", {"contact.k1n": 150.0})
    with pytest.raises(SystemExit):
        cli_main(["diagnose", str(path), "--params", str(tmp_path / "cal.yaml")])
    assert seen["calibrated"] == pytest.approx({"contact.k1n": 20.0, "vehicle.cg_F[1]": 1e-4})
    assert seen["prior"].sigmas == {}  # auto: the overlay does not name its trials
    with pytest.raises(SystemExit):
        cli_main(["diagnose", str(path), "--params", str(tmp_path / "cal.yaml"), "--prior", "on"])
    assert seen["prior"].sigmas == pytest.approx({"contact.k1n": 20.0, "vehicle.cg_F[1]": 1e-4})
    with pytest.raises(SystemExit):
        cli_main(["diagnose", str(path), "--params", str(tmp_path / "plain.yaml")])
    assert seen["calibrated"] == {}
    twice = ["--params", str(tmp_path / "cal.yaml")] * 2
    assert cli_main(["diagnose", str(path), *twice]) != 0
    assert "covariance of ['contact.k1n', 'vehicle.cg_F[1]'] is given by another overlay too" in capsys.readouterr().err
