"""fit on data with a hidden effect: parameters within 15 %, and the position error falls as far as the truth takes it.

The hidden trials also carry an unrelated parameter error (unpowered C_D 0.63 in the data, 0.60 in the
model), so even the true effect leaves some error: the fit must reach 80 % less weighted position
error, or at least 95 % of the fall the true effect itself gives (the oracle), whichever is lower.
"""

import functools
import json

import pytest
from test_diagnose import EFFECTS, diagnosed, hidden_trials

from rotochute_sim.analysis import fit as F
from rotochute_sim.model.vehicle import build_model


@functools.cache
def fitted(effect: str) -> F.FitResult:
    """fit of the hidden effect from what diagnose hands the user."""
    start = diagnosed(effect).candidates[0].params
    return F.fit(hidden_trials(effect), build_model(), effect, start=start, max_iter=3, quiet=True)


@functools.cache
def oracle_reduction(effect: str) -> float:
    """Fall of the fit's own weighted position error when the model has the hidden effect at its true values."""
    from rotochute_sim.analysis import residuals as R
    from rotochute_sim.analysis.replay import DEFAULT_RESTART, measure, replay

    trials, model = hidden_trials(effect), build_model()
    truth = build_model(effects=[EFFECTS[effect](**EFFECTS[effect].typical)])
    measured = [measure(tr, model) for tr in trials]
    runs0 = [replay(model, m, DEFAULT_RESTART["fit"]) for m in measured]
    floors = R.noise_floors(model, measured, runs0, [R.marker_pose(m) for m in measured])
    before = R.output_error(runs0, floors=floors).rms_position_mm
    after = R.output_error([replay(truth, m, DEFAULT_RESTART["fit"]) for m in measured], floors=floors).rms_position_mm
    return 1.0 - after / before


@pytest.mark.slow
@pytest.mark.parametrize("effect", sorted(EFFECTS))
def test_fit_recovers_hidden_effect(effect, tmp_path):
    r = fitted(effect)
    d = diagnosed(effect)
    print(
        f"\nSUMMARY {effect}: rank1={d.candidates[0].name} best={d.best} diag={d.candidates[0].params} "
        f"drop={d.candidates[0].error_drop:.3f} fit={r.params} reduction={r.reduction:.3f} "
        f"diag_s={d.seconds:.1f} fit_s={r.seconds:.1f}"
    )
    for k, v in EFFECTS[effect].typical.items():
        assert abs(r.params[k] - v) <= 0.15 * abs(v), (k, r.params[k], v)
        assert r.ci95[k] >= 0
    assert not [w for w in r.warnings if "edge of its plausible range" in w], r.warnings  # recovered inside it
    need = min(0.8, 0.95 * oracle_reduction(effect))
    assert r.reduction >= need, (need, F.format_text(r))
    doc = r.to_json()
    json.dumps(doc)
    assert {"effect", "params", "before", "after", "reduction", "covariance"} <= set(doc)
    # the covariance the sweep's Monte Carlo draws from: its diagonal is the square of the 95 % half-width / 1.96
    cov = doc["covariance"]
    for i, n in enumerate(cov["params"]):
        k = n.split(".")[-1]
        assert cov["matrix"][i][i] ** 0.5 * 1.96 == pytest.approx(r.ci95[k], rel=1e-9), n


def test_fit_rejects_nothing_to_fit():
    with pytest.raises(F.FitError, match=r"nothing to fit.*--effect E; effect= in Python"):
        F.fit(hidden_trials(None), build_model(), None, [], quiet=True)
    # an effect's parameter named as a constant to free: fitted with its effect, so the effect is asked for
    for key in ("climb_inflow.k", "effects.climb_inflow.k"):
        with pytest.raises(F.FitError, match="fitted with the effect: give --effect climb_inflow"):
            F.fit(hidden_trials(None), build_model(), None, [key], quiet=True)
    with pytest.raises(F.FitError, match="effect 'climb_inflow' has no parameter 'q' \\(has: k\\)"):
        F.fit(hidden_trials(None), build_model(), "climb_inflow", ["climb_inflow.q"], quiet=True)
    assert not F._effect_parameter("contact.mu", build_model(), [])  # a constant stays a constant


def test_fit_on_two_workers_is_the_fit_on_one(monkeypatch):
    """The Jacobian's points and the trials of each point scipy steps from run over the cores: the same fit, value for value,
    as on one worker."""
    from rotochute_sim.analysis import parallel

    trials = hidden_trials(None)[:2]  # the drop and a hop, C_D unpowered 0.63 in the data, 0.60 in the model
    runs = {}
    for n in (1, 2):
        monkeypatch.setenv("ROTOCHUTE_WORKERS", str(n))
        runs[n] = F.fit(trials, build_model(), None, ["vehicle.cd_unpowered", "contact.mu"], max_iter=2, quiet=True)
    assert parallel._POOL is not None and parallel._POOL_SIZE == 2  # the second fit had its pool of two
    parallel.shutdown()
    one, two = runs[1], runs[2]
    assert len(one.history) > 3  # evaluations at the start, the Jacobian's points, the steps
    assert two.params == one.params
    assert two.history == one.history
    assert two.history_detail == one.history_detail
    assert two.ci95 == one.ci95
    assert one.params["vehicle.cd_unpowered"] != 0.60  # it moved from the model's value


def test_the_fits_after_is_the_fitted_models_replay_without_replaying_it_again(monkeypatch):
    """The fit ends at the lowest-cost point it judged: its 'after' is that point's judged replays (the trials in the
    workers, pooled here) instead of the fitted model replayed again; they are what a fresh replay of the fitted
    model gives, pooled as output_error pools the trials, to the bit."""
    from rotochute_sim.analysis import residuals as R
    from rotochute_sim.analysis.replay import error_summary, measure, phase_stats, phase_summary, replay_trials

    calls = []
    real = F.replay_trials
    monkeypatch.setattr(F, "replay_trials", lambda *a, **k: calls.append(1) or real(*a, **k))
    monkeypatch.setenv("ROTOCHUTE_WORKERS", "1")
    trials, model = hidden_trials(None)[:2], build_model()
    r = F.fit(trials, model, None, ["vehicle.cd_unpowered"], max_iter=2, quiet=True)
    assert len(calls) == 1  # the replays before the fit only
    measured = [measure(tr, model) for tr in trials]
    fresh = replay_trials(r.model, measured, r.restart)
    floors = R.noise_floors(model, measured, real(model, measured, r.restart), [R.marker_pose(m) for m in measured])
    oe = R.output_error(fresh, floors=floors)
    assert r.after["weighted_position_mm"] == pytest.approx(oe.rms_position_mm, abs=6e-4)  # rounded to 3 places
    assert r.after["per_channel"] == {k: round(v, 3) for k, v in oe.per_channel.items()}
    for k in ("rms_position_mm", "rms_attitude_deg", "n"):
        assert r.after[k] == error_summary(fresh)[k], k
    assert r.after["per_phase"] == phase_summary([phase_stats(run) for run in fresh])
    assert r.after["rms_position_mm"] < r.before["rms_position_mm"]


def test_an_evaluation_that_cannot_travel_stays_in_this_process(monkeypatch):
    """A model whose effect cannot be pickled (here: a lambda beside its values) is judged in this process, not sent to
    the workers (where it could not go): on two workers its errors are those of the same effect without the lambda."""
    import numpy as np

    from rotochute_sim.analysis import residuals as R
    from rotochute_sim.analysis.discovery import optimize as O
    from rotochute_sim.analysis.parallel import travels
    from rotochute_sim.analysis.replay import measure, replay_trials

    monkeypatch.setenv("ROTOCHUTE_WORKERS", "2")
    model = build_model()
    measured = [measure(tr, model) for tr in hidden_trials(None)[:2]]
    runs = replay_trials(model, measured, "landings")
    poses = [R.marker_pose(m) for m in measured]
    ctx = O.share(measured, poses, [], R.noise_floors(model, measured, runs, poses), "landings", runs=runs)
    good, odd = build_model(effects=["climb_inflow:k=0.1"]), build_model(effects=["climb_inflow:k=0.1"])
    odd.effects[0].note = lambda: 0.1  # not something a worker could receive
    assert travels(good.effects, good.effects) and not travels(odd.effects, odd.effects)
    try:
        # one job per trial: two jobs, so two workers would take them
        a, b = (O.evaluate(ctx, [(m, [0]), (m, [1])]) for m in (good, odd))
    finally:
        O.release(ctx)
    assert all(np.array_equal(x[0].oe.vector, y[0].oe.vector) for x, y in zip(a, b))
    assert a[0][0].oe.rms_position_mm > 0


def test_fit_keeps_each_constant_within_its_plausible_range():
    """A constant freed for the fit stays within its range in params/ (as discovery and calibrate keep it): a hop
    whose unpowered drag coefficient is 1.5, beyond the range's 1.2, leaves it at the edge, and the fit says so; a
    start outside the range (0.2, below its 0.3) begins at the nearest edge, and says so too."""
    import numpy as np

    from rotochute_sim.model.params import RPM
    from rotochute_sim.model.simulator import Commands
    from rotochute_sim.trials.synthetic import simulate_trial

    world = build_model(sets=["vehicle.cd_unpowered=1.5"])
    cmd = Commands(np.array([0.0, 0.2, 1.0]), np.array([0.0, 3000.0 * RPM, 0.0]), np.full(3, np.pi))
    hop = simulate_trial(world, cmd, noise_m=5e-4, seed=2, duration=3.0, name="hop")
    r = F.fit([hop], build_model(sets=["vehicle.cd_unpowered=0.2"]), None, ["vehicle.cd_unpowered"], quiet=True)
    cd = r.params["vehicle.cd_unpowered"]
    assert 1.19 <= cd <= 1.2, F.format_text(r)
    text = " ".join(r.warnings)
    assert "vehicle.cd_unpowered starts at 0.2, outside its plausible range 0.3 to 1.2" in text, text
    assert "vehicle.cd_unpowered ended at the edge of its plausible range" in text, text


def test_fit_of_two_effects_at_once_recovers_both_and_writes_both(tmp_path):
    """Two effects fitted jointly (the explanation diagnose gives often has two): on a hop that has both (the model's
    own, the fit's mechanics alone under test) each comes back within 15 % from a start a third to a half off, their
    parameters named NAME.param, and the overlay and its covariance carry both; an effect given twice is refused."""
    import numpy as np

    from rotochute_sim.effects.library import ClimbInflow, YawTorque
    from rotochute_sim.model.params import RPM, load_params, read_covariance
    from rotochute_sim.model.simulator import Commands
    from rotochute_sim.trials.synthetic import simulate_trial

    world = build_model(effects=[ClimbInflow(k=0.15), YawTorque(c_q=2e-9)])
    cmd = Commands(np.array([0.0, 0.2, 1.2]), np.array([0.0, 3000.0 * RPM, 0.0]), np.full(3, np.pi))
    hop = simulate_trial(world, cmd, noise_m=5e-4, seed=4, duration=3.0, name="hop")
    r = F.fit([hop], build_model(), ["climb_inflow:k=0.1", "yaw_torque:c_q=1e-9"], quiet=True)
    assert set(r.params) == {"climb_inflow.k", "yaw_torque.c_q"}, r.params
    assert r.params["climb_inflow.k"] == pytest.approx(0.15, rel=0.15), F.format_text(r)
    assert r.params["yaw_torque.c_q"] == pytest.approx(2e-9, rel=0.15), F.format_text(r)
    assert r.effect == "climb_inflow+yaw_torque" and r.effect_in_library
    out = r.write_overlay(tmp_path / "both.yaml")
    effects = load_params([out]).effects
    assert effects["climb_inflow"]["k"] == pytest.approx(r.params["climb_inflow.k"])
    assert effects["yaw_torque"]["c_q"] == pytest.approx(r.params["yaw_torque.c_q"])
    names, _ = read_covariance(out)
    assert names == ["effects.climb_inflow.k", "effects.yaw_torque.c_q"]
    with pytest.raises(F.FitError, match="'climb_inflow' given twice"):
        F.fit([hop], build_model(), ["climb_inflow", "climb_inflow:k=0.2"], quiet=True)


def test_fits_warnings_give_a_constants_range_in_its_files_unit():
    """The range a warning names reads as params/ writes it (vehicle.mass in g, cg_F in cm); an effect's in SI."""
    from rotochute_sim.model.params import in_file_unit

    P = build_model().params
    assert in_file_unit(P, "vehicle.mass", 0.088, 0.094) == "88 to 94 g"
    assert in_file_unit(P, "vehicle.cg_F[1]", 0.0125) == "1.25 cm"
    assert in_file_unit(P, "vehicle.cd_unpowered", 0.3, 1.2) == "0.3 to 1.2"
    assert in_file_unit(P, "climb_inflow.k", 0.05, 0.3) == "0.05 to 0.3"


def test_noise_floors_spread_per_replica_equal_each_trials_own(monkeypatch):
    """noise_floors hands out one job per (trial, replica), longest first, and puts them back together: on two
    workers each trial's floor equals noise_floor of that trial alone, to the bit."""
    import numpy as np

    from rotochute_sim.analysis import residuals as R
    from rotochute_sim.analysis.replay import DEFAULT_RESTART, measure, replay

    monkeypatch.setenv("ROTOCHUTE_WORKERS", "2")
    trials, model = hidden_trials("climb_inflow"), build_model()
    measured = [measure(tr, model) for tr in trials]
    runs = [replay(model, m, DEFAULT_RESTART["fit"]) for m in measured]
    poses = [R.marker_pose(m) for m in measured]
    spread = R.noise_floors(model, measured, runs, poses)
    assert len(spread) == len(trials)
    for m, r, p, f in zip(measured, runs, poses, spread):
        own = R.noise_floor(model, m, r, p)
        assert np.array_equal(f.load_ms, own.load_ms) and np.isfinite(f.load_ms).all()
        assert np.array_equal(f.err_t, own.err_t) and np.array_equal(f.err_ms, own.err_ms)
    # the trials differ (a drop, two hops): a floor put back in the wrong place would show
    assert not np.array_equal(spread[0].load_ms, spread[1].load_ms)
    # a floor over part of its record (diagnose --folds hops): cut to the span and re-based to its start
    f = spread[1]
    part = f.window(0.5, 1.5)
    keep = (f.err_t >= 0.5 - 1e-9) & (f.err_t <= 1.5 + 1e-9)
    assert np.allclose(part.err_t, f.err_t[keep] - 0.5) and part.err_t[0] == pytest.approx(0.0, abs=0.011)
    assert np.array_equal(part.err_ms, f.err_ms[keep]) and part.load_ms is f.load_ms


def test_a_fit_that_ends_above_the_model_as_given_is_fitted_again_from_it():
    """A start in another valley (a softening foam, k3 -3e6 N/m^3, on a drop made by the model without one) and one
    iteration: the fit ends above the model as given, so it is fitted again from the effect's default and keeps the
    lower end; it never ends above the model as given (the judged error computed apart, from a fresh replay)."""
    import numpy as np

    from rotochute_sim.analysis import residuals as R
    from rotochute_sim.analysis.replay import measure, replay_trials
    from rotochute_sim.model.simulator import Commands
    from rotochute_sim.model.vehicle import InitialCondition
    from rotochute_sim.trials.synthetic import simulate_trial

    model = build_model()
    drop = simulate_trial(
        model, Commands.constant(0.0), init=InitialCondition(altitude=0.6, roll=0.05), duration=1.0, seed=3, name="d"
    )
    r = F.fit([drop], model, "hardening_cushion", start={"k3": -3e6}, max_iter=1, quiet=True)
    measured = [measure(drop, model)]
    runs0 = replay_trials(model, measured, r.restart)
    floors = R.noise_floors(model, measured, runs0, [R.marker_pose(m) for m in measured])

    def judged(m):
        # the combined error each evaluation records (every channel of a sample together, as diagnose prints it)
        v = R.output_error(replay_trials(m, measured, r.restart), floors=floors).vector
        return float(np.sqrt(np.mean(np.sum(v.reshape(-1, R.n_output()) ** 2, axis=1))))

    cost0 = judged(model)
    assert r.history[0] > 1.5 * cost0  # the start is far worse than the model as given
    assert any(abs(h - cost0) <= 1e-9 * cost0 for h in r.history)  # fitted again from the default (k3 = 0)
    assert judged(r.model) <= cost0 * (1 + 1e-9), F.format_text(r)
    assert not any("ended above the model as given" in w for w in r.warnings), r.warnings
    # a fit started at its own optimum ends there within the trust region's stop: no warning; beyond it, one
    assert not F.ended_above(99.15, 99.10) and F.ended_above(100.0, 99.1)
    # the error per phase before and after (as calibrate gives it), pooled as replay.pooled_errors pools a phase
    from rotochute_sim.analysis.replay import pooled_errors

    assert r.before["per_phase"] and set(r.after["per_phase"]) == set(r.before["per_phase"])
    for ph, e in r.before["per_phase"].items():
        pos, att = pooled_errors(runs0, ph)
        assert e["rms_position_mm"] == pytest.approx(pos.rms, rel=1e-6) and e["n"] == pos.n, ph
        assert e["rms_attitude_deg"] == pytest.approx(att.rms, rel=1e-6), ph
        assert f"\n{ph:<18}" in F.format_text(r)
    from rotochute_sim.analysis.replay import less_text

    assert less_text(0.56) == "56% less" and less_text(-0.16) == "16% more" and less_text(0.0) == "0% less"


def test_a_freed_constant_is_held_to_a_calibration_given_as_prior(tmp_path):
    """A calibration's 1-sigma of a freed constant weighs its move as one more measurement (diagnose's prior, the
    same least squares): with a sigma as large as the data's own the fitted value lands between the calibrated one
    and the data's, known better than from the data alone (the information adds); a sigma a thousand times the
    data's leaves the data's value; a prior on a constant not freed changes nothing. `fit --params cal.yaml` takes
    it (auto: the calibration's trials are others) and says so."""
    import contextlib
    import io

    import numpy as np

    from rotochute_sim.analysis.discovery.prior import Prior
    from rotochute_sim.cli.main import main as cli_main
    from rotochute_sim.model.params import write_overlay
    from rotochute_sim.trials.format import write_trial
    from rotochute_sim.trials.load import load_trial

    path = write_trial(hidden_trials(None)[1], tmp_path / "hop")  # unpowered C_D 0.63 in the data, 0.60 in the model
    hop = [load_trial(path)]  # as the command reads it
    key = "vehicle.cd_unpowered"

    def fitted(sigmas):
        r = F.fit(hop, build_model(), None, [key], max_iter=3, quiet=True, prior=Prior(sigmas))
        return r.params[key], r.ci95[key] / 1.96

    x_d, s_d = fitted({})
    assert x_d == pytest.approx(0.63, abs=0.005)  # the data alone find the trial's value
    x_p, s_p = fitted({key: s_d})
    # linear and with the noise alike in both fits: halfway; the held fit ends where the data fit less well, so its
    # noise level, at which the prior weighs (optimize.fit), is higher: nearer the calibrated value (measured: 73 %)
    assert 0.2 < (x_d - x_p) / (x_d - 0.60) < 0.95, (x_d, x_p)
    assert s_p < 0.9 * s_d
    x_w, _ = fitted({key: 1e3 * s_d})
    assert x_w == pytest.approx(x_d, abs=0.02 * s_d)
    assert fitted({"contact.k1n": 1e-3})[0] == x_d
    # the command: an overlay naming other trials is taken by auto, and the text and JSON say so
    other = hidden_trials("climb_inflow")[1]
    cal = tmp_path / "cal.yaml"
    cov = {"params": [key], "matrix": [[float(s_d) ** 2]], "trials": [other.fingerprint()]}
    write_overlay(cal, {key: 0.60}, covariance=cov)
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert cli_main(["fit", str(path), "--free", key, "--params", str(cal), "--max-iter", "3", "--json"]) == 0
    doc = json.loads(buf.getvalue())
    assert doc["prior"]["constants"] == [key] and "1 constant(s) held" in doc["prior"]["notes"][0]
    assert doc["params"][key] == pytest.approx(x_p, rel=1e-6)
    assert np.isfinite(doc["ci95"][key])


def test_a_user_effect_fitted_is_named_in_the_overlay_by_its_file(tmp_path):
    """fit --out of an effect from a user's file writes it as file.py:Class (its path relative to the overlay's folder)
    with its fitted value, and a model built from that overlay has the effect at that value, alone or beside the same
    --effect; an effect of a class no file holds cannot be named: a warning gives its values and nothing is written."""
    import dataclasses

    import numpy as np
    import yaml

    from rotochute_sim.effects import Effect, load_effect
    from rotochute_sim.model.params import RPM
    from rotochute_sim.model.simulator import Commands
    from rotochute_sim.trials.synthetic import simulate_trial

    (tmp_path / "eff").mkdir()
    src = tmp_path / "eff" / "push.py"
    src.write_text(
        "import numpy as np\nfrom rotochute_sim.effects import Effect\n"
        "class Push(Effect):\n    name = 'push'\n    params = {'fx': 0.0}\n    typical = {'fx': 0.01}\n"
        "    def loads(self, s):\n        return np.array([self.p['fx'], 0.0, 0.0]), np.zeros(3)\n"
    )
    truth = build_model(effects=[load_effect(f"{src}:Push:fx=0.01")])
    cmd = Commands(np.array([0.0, 0.2, 1.2]), np.array([0.0, 3000.0 * RPM, 0.0]), np.full(3, np.pi))
    hop = simulate_trial(truth, cmd, noise_m=5e-4, seed=3, duration=1.5, name="hop")  # the climb and the apex
    (tmp_path / "out").mkdir()
    out = tmp_path / "out" / "fit.yaml"
    r = F.fit([hop], build_model(), f"{src}:Push:fx=0.005", max_iter=3, quiet=True)
    r.write_overlay(out)  # as fit --out
    written = yaml.safe_load(out.read_text())["effects"]
    assert list(written) == ["../eff/push.py:Push"], written
    fx = written["../eff/push.py:Push"]["fx"]
    assert fx == pytest.approx(0.01, rel=0.15)
    for given in ([], [f"{src}:Push"]):  # from the overlay alone, or beside the same effect given again
        m = build_model(overlays=[out], effects=given)
        assert [(e.name, e.p["fx"]) for e in m.effects] == [("push", fx)]

    # the text gives a freed constant in its file's unit (as calibrate and the overlay), an effect's value in SI
    shown = dataclasses.replace(
        r,
        params={**r.params, "vehicle.mass": 0.0915},
        free_values={"vehicle.mass": 0.0915},
        ci95={"vehicle.mass": 5e-4},
    )
    text = F.format_text(shown)
    assert "vehicle.mass                 91.5 g  +- 0.5 g (95%)" in text and f"fx{' ' * 27}{fx:.5g}" in text, text

    class Local(Effect):  # a class of this process only (as a notebook's)
        name = "push"
        params = {"fx": 0.0}

    res = dataclasses.replace(r, model=build_model(effects=[Local(fx=fx)]))
    with pytest.warns(UserWarning, match="effect 'push' is a class of this process.*fx="):
        res.write_overlay(tmp_path / "local.yaml")
    assert "effects" not in (yaml.safe_load((tmp_path / "local.yaml").read_text()) or {})
