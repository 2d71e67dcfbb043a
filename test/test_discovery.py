"""Discovery: its parts against closed forms, and the whole search on data the model did not make.

Fast part: the differentiators on polynomials and at the record's ends, the parameter ranges, the
candidates, the fit's error-correlation inflation, the wording. Slow part (``-m slow``): the
mismatch world (rotochute_sim.worlds.mismatch, an independent implementation: its own thrust
law, slew-limited motor, cushion and contact law, a CG offset, drag off) makes short trials (a
drop and two hops, 9 s in all, shared by every test through module-scoped fixtures), with no
hidden effect, with each library effect at its typical size, and with two at once; the model
diagnosing them is the shipped one (or calibrated on the world without an effect).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import tempfile
import types
from pathlib import Path

import numpy as np
import pytest
from shared_runs import RUN_OPEN, once_per_run

import rotochute_sim.effects.library as lib
from rotochute_sim.analysis.discovery import candidates as C
from rotochute_sim.analysis.discovery import differentiate as DF
from rotochute_sim.analysis.discovery.optimize import _inflation
from rotochute_sim.errors import ParamError, UserError
from rotochute_sim.model.params import get_param, load_params
from rotochute_sim.model.vehicle import build_model
from rotochute_sim.worlds.trialsets import TrialSpec

DT = 0.002  # 500 Hz, the Vicon rate


# ---- differentiation -------------------------------------------------------------------------
@pytest.mark.parametrize("diff", [DF.SavitzkyGolay(), DF.Gaussian()], ids=["savgol", "gaussian"])
def test_parabola_differentiated_exactly_to_the_ends(diff):
    # a parabola (free fall with a drift) has a constant second derivative; both methods fit or continue the
    # record's ends with a quadratic, so the derivative holds to the last sample (no padded constant)
    t = np.arange(0.0, 1.0, DT)
    y = np.stack([0.3 + 1.2 * t - 4.905 * t**2, -0.7 * t + 2.0 * t**2], axis=1)
    acc = diff.derivative(y, DT, 2)
    vel = diff.derivative(y, DT, 1)
    np.testing.assert_allclose(acc, np.broadcast_to([-9.81, 4.0], acc.shape), atol=1e-6 * 9.81 / DT)
    np.testing.assert_allclose(vel[:, 0], 1.2 - 9.81 * t, atol=1e-6)


@pytest.mark.parametrize("diff", [DF.SavitzkyGolay(), DF.Gaussian()], ids=["savgol", "gaussian"])
def test_no_edge_artefact_on_a_noisy_rest(diff):
    # at rest with 0.5 mm noise the second derivative at the last samples is noise like everywhere else:
    # within 2.5x of the interior's largest (the former smoothing, padded with the end value, gave 4x and more)
    rng = np.random.default_rng(3)
    y = 5e-4 * rng.standard_normal((2500, 3))
    acc = diff.derivative(y, DT, 2)
    k = int(0.1 / DT)
    interior = np.abs(acc[2 * k : -2 * k]).max()
    assert np.abs(acc[-k:]).max() < 2.5 * interior
    assert np.abs(acc[:k]).max() < 2.5 * interior


def test_load_kernel_keeps_a_constant_load():
    # the model's loads go through the needed loads' kernel: a steady load must come out unchanged
    for diff in (DF.SavitzkyGolay(), DF.Gaussian()):
        f = np.full((400, 6), 0.37)
        np.testing.assert_allclose(diff.load_kernel(f, DT), f, rtol=1e-9)


# ---- parameter ranges --------------------------------------------------------------------------
def test_ranges_are_read_in_si_and_kept_by_set():
    P = load_params()
    lo, hi = P.entry("rotor.motor_tau_up").range
    assert lo < P.get("rotor.motor_tau_up") < hi
    lo, hi = P.entry("vehicle.mass").range
    assert (lo, hi) == pytest.approx((0.088, 0.094))  # written in g
    P.set("rotor.motor_tau_up", 0.2)
    assert P.entry("rotor.motor_tau_up").range == pytest.approx((0.04, 0.5))
    assert P.entry("rotor.motor_tau_up").range_reason
    # a vector's range per component (written in cm), each around its own value; the whole vector has none
    from rotochute_sim.model.params import range_of, set_param

    assert range_of(P, "vehicle.cg_F[0]") == pytest.approx((-0.0133, 0.0067))
    assert range_of(P, "vehicle.cg_F[2]") == pytest.approx((0.19, 0.21))
    assert range_of(P, "rotor.motor_tau_up") == pytest.approx((0.04, 0.5))
    with pytest.raises(ParamError, match="name a component"):
        range_of(P, "vehicle.cg_F")
    with pytest.raises(ParamError, match="index out of range"):
        range_of(P, "vehicle.cg_F[3]")
    set_param(P, "vehicle.cg_F[1]", 0.002)
    assert range_of(P, "vehicle.cg_F[1]") == pytest.approx((-0.01, 0.01))  # kept by a set


def _params_copy(tmp_path):
    from rotochute_sim.model.params import params_dir

    d = tmp_path / "params"
    d.mkdir()
    for f in params_dir().glob("*.yaml"):
        (d / f.name).write_text(f.read_text())
    return d


@pytest.mark.parametrize(
    "new,msg",
    [
        ("range: [[-1.33, 0.67], [-1.0, 1.0]]", "needs 3 .lo, hi. pairs, got 2"),
        ("range: [[-1.33, 0.67], [0.5, 1.0], [19.0, 21.0]]", r"cg_F\[1\]'.*outside its range"),
        ("range: [[-1.33, 0.67], [1.0, -1.0], [19.0, 21.0]]", r"cg_F\[1\]'.*lo < hi"),
    ],
)
def test_bad_component_ranges_are_named(tmp_path, new, msg):
    d = _params_copy(tmp_path)
    p = d / "vehicle.yaml"
    text = p.read_text()
    old = "range: [[-1.33, 0.67], [-1.0, 1.0], [19.0, 21.0]]"
    assert old in text
    p.write_text(text.replace(old, new))
    with pytest.raises(ParamError, match=msg) as err:
        load_params(base_dir=d)
    assert "cg_F" in str(err.value) and "vehicle.yaml" in str(err.value)


@pytest.mark.parametrize(
    "new,msg",
    [
        ("range: [0.3, 0.2]", "lo < hi"),
        ("range: [0.3, 0.5]", "outside its range"),
        ("range: [a, 0.5]", r"must be \[lo, hi\] numbers"),
    ],
)
def test_bad_ranges_are_named(tmp_path, new, msg):
    d = _params_copy(tmp_path)
    p = d / "rotor.yaml"
    text = p.read_text()
    assert "range: [0.04, 0.5]" in text
    p.write_text(text.replace("range: [0.04, 0.5]", new))
    with pytest.raises(ParamError, match=msg) as err:
        load_params(base_dir=d)
    assert "motor_tau_up" in str(err.value)


# ---- candidates ------------------------------------------------------------------------------------
def test_parameter_candidate_is_bounded_by_its_range_and_applies():
    m = build_model()
    c = C.parameter_candidate("rotor.motor_tau_down", m)
    assert (c.lower[0], c.upper[0]) == pytest.approx(m.params.entry("rotor.motor_tau_down").range)
    assert c.neutral[0] == pytest.approx(m.params.get("rotor.motor_tau_down"))
    m2 = C.build(m, [C.Term(c, np.array([0.2]))])
    assert m2.params.get("rotor.motor_tau_down") == pytest.approx(0.2)
    assert m.params.get("rotor.motor_tau_down") != pytest.approx(0.2)  # the base is untouched
    cg = C.parameter_candidate("vehicle.cg_F[1]", m)  # a vector's component: bounded by its own range
    assert (cg.lower[0], cg.upper[0]) == pytest.approx((-0.01, 0.01))
    assert "battery" in cg.range_reason
    mass = C.parameter_candidate("vehicle.inertia_diag[0]", m)  # no range in params/: +-50 % of its value
    v = m.params.get("vehicle.inertia_diag")[0]
    assert (mass.lower[0], mass.upper[0]) == pytest.approx((0.5 * v, 1.5 * v))


def test_a_model_judged_once_in_a_search_is_not_replayed(monkeypatch):
    """Problem.errors keeps what it judged: the same values again (under another balance too) replay nothing and
    give the same errors as a fresh search; new values replay only the new ones."""
    from rotochute_sim.analysis import residuals as R
    from rotochute_sim.analysis.discovery import optimize as O
    from rotochute_sim.analysis.replay import measure, replay_trials
    from rotochute_sim.model.simulator import Commands
    from rotochute_sim.model.vehicle import InitialCondition
    from rotochute_sim.trials.synthetic import simulate_trial

    m = build_model()
    tr = simulate_trial(
        m, Commands.constant(0.0), init=InitialCondition(altitude=0.4, roll=0.05), duration=0.8, name="drop"
    )
    jobs = []
    real = O.evaluate
    monkeypatch.setattr(O, "evaluate", lambda ctx, js, workers=None: jobs.append(len(js)) or real(ctx, js, 1))

    def search():
        measured = [measure(tr, m)]
        runs = replay_trials(m, measured, "landings")
        poses = [R.marker_pose(x) for x in measured]
        rs = R.prepare(measured, m, runs, poses=poses)
        return O.share(measured, poses, rs, [None], "landings", runs=runs)

    ctx = search()
    sizes = [len(O.TrialError.of(ctx.runs[0], None).oe.vector)]
    c = C.parameter_candidate("vehicle.mass", m)
    prob = O.Problem(ctx, m, [c], sizes)
    x1, x2 = c.neutral * 1.02, c.neutral * 0.98
    e1, e2 = prob.errors([x1, x2])
    assert jobs == [2]
    again = O.Problem(ctx, m, [c], sizes, O.BlockBalance.of(e1)).errors([x2, x1, c.neutral])
    assert jobs == [2, 1]  # only the neutral values were new
    assert again[0].with_balance(None).cost == e2.cost and again[1].with_balance(None).cost == e1.cost
    fresh = search()
    try:
        assert O.Problem(fresh, m, [c], sizes).errors([x1])[0].cost == e1.cost
    finally:
        O.release(ctx)
        O.release(fresh)


def test_screen_takes_the_gauss_newton_step_of_a_constant_of_any_scale():
    """On a linear error in two constants of scales 1e-4 and 1e2 (a thrust coefficient, a spring), the screen's one
    Gauss-Newton step lands on the minimum (exact for a linear error), whatever each value's scale."""
    from types import SimpleNamespace

    from rotochute_sim.analysis.discovery import optimize as O

    sc = np.array([1e-4, 1e2])
    x_star = np.array([4.2e-4, 230.0])
    A = np.array([[3.0, 1.0], [1.0, 2.0], [0.5, -1.0]]) / sc  # mm per unit of each value
    calls = []

    def errors(xs, idx=None):
        calls.append(len(xs))
        return [
            SimpleNamespace(vector=A @ (x - x_star), cost=float(np.linalg.norm(A @ (x - x_star))), sizes=[3])
            for x in xs
        ]

    prob = SimpleNamespace(
        lower=np.array([0.0, 0.0]),
        upper=np.array([1e-3, 1000.0]),
        scale=sc,
        names=["a", "b"],
        cands=[],
        errors=errors,
        terms=lambda x: [],
        has_prior=False,
    )
    fo = O.screen(prob, np.array([3.0e-4, 200.0]), None)
    assert fo.x == pytest.approx(x_star, rel=1e-9)
    assert fo.cost == pytest.approx(0.0, abs=1e-6)
    assert calls == [3, 1]  # the start and one column per value, then the step


def test_screen_steps_on_from_a_far_start_while_its_error_falls_short_of_the_error_without_the_term():
    """On an error cubic in the new value (r = (x - 1)^3 + 0.1 (x - 1), from x = 3), one Gauss-Newton step
    falls from 8.2 to 2.4, still above the 1.6 the explanation had without the term: the screen steps on from there
    on the same Jacobian (no new columns), below 1.6 after its second step, and reports that; with no error to beat
    (``current`` None) it stops after the first step as before. Each further step is one evaluation."""
    from types import SimpleNamespace

    from rotochute_sim.analysis.discovery import optimize as O

    calls = []

    def r(x):
        return (x - 1.0) ** 3 + 0.1 * (x - 1.0)

    def errors(xs, idx=None):
        calls.append(len(xs))
        return [SimpleNamespace(vector=np.array([r(x[0])]), cost=abs(r(x[0])), sizes=[1]) for x in xs]

    cand = SimpleNamespace(params=("k",), neutral=np.array([1.0]))
    prob = SimpleNamespace(
        lower=np.array([0.0]),
        upper=np.array([10.0]),
        scale=np.array([1.0]),
        names=["k"],
        cands=[cand],
        errors=errors,
        terms=lambda x: [],
        has_prior=False,
    )
    without = SimpleNamespace(cost=1.6)
    one = O.screen(prob, np.array([3.0]), None)  # nothing to beat: one step
    assert 2.0 < one.cost < 2.6 and calls == [2, 1]
    calls.clear()
    fo = O.screen(prob, np.array([3.0]), None, without)
    assert fo.cost < without.cost and fo.x[0] < one.x[0]
    assert calls == [2, 1, 1] and fo.nfev == 4  # the start and its column, the step, one more step
    # a term that cannot beat the error without it stays at its neutral value
    calls.clear()
    tiny = SimpleNamespace(cost=1e-6, vector=np.zeros(1), sizes=[1])
    assert O.screen(prob, np.array([3.0]), None, tiny).x[0] == 1.0


def test_library_candidates_and_effects_applied():
    m = build_model(effects=["yaw_torque"])
    pool = C.library(m)
    names = [c.name for c in pool]
    assert "yaw_torque" not in names  # the model has it already
    assert "climb_inflow" in names and "rotor.thrust_lin" in names
    ci = next(c for c in pool if c.name == "climb_inflow")
    assert ci.kind == "effect" and ci.neutral[0] == 0.0 and ci.scale[0] == pytest.approx(0.15)
    m2 = C.build(m, [C.Term(ci, np.array([0.1]))])
    assert {e.name for e in m2.effects} == {"yaw_torque", "climb_inflow"}
    assert next(e for e in m2.effects if e.name == "climb_inflow").p["k"] == pytest.approx(0.1)


def test_constants_wrong_together_are_one_candidate():
    from rotochute_sim.analysis.plan.competitors import is_parameter

    m = build_model()
    g = next(c for c in C.library(m) if c.name == "rotor.thrust_lin+rotor.thrust_quad")
    assert g.kind == "parameter" and g.params == ("rotor.thrust_lin", "rotor.thrust_quad")
    assert g.labels() == list(g.params)
    for j, key in enumerate(g.params):  # each member bounded as it is alone
        one = C.parameter_candidate(key, m)
        assert (g.lower[j], g.upper[j], g.neutral[j]) == pytest.approx((one.lower[0], one.upper[0], one.neutral[0]))
    m2 = C.build(m, [C.Term(g, g.neutral * np.array([1.1, 0.9]))])
    assert m2.params.get("rotor.thrust_lin") == pytest.approx(1.1 * m.params.get("rotor.thrust_lin"))
    assert m2.params.get("rotor.thrust_quad") == pytest.approx(0.9 * m.params.get("rotor.thrust_quad"))
    assert is_parameter(m, g.name)  # plan takes the name diagnose prints


# ---- the output error's block balance -----------------------------------------------------------------
def _errors(blocks):
    """An Errors of one trial whose samples are (phase code, 6 channel errors) rows."""
    from rotochute_sim.analysis import residuals as R
    from rotochute_sim.analysis.channels import ErrorStats
    from rotochute_sim.analysis.discovery.optimize import Errors, TrialError

    ph = np.array([b[0] for b in blocks])
    v = np.array([list(b[1]) + [0.0] * (R.n_output() - len(b[1])) for b in blocks], float)  # rotor speed: not measured
    mask = np.ones_like(v, bool)
    mask[:, 6:] = False
    oe = R.OutputError(0.0, 0.0, {}, {}, v.ravel(), phase=ph, mask=mask.ravel())
    st = ErrorStats()
    return Errors([TrialError(oe, st, st)], [v.size])


def test_block_balance_weighs_each_block_against_its_own_level():
    from rotochute_sim.analysis.discovery.optimize import BlockBalance

    # phase 0 errs 10 mm on x, phase 1 errs 2 mm on x (200 samples each); the other channels at 0 (floored at 1 mm)
    rows = [(0, [10.0, 0, 0, 0, 0, 0])] * 200 + [(1, [2.0, 0, 0, 0, 0, 0])] * 200
    ref = _errors(rows)
    bal = BlockBalance.of(ref)
    w = bal.w
    assert w[0, 0] * 10.0 == pytest.approx(w[1, 0] * 2.0)  # both blocks at one unit of their own level
    assert w[1, 1] / w[1, 0] == pytest.approx(2.0)  # a block at 0 is weighed as one at the 1 mm floor
    assert ref.with_balance(bal).cost == pytest.approx(ref.cost)  # the reference keeps its error in mm
    # halving the small block's error counts as much as halving the large one's (by size it would count 1/25)
    small = _errors([(0, [10.0, 0, 0, 0, 0, 0])] * 200 + [(1, [1.0, 0, 0, 0, 0, 0])] * 200)
    large = _errors([(0, [5.0, 0, 0, 0, 0, 0])] * 200 + [(1, [2.0, 0, 0, 0, 0, 0])] * 200)
    assert small.with_balance(bal).cost == pytest.approx(large.with_balance(bal).cost)
    assert small.cost > 1.5 * large.cost
    # each block one unit whatever its length: halving a short block's error (a hop's half second of climb) counts
    # as much as halving a long one's (its seconds at rest); by mean square it would count 1/8 as much here
    ref = _errors([(0, [10.0, 0, 0, 0, 0, 0])] * 800 + [(1, [2.0, 0, 0, 0, 0, 0])] * 100)
    bal = BlockBalance.of(ref)
    short = _errors([(0, [10.0, 0, 0, 0, 0, 0])] * 800 + [(1, [1.0, 0, 0, 0, 0, 0])] * 100)
    long = _errors([(0, [5.0, 0, 0, 0, 0, 0])] * 800 + [(1, [2.0, 0, 0, 0, 0, 0])] * 100)
    assert short.with_balance(bal).cost == pytest.approx(long.with_balance(bal).cost)
    assert ref.with_balance(bal).cost == pytest.approx(ref.cost)


def test_fit_sigma_of_constants_of_very_different_scales():
    """Two constants, scales 1e-4 and 1e4, each moving its own half of a noisy error by 1 mm per scale: each is known
    to the noise's 1/sqrt(n) in its own scale (unscaled, the small one's 1e16 times larger column hid the other)."""
    from rotochute_sim.analysis.discovery.optimize import Problem, fit

    noise = np.random.default_rng(3).normal(0.0, 1.0, 400)
    sc = np.array([1e-4, 1e4])

    class TwoScales(Problem):
        def __init__(self):
            self.cands, self.sizes, self.balance, self.splits = [cand], [2400], None, []
            self.lower, self.upper, self.scale, self.names = cand.lower, cand.upper, sc, cand.labels()

        def errors(self, xs, idx=None):
            out = []
            for x in xs:
                e = noise.copy()
                e[:200] += (x[0] - 2e-4) / sc[0]
                e[200:] += (x[1] - 2e4) / sc[1]
                out.append(_errors([(0, [v, 0.0, 0.0, 0.0, 0.0, 0.0]) for v in e]))
            return out

    cand = C.Candidate("ab", "parameter", ("a", "b"), np.zeros(2), 10.0 * sc, sc, sc)
    fo = fit(TwoScales(), sc.copy())
    # 1 sigma: the error's RMS per counted element (the five idle channels count too: 2400) over sqrt(200) samples
    # per constant, in its own scale; 20 % for the lag-one inflation of white noise and the two fitted values
    expected = np.sqrt(np.sum(noise**2) / 2400.0 / 200.0)
    np.testing.assert_allclose(fo.sigma / sc, expected, rtol=0.2)


def test_fit_weighs_a_calibrated_constant_as_one_more_measurement():
    """A constant the data put at 2 (400 samples, error x - 2 plus noise) and a calibration at 1 with a 1-sigma:
    the fit ends at the weighted mean of the two, (400 (2 - mean noise) + L) / (400 + L), L = level^2 / sigma^2, the
    level the error's noise as the fit leaves it (the posterior's: refitted until the level it weighed the prior at
    is the end's within PRIOR_LEVEL_RTOL; at the start's, where the error still holds the misfit, the calibration
    would count several times too much), and its 1-sigma is the posterior's, s / sqrt(400 + s^2 / sigma^2); without
    the calibration at 2 - mean noise. The screen's one step weighs at its start's level: with a sigma that makes
    L = 400 there it goes to the plain mean of the two. In the folds (leave_one_out) each trial held out is predicted
    from the other trial and the calibration, at the joint fit's level."""
    from rotochute_sim.analysis import residuals as R
    from rotochute_sim.analysis.discovery import optimize as O

    noise = np.random.default_rng(5).normal(0.0, 0.5, 400)

    class Linear(O.Problem):
        def __init__(self, sd):
            self.cands, self.sizes, self.balance, self.splits = [cand], [400 * R.n_output()], None, []
            self.lower, self.upper, self.scale, self.names = cand.lower, cand.upper, cand.scale, cand.labels()
            self.prior_mu, self.prior_sd = np.array([1.0]), np.array([sd])

        def errors(self, xs, idx=None):
            return [_errors([(0, [x[0] - 2.0 + v, 0, 0, 0, 0, 0]) for v in noise]) for x in xs]

    cand = C.Candidate("a", "parameter", ("a",), np.array([-10.0]), np.array([10.0]), np.ones(1), np.ones(1))
    free = O.fit(Linear(np.inf), np.array([1.0]), max_nfev=20)
    assert free.x[0] == pytest.approx(2.0 - noise.mean(), abs=1e-6) and free.prior_level == 0.0
    start = O.noise_level(Linear(np.inf).errors([np.array([1.0])])[0], [400 * R.n_output()], 1)
    sd = start / 20.0  # at the start's level the calibration weighs as much as the 400 samples
    prob = Linear(sd)
    fo = O.fit(prob, np.array([1.0]), max_nfev=20)
    weight = (fo.prior_level / sd) ** 2
    assert fo.x[0] == pytest.approx((400.0 * (2.0 - noise.mean()) + weight) / (400.0 + weight), abs=1e-6)
    s = O.noise_level(fo.errors, prob.sizes, 1)
    assert abs(s / fo.prior_level - 1.0) <= O.PRIOR_LEVEL_RTOL
    assert fo.prior_level < 0.8 * start and fo.x[0] > 1.6  # the end's noise is below the start's: the data count more
    assert fo.sigma[0] == pytest.approx(s / math.sqrt(400.0 + s**2 / sd**2), rel=1e-6)
    assert fo.cost == pytest.approx(fo.errors.cost)  # the error reported is the trials' alone, not the prior's rows
    # the search's screening step (one Gauss-Newton step, the level at its start): the plain mean of the two
    assert O.screen(prob, np.array([1.0]), None).x[0] == pytest.approx((2.0 - noise.mean() + 1.0) / 2.0, abs=1e-6)

    class TwoTrials(Linear):  # the same samples as two trials of 200
        ctx = types.SimpleNamespace(measured=[0, 0])

        def __init__(self, sd):
            super().__init__(sd)
            self.sizes = [200 * R.n_output()] * 2

        def errors(self, xs, idx=None):
            out = []
            for x, ii in zip(xs, idx or [[0, 1]] * len(xs)):
                parts = [
                    _errors([(0, [x[0] - 2.0 + v, 0, 0, 0, 0, 0]) for v in noise[200 * i : 200 * (i + 1)]]) for i in ii
                ]
                out.append(O.Errors([p.per_trial[0] for p in parts], [self.sizes[i] for i in ii]))
            return out

    two = TwoTrials(sd)
    joint = O.fit(two, np.array([1.0]), max_nfev=20)
    held = O.leave_one_out(two, joint)
    lam = O.noise_level(joint.errors, two.sizes, 1)
    for i in (0, 1):
        other = noise[200 * (1 - i) : 200 * (2 - i)]
        w = lam**2 / sd**2
        x_i = (200.0 * (2.0 - other.mean()) + w * 1.0) / (200.0 + w)  # the fold's fit: the other trial and the prior
        mine = noise[200 * i : 200 * (i + 1)]
        got = held.per_trial[i].oe.vector.reshape(-1, R.n_output())[:, 0]
        np.testing.assert_allclose(got, x_i - 2.0 + mine, atol=1e-9)


@pytest.mark.parametrize("scales", [(1.0, 1.0), (1e-3, 450.0)], ids=["unit", "si_magnitudes"])
def test_fit_converges_whatever_the_constants_si_magnitudes(scales):
    """A cubic error in each value's own scale (z^3 - 1, minimum at z = 1), the first value from z = 0.7, the second
    already at its minimum: the fit ends at the minimum to 0.1 % whether the values are near 1 or differ by 1e5 in SI
    (a thrust coefficient 1e-3 beside a foam stiffness 450 N/m: scipy's step test, the SI step against the SI values'
    norm, took a step of 0.3e-3 N/rpm for converged while the stiffness stood still, and stopped after one)."""
    from rotochute_sim.analysis import residuals as R
    from rotochute_sim.analysis.discovery.optimize import Problem, fit

    sc = np.array(scales)

    class Cubic(Problem):
        def __init__(self):
            self.cands, self.sizes, self.balance, self.splits = [cand], [2 * R.n_output()], None, []
            self.lower, self.upper, self.scale, self.names = cand.lower, cand.upper, sc, cand.labels()

        def errors(self, xs, idx=None):
            return [_errors([(0, [100.0 * ((xi / s) ** 3 - 1.0), 0, 0, 0, 0, 0]) for xi, s in zip(x, sc)]) for x in xs]

    cand = C.Candidate("ab", "parameter", ("a", "b"), 0.1 * sc, 3.0 * sc, sc, sc)
    fo = fit(Cubic(), np.array([0.7, 1.0]) * sc, max_nfev=20)
    np.testing.assert_allclose(fo.x / sc, 1.0, atol=1e-3)


def test_rotor_speed_counts_where_measured_and_a_trial_without_it_is_judged_as_before(monkeypatch):
    import copy

    from rotochute_sim.analysis import residuals as R
    from rotochute_sim.analysis.discovery.optimize import BlockBalance, Errors, TrialError
    from rotochute_sim.analysis.replay import replay
    from rotochute_sim.model.simulator import Commands
    from rotochute_sim.trials.synthetic import simulate_trial

    monkeypatch.delenv(R.JUDGE_ROTOR_ENV, raising=False)  # on by default
    world = build_model()
    tr = simulate_trial(world, Commands.pulse(2600 * np.pi / 30, 0.4, start=0.1), seed=4, duration=1.0)
    slow = build_model(sets=["rotor.motor_tau_up=0.5"])  # a slower motor (0.29 s shipped): it lags in the spin-up
    without = copy.copy(tr)
    without.extra = {**tr.extra, "channels_absent": ["rotor_speed"]}
    with_r, without_r = replay(slow, tr, "hops"), replay(slow, without, "hops")
    a, b = R.output_error([with_r]), R.output_error([without_r])
    k = R.n_output()
    assert k == 7
    va, vb = a.vector.reshape(-1, k), b.vector.reshape(-1, k)
    np.testing.assert_array_equal(va[:, :6], vb[:, :6])  # position and attitude are judged alike
    assert not vb[:, 6].any() and not b.counted().reshape(-1, k)[:, 6].any()
    assert b.rms_rotor_rpm is None and R.ROTOR_CHANNEL not in b.per_channel
    # without the rotor speed: the cost is the position and attitude error of every sample, 10 mm per deg
    eb = Errors([TrialError.of(without_r, None)], [len(b.vector)])
    assert eb.cost == pytest.approx(math.sqrt(np.mean(np.sum(vb[:, :6] ** 2, axis=1))), rel=1e-12)
    assert "rms_rotor_rpm" not in eb.summary()
    # with it: the lag is counted at MM_PER_RPM mm per rpm, and it is its own block under the balance
    ea = Errors([TrialError.of(with_r, None)], [len(a.vector)])
    lag = with_r.error(R.ROTOR_CHANNEL)
    assert np.nanmin(lag) < -100.0  # the slower motor is behind by more than 100 rpm in the spin-up
    assert a.rms_rotor_rpm == pytest.approx(float(np.sqrt(np.nanmean(lag**2))), rel=0.1)  # smoothed over 20 ms
    assert ea.cost > eb.cost and ea.summary()["rms_rotor_rpm"] > 10.0
    bal = BlockBalance.of(ea)
    ss, n = ea.block_squares()
    level = np.sqrt(ss / np.maximum(n, 1.0))  # each block's own level, mm
    busy = (n > 0) & (level > R.SIGMA_PREDICT_MM)
    assert busy[:, 6].any() and busy[:, :3].any()
    # every block above the floor, the rotor speed's included, weighs one unit (its summed squares, weighted, are the
    # same number whatever its length)
    units = (bal.w * np.sqrt(ss))[busy]
    np.testing.assert_allclose(units, units[0], rtol=1e-9)
    # switched off: the measured rotor speed is not judged, the error is the pose's alone
    monkeypatch.setenv(R.JUDGE_ROTOR_ENV, "0")
    off = R.output_error([with_r])
    assert R.n_output() == 6  # the vector is the pose's, six per sample, exactly as before the rotor speed
    np.testing.assert_array_equal(off.vector.reshape(-1, 6), vb[:, :6])
    assert off.rms_rotor_rpm is None
    monkeypatch.setenv(R.JUDGE_ROTOR_ENV, "sometimes")  # neither on nor off: said, with the variable's name
    with pytest.raises(UserError, match="ROTOCHUTE_JUDGE_ROTOR_SPEED must be 1 or 0"):
        R.n_output()


# ---- the fit's uncertainty --------------------------------------------------------------------------
def test_inflation_of_correlated_errors():
    # white samples carry their count; an AR(1) series with rho carries (1 - rho) / (1 + rho) of it
    from rotochute_sim.analysis.residuals import n_output

    N_OUTPUT = n_output()  # noqa: N806 (6 per sample with the rotor speed not judged)
    rng = np.random.default_rng(1)
    n = 10000 * N_OUTPUT
    white = rng.standard_normal(n)
    assert _inflation(white, [n]) == pytest.approx(1.0, abs=0.05)
    rho = 0.8
    e = np.zeros(n)
    for k in range(1, len(e)):
        # lag one sample of each of the N_OUTPUT channels
        e[k] = rho * e[k - N_OUTPUT] + white[k] if k >= N_OUTPUT else white[k]
    assert _inflation(e, [60000]) == pytest.approx(math.sqrt((1 + rho) / (1 - rho)), rel=0.08)


def test_a_tie_is_judged_by_what_the_candidates_leave_not_by_what_both_remove():
    from rotochute_sim.analysis.discovery.explain import nearly_as_good

    floor = 2.0
    # both remove 99 % of a 1000 mm error, but one leaves ten times the other's misfit: the data rank them
    assert not nearly_as_good(1000.0, 10.0, 100.0, floor)
    # the same extra error against a large misfit of the winner's own: it may come from that misfit
    assert nearly_as_good(1000.0, 100.0, 190.0, floor)
    assert not nearly_as_good(1000.0, 100.0, 199.0, floor)  # the bound is the winner's misfit above noise: 98 mm
    # a runner-up that removes less than half of what the winner removes is no alternative, however close
    assert not nearly_as_good(115.0, 99.0, 108.0, floor)
    assert nearly_as_good(115.0, 99.0, 106.0, floor)
    # at the noise level, differences within one floor are not told apart
    assert nearly_as_good(10.0, 2.1, 3.9, floor)
    assert not nearly_as_good(10.0, 2.1, 4.2, floor)


def test_a_pair_confounded_at_its_step_is_kept_only_if_the_swap_into_the_whole_explanation_is_nearly_as_good(
    monkeypatch,
):
    """The explanation (A, B) scores 60 mm, without A 200 mm: a rival of A that, swapped in and refitted, scores
    70 mm is a tie; one scoring 150 mm (it removes less than half of what A removes) is told apart, and so is one
    scoring 90 mm (30 mm more: within the 50 mm the explanation leaves above noise, as a step judges, but not
    within half of it); a pair whose winner left the explanation is dropped. The swap keeps B's values and Jacobian and starts from the rival's.
    A rival effect whose loads, swapped in, contradict the measured ones is no rival either."""
    from types import SimpleNamespace

    from rotochute_sim.analysis.discovery import explain as X

    def cand(name):
        return SimpleNamespace(name=name, kind="effect", params=(f"{name}.v",), labels=lambda: [name])

    A, B, R1, R2, R3 = cand("A"), cand("B"), cand("R1"), cand("R2"), cand("R3")
    swap_cost = {"R1": 70.0, "R2": 150.0, "R3": 90.0}
    seen = []

    class Prob:
        def __init__(self, ctx, base, cands, sizes, bal, prior=None):
            self.cands = cands

        def errors(self, xs):
            assert [c.name for c in self.cands] == ["B"] and xs[0].tolist() == [2.0]  # A out, B as fitted
            return [SimpleNamespace(cost=200.0)]

    def screen(prob, x0, known):
        seen.append(([c.name for c in prob.cands], x0.tolist(), known.x.tolist(), known.jac.tolist()))
        terms = [SimpleNamespace(candidate=c, values=np.array([v])) for c, v in zip(prob.cands, x0)]
        return SimpleNamespace(cost=swap_cost[prob.cands[-1].name], terms=terms)

    monkeypatch.setattr(X, "Problem", Prob)
    monkeypatch.setattr(X, "screen", screen)
    final = SimpleNamespace(
        x=np.array([1.0, 2.0]),
        terms=[
            SimpleNamespace(candidate=A, values=np.array([1.0])),
            SimpleNamespace(candidate=B, values=np.array([2.0])),
        ],
        names=["A", "B"],
        sigma=np.ones(2),
        jac=np.array([[10.0, 20.0], [30.0, 40.0]]),
        errors=SimpleNamespace(balance=None),
        rows=[],
        cost=60.0,
    )
    rivals = {
        ("A", "R1"): (R1, np.array([5.0])),
        ("A", "R2"): (R2, np.array([6.0])),
        ("A", "R3"): (R3, np.array([7.0])),
        ("C", "R1"): (R1, np.ones(1)),
    }
    pairs = [["A", "R1"], ["A", "R2"], ["A", "R3"], ["C", "R1"]]
    search = X._Search(None, None, [1], None, 10.0, X.MIN_GAIN, None, lambda m: None)
    out = X._confirmed(search, [A, B], final, pairs, rivals)
    assert out == [["A", "R1"]]
    assert seen[0] == (["B", "R1"], [2.0, 5.0], [2.0], [[20.0], [40.0]])
    # judged with the equation error too: R1 swapped in puts 500 squared noise units on coasting F_x, no rival
    from rotochute_sim.analysis import residuals as R

    def residual(terms):
        y = np.full((len(R.PHASES), 6), 10.0)
        if any(c.name == "R1" for c, _v in terms):
            y[R.PHASES.index("unpowered_flight"), R.LOAD_AXES.index("F_x")] += 500.0
        return y

    ee = SimpleNamespace(cols={"R1": None}, residual=residual, blocks=lambda y: (y, np.ones_like(y)))
    assert X._confirmed(dataclasses.replace(search, ee=ee), [A, B], final, pairs, rivals) == []


def _rotor_errors(pos_mm: float, rotor_rpm: float | None, n: int = 400):
    """An Errors of one trial in powered flight: every sample off by pos_mm on x and (where measured) by rotor_rpm."""
    from rotochute_sim.analysis import residuals as R
    from rotochute_sim.analysis.channels import ErrorStats
    from rotochute_sim.analysis.discovery.optimize import Errors, TrialError

    v = np.zeros((n, R.n_output()))
    v[:, 0] = pos_mm
    mask = np.ones_like(v, bool)
    if rotor_rpm is None:
        mask[:, 6] = False
    else:
        v[:, 6] = rotor_rpm * R.MM_PER_RPM
    oe = R.OutputError(pos_mm, 0.0, {}, {}, v.ravel(), phase=np.full(n, 2), mask=mask.ravel())
    t = np.arange(n) * 0.01
    stats = ErrorStats.of(np.full(n, pos_mm), t)
    rotor = ErrorStats.of(np.full(n, rotor_rpm), t) if rotor_rpm is not None else None
    return Errors([TrialError(oe, stats, ErrorStats.of(np.zeros(n), t), rotor)], [v.size])


def test_a_term_that_moves_the_rotor_speed_away_from_the_measured_one_is_a_stand_in(monkeypatch):
    """The rotor speed is measured on its own (the rotor's markers): a term that lowers the motion's error while
    the rotor speed's error rises by more than ROTOR_CONTRADICT (the motor's spin-up constants on the demo's two
    recordings: 78.6 -> 104.9 rpm weighted, slowing the climb's rotor where the world hid a climb inflow) is
    refused as a stand-in, with the figures; a rise within it, a fall, or trials without the rotor speed are not."""
    from types import SimpleNamespace

    from rotochute_sim.analysis.discovery import explain as X

    before = _rotor_errors(100.0, 78.6)
    assert before.summary()["weighted_rotor_rpm"] == pytest.approx(78.6)
    assert X.rotor_moved_away(before, _rotor_errors(30.0, 104.9)) == pytest.approx((78.6, 104.9))
    assert X.rotor_moved_away(before, _rotor_errors(30.0, 78.6 * (1 + X.ROTOR_CONTRADICT) - 0.1)) is None
    assert X.rotor_moved_away(before, _rotor_errors(30.0, 60.0)) is None  # the rotor nearer the measured one
    assert X.rotor_moved_away(_rotor_errors(100.0, None), _rotor_errors(30.0, None)) is None
    # in the step's check: the stand-in is refused and named with its figures, the next one is taken
    c = SimpleNamespace(name="rotor.motor_tau_up", kind="parameter", params=("rotor.motor_tau_up",))
    ok = SimpleNamespace(name="vehicle.cd_powered", kind="parameter", params=("vehicle.cd_powered",))
    slows = SimpleNamespace(cost=30.0, x=np.ones(1), errors=_rotor_errors(30.0, 104.9))
    keeps = SimpleNamespace(cost=60.0, x=np.ones(1), errors=_rotor_errors(60.0, 78.0))
    fits = {c.name: slows, ok.name: keeps}
    search = X._Search(None, None, [1], None, 1.0, X.MIN_GAIN, lambda prob, x, max_nfev: fits[prob], lambda m: None)
    monkeypatch.setattr(X._Search, "problem", lambda self, cands, bal: cands[-1].name)
    monkeypatch.setattr(X, "leave_one_out", lambda prob, fo, free=None: SimpleNamespace(cost=fo.cost))
    accepted, rejected, _why = X._accept(
        search, [], None, [(c, slows, np.zeros(1)), (ok, keeps, np.zeros(1))], before, before
    )
    assert set(rejected) == {c.name} and accepted is not None and accepted[0] is ok
    assert "78.6 -> 104.9 rpm" in rejected[c.name]  # why, for the verdict
    none, _rejected, why = X._accept(search, [], None, [(c, slows, np.zeros(1))], before, before)
    assert none is None and "moving the rotor speed away from the measured one" in why and "78.6 -> 104.9 rpm" in why


def test_a_term_taken_for_holding_by_itself_reports_both_held_out_errors_and_does_not_raise_the_bar(monkeypatch):
    """Before the step: fitted 100 mm, held out 110 mm. A constant that fits to 80 mm but, every term refitted
    without each trial, is held out at 150 mm is taken only if, its own values alone refitted, it predicts the
    trials it did not see (<= 99 mm); it then carries that figure beside the 150 mm, the verdict says both, and the
    next term must beat 110 mm, not 150 (a term held out at 140 mm is not better than before)."""
    from types import SimpleNamespace

    from rotochute_sim.analysis.discovery import explain as X
    from rotochute_sim.analysis.discovery import verdict as V

    c = SimpleNamespace(name="K", kind="parameter", params=("a.k",))
    none = SimpleNamespace(summary=dict)  # errors of trials that do not measure the rotor speed
    fitted = SimpleNamespace(cost=80.0, x=np.array([1.0]), errors=none)
    alone_cost = {"value": 90.0}

    def leave_one_out(prob, fo, free=None):
        return SimpleNamespace(cost=150.0 if free is None else alone_cost["value"])

    monkeypatch.setattr(X, "leave_one_out", leave_one_out)
    search = X._Search(None, None, [1], None, 1.0, X.MIN_GAIN, lambda prob, x, max_nfev: fitted, lambda m: None)
    monkeypatch.setattr(X._Search, "problem", lambda self, cands, bal: None)
    before, held_before = SimpleNamespace(cost=100.0, summary=dict), SimpleNamespace(cost=110.0)
    prior = [SimpleNamespace(name="E")]  # a term already accepted: the check by itself applies
    accepted, rejected, why = X._accept(search, prior, None, [(c, fitted, np.zeros(1))], before, held_before)
    assert accepted is not None and accepted[0] is c and accepted[3].cost == 150.0 and accepted[4].cost == 90.0
    assert X._held_reference(held_before, accepted[3], accepted[4]) is held_before
    held_new = SimpleNamespace(cost=105.0)
    assert X._held_reference(held_before, held_new, None) is held_new  # held out lower: that is the new bar
    # the next term's held-out 140 mm is worse than 110 (before the constant) though below its 150
    nxt = SimpleNamespace(name="L", kind="parameter", params=("a.l",))
    fitted.cost = 70.0
    alone_cost["value"] = 79.9  # by itself: not below 80 * 0.99
    monkeypatch.setattr(
        X, "leave_one_out", lambda prob, fo, free=None: SimpleNamespace(cost=140.0 if free is None else 79.9)
    )
    accepted2, rejected2, why2 = X._accept(
        search, prior + [c], None, [(nxt, fitted, np.zeros(1))], SimpleNamespace(cost=80.0, summary=dict), held_before
    )
    assert accepted2 is None and set(rejected2) == {"L"} and "110.0 -> 140.0" in why2 and "140.0" in rejected2["L"]
    # without a first term the check by itself does not apply: a held-out error that rises rejects
    monkeypatch.setattr(X, "leave_one_out", leave_one_out)
    fitted.cost = 80.0
    assert X._accept(search, [], None, [(c, fitted, np.zeros(1))], before, held_before)[0] is None
    # the verdict gives both figures
    err = lambda p: {"rms_position_mm": p, "rms_attitude_deg": 1.0}  # noqa: E731
    step = X.Step(
        SimpleNamespace(name="K", kind="parameter", params=("a.k",), neutral=np.array([1.0]), units={}),
        {"a.k": 2.0},
        {"a.k": 0.1},
        err(80.0),
        err(150.0),
        0.2,
        heldout_alone=err(90.0),
    )
    line = V._constant_line(step, held_out=True)
    assert "held-out trials 150.0 mm" in line and "holds by itself" in line and "90.0 mm" in line, line
    assert "it cuts the output error by 20%; error then 80.0 mm" in line, line  # the cut as judged, then the RMS
    balanced = V._constant_line(dataclasses.replace(step, judged="balanced", gain=0.07), held_out=False)
    assert "(each phase and channel weighed against its own level) by 7%" in balanced, balanced
    assert "holds by itself" not in V._constant_line(dataclasses.replace(step, heldout_alone=None), held_out=True)
    # a constant in its file's unit, its 1-sigma in the same unit
    cg = SimpleNamespace(name="C", kind="parameter", params=("v.cg",), neutral=np.array([0.20]), units={"v.cg": "cm"})
    line = V._constant_line(
        dataclasses.replace(step, candidate=cg, params={"v.cg": 0.2022}, sigma={"v.cg": 0.001663}), False
    )
    assert "v.cg: 20 -> 20.22 cm (+1.1%), +-0.1663 cm (1 sigma)" in line, line
    assert "a.k: 1 -> 2 (+100.0%), +-0.1 (1 sigma)" in V._constant_line(step, held_out=True)
    mu = SimpleNamespace(name="M", kind="parameter", params=("c.mu",), neutral=np.array([0.8]), units={"c.mu": "-"})
    line = V._constant_line(dataclasses.replace(step, candidate=mu, params={"c.mu": 0.5}, sigma={"c.mu": 0.15}), False)
    assert "c.mu: 0.8 -> 0.5 (-37.5%), +-0.15 (1 sigma)" in line, line  # a ratio: no "-" for its unit


def test_an_effect_off_the_shortlist_is_heard_by_the_motion_when_unfitted_it_pays(monkeypatch):
    """Before the step 100 mm by size (80 balanced), the replicas' level 4 mm (a term must cut 1 mm and 1.5 % per
    parameter). Off the shortlist, at their typical sizes either way on what is selected (x_sel = [7]): a foam
    cutting to 90 mm (bounded at neutral: not tried mirrored), a yaw torque mirrored to 97 mm (at its typical sign
    99.5 mm: 0.5 %) and a draft of two parameters to 98.0 (2 %: short of its 3 %) but 60 mm balanced (25 %) are heard,
    largest cut first, each with the offset of the way that cuts most; an effect without a typical size, a constant
    or one already shortlisted is not (never replayed)."""
    from types import SimpleNamespace

    from rotochute_sim.analysis.discovery import explain as X

    def eff(name, typical, params=("k",), neutral=0.0, lower=-np.inf):
        one = np.ones(len(params))
        return SimpleNamespace(
            name=name,
            kind="effect",
            params=params,
            neutral=neutral * one,
            lower=lower * one,
            upper=np.inf * one,
            typical=lambda: None if typical is None else np.asarray(typical, float),
        )

    # the foam cannot soften (bounded at neutral: no mirror); the others may act either way
    foam, draft = eff("foam", [2.0], neutral=0.5, lower=0.5), eff("draft", [1.0, -1.0], ("u", "v"))
    yaw, untyped, listed = eff("yaw", [3.0]), eff("untyped", None), eff("listed", [1.0])
    const = SimpleNamespace(name="K", kind="parameter", params=("a.k",), neutral=np.ones(1), typical=lambda: None)
    # by size, balanced, at each way: the draft pays balanced either way, the yaw torque mirrored only
    after = {
        ("foam", 2.0): (90.0, 79.0),
        ("draft", 1.0): (98.0, 60.0),
        ("draft", -1.0): (98.5, 70.0),  # mirrored it pays too (balanced), less by size: the typical way is kept
        ("yaw", 3.0): (99.5, 79.9),
        ("yaw", -3.0): (97.0, 79.0),
    }

    class Err:
        def __init__(self, size, balanced, bal=None):
            self.pair, self.bal = (size, balanced), bal

        @property
        def cost(self):
            return self.pair[self.bal is not None]

        def with_balance(self, bal):
            return Err(*self.pair, bal)

    replayed = []

    def judge(points):
        out = []
        for prob, x, trials in points:
            name = prob[-1].name
            replayed.append((name, list(x), list(trials)))
            out.append(Err(*after[(name, x[1])]))
        return out

    monkeypatch.setattr(X, "judge", judge)
    monkeypatch.setattr(X._Search, "problem", lambda self, cands, bal: cands)
    ctx = SimpleNamespace(measured=[0, 1, 2])
    search = X._Search(ctx, None, [1, 1, 1], None, 4.0, X.MIN_GAIN, None, lambda m: None)
    sel = [const]
    pool = [foam, draft, yaw, untyped, listed, const]
    heard = X._heard_by_the_motion(
        search, sel, np.array([7.0]), pool, [(1.0, listed, None)], Err(100.0, 80.0), "balance"
    )
    assert [(round(g, 3), c.name, list(d)) for g, c, d in heard] == [
        (0.1, "foam", [1.5]),
        (0.03, "yaw", [-3.0]),
        (0.02, "draft", [1.0, -1.0]),
    ]
    assert sorted(replayed) == [
        ("draft", [7.0, -1.0, 1.0], [0, 1, 2]),
        ("draft", [7.0, 1.0, -1.0], [0, 1, 2]),
        ("foam", [7.0, 2.0], [0, 1, 2]),
        ("yaw", [7.0, -3.0], [0, 1, 2]),
        ("yaw", [7.0, 3.0], [0, 1, 2]),
    ]
    # the replicas' bar too: a 1 mm cut is not heard where the replicas' level asks for 2.5 mm (floor 10 mm)
    after[("foam", 2.0)] = (99.0, 80.0)
    after[("yaw", -3.0)] = (99.0, 80.0)
    search10 = X._Search(ctx, None, [1, 1, 1], None, 10.0, X.MIN_GAIN, None, lambda m: None)
    assert [
        c.name
        for _g, c, _d in X._heard_by_the_motion(
            search10, sel, np.array([7.0]), pool, [(1.0, listed, None)], Err(100.0, 80.0), "balance"
        )
    ] == ["draft"]


def test_loads_that_add_more_residual_than_they_remove_are_named_with_where():
    """A wind fitted to a roll moment: it removes 300 squared noise units on M_x in powered flight and adds 460 on
    F_y there and 170 on F_y coasting; 'contradicted' sums each way and names the block it raises most."""
    from types import SimpleNamespace

    from rotochute_sim.analysis import residuals as R
    from rotochute_sim.analysis.discovery.equation_error import BlockChange

    pw, up = R.PHASES.index("powered_flight"), R.PHASES.index("unpowered_flight")
    fy, mx = R.LOAD_AXES.index("F_y"), R.LOAD_AXES.index("M_x")
    before = np.full((len(R.PHASES), 6), 1.0)
    before[pw, mx] = 400.0
    after = before.copy()
    after[pw, mx] -= 300.0
    after[pw, fy] += 460.0
    after[up, fy] += 170.0
    ee = SimpleNamespace(blocks=lambda y: (y, np.ones_like(y)))  # the series given as its block squares
    added, removed, where = BlockChange.of(ee, before, after).contradicted()
    assert (added, removed, where) == (630.0, 300.0, "powered_flight F_y")
    assert BlockChange.of(ee, after, before).contradicted()[:2] == (300.0, 630.0)  # undone: it removes what it added
    # judged over every phase: 2.1x what it removes is more than the margin; 1.2x is within it
    assert BlockChange.of(ee, before, after).contradicts(R.PHASES) == (True, 2.1, "powered_flight F_y")
    after[pw, fy] -= 270.0
    assert BlockChange.of(ee, before, after).contradicts(R.PHASES)[:2] == (False, pytest.approx(1.2))


def _block_problem(n: int = 40):
    """An equation error of one sample per row in every (phase, axis) block, n rows per block, built without trials:
    the rows' block ids, an empty residual and a column per candidate to be set by the test."""
    from rotochute_sim.analysis import residuals as R
    from rotochute_sim.analysis.discovery import equation_error as EE

    ee = EE.EquationError.__new__(EE.EquationError)
    ee.block_id = np.repeat(np.arange(len(R.PHASES) * 6), n)
    ee.y = np.zeros(len(ee.block_id))
    ee.cols = {}
    ee.balance = np.ones(len(ee.block_id))
    nb = len(R.PHASES) * 6
    ee.blocks = lambda y: (  # squares and sample counts per (phase, axis), as from trials
        np.bincount(ee.block_id, weights=y * y, minlength=nb).reshape(-1, 6),
        np.bincount(ee.block_id, minlength=nb).reshape(-1, 6).astype(float),
    )
    return ee, lambda phase, axis: ee.block_id == R.PHASES.index(phase) * 6 + R.LOAD_AXES.index(axis)


def test_loads_in_contact_do_not_count_against_an_effect_judged_on_flight():
    """An effect that adds 500 squared noise units on contact F_z and removes 200 on powered F_z contradicts the
    measured loads over all blocks, not over the flight phases (its loads in contact hang on the cushion geometry)."""
    from types import SimpleNamespace

    from rotochute_sim.analysis import residuals as R
    from rotochute_sim.analysis.discovery.equation_error import LOAD_JUDGED_PHASES, BlockChange

    ct, pw = R.PHASES.index("contact"), R.PHASES.index("powered_flight")
    fz = R.LOAD_AXES.index("F_z")
    before = np.full((len(R.PHASES), 6), 10.0)
    before[pw, fz] = 300.0
    after = before.copy()
    after[pw, fz] -= 200.0
    after[ct, fz] += 500.0
    ee = SimpleNamespace(blocks=lambda y: (y, np.ones_like(y)))
    assert BlockChange.of(ee, before, after).contradicted() == (500.0, 200.0, "contact F_z")
    change = BlockChange.of(ee, before, after)
    assert change.contradicted(LOAD_JUDGED_PHASES)[:2] == (0.0, 200.0)
    # the blocks where it removes residual: powered F_z alone, 200 of its 299 units above noise (one per sample)
    assert [(r["phase"], r["axis"], r["share"]) for r in change.rows(phases=LOAD_JUDGED_PHASES)] == [
        ("powered_flight", "F_z", round(200.0 / 299.0, 3))
    ]
    before[ct, fz] = 900.0  # now it removes 390 in contact too: a block the flight-judged rows leave out
    assert [r["phase"] for r in BlockChange.of(ee, before, after).rows()] == ["contact", "powered_flight"]
    assert [r["phase"] for r in BlockChange.of(ee, before, after).rows(phases=LOAD_JUDGED_PHASES)] == ["powered_flight"]


def test_a_load_in_contact_alone_is_told_from_one_in_flight_and_from_none():
    """A cushion load on contact F_z and M_x is one in contact alone (the flight blocks cannot judge it); a wind on
    powered F_z and coasting F_x is not; a load of zero size is not one at all."""
    from rotochute_sim.analysis.discovery import equation_error as EE

    ee, rows = _block_problem()
    rng = np.random.default_rng(3)
    for name, where in (
        ("wind", rows("powered_flight", "F_z") | rows("unpowered_flight", "F_x")),
        ("cushion", rows("contact", "F_z") | rows("contact", "M_x")),
    ):
        col = np.zeros((len(ee.y), 1))
        col[where, 0] = 1.0 + 0.1 * rng.normal(size=where.sum())
        ee.cols[name] = col
    ee.cols["cushion"][rows("powered_flight", "F_z"), 0] = 0.01  # a trace in flight, 0.005 % of its squares
    assert EE.judged_elsewhere(ee, "cushion", np.ones(1)) and not EE.judged_elsewhere(ee, "wind", np.ones(1))
    assert not EE.judged_elsewhere(ee, "cushion", np.zeros(1))


def test_an_effect_of_another_form_is_sought_where_a_constant_at_its_edge_acts():
    """A constant pushed to its range edge acts where its own loads are largest and where it removes most residual: a
    cushion damping in contact; a mass at rest, where the measured contact forces absorb its weight, and in powered
    flight, where it does its work. The effects screened in its place are those whose loads at their typical size
    lie mostly in such a phase: a foam in contact; not a wind in flight, one already shortlisted, one with more of
    its loads in flight, or a constant."""
    from rotochute_sim.analysis import residuals as R
    from rotochute_sim.analysis.discovery import equation_error as EE
    from rotochute_sim.analysis.discovery.candidates import Candidate, Term

    ee, rows = _block_problem()
    one = np.ones(1)

    def cand(name, kind, where, neutral=0.0, scale=1.0):
        col = np.zeros((len(ee.y), 1))
        for w, size in where:
            col[w, 0] = size
        ee.cols[name] = col
        return Candidate(name, kind, (name,), -10 * one, 10 * one, scale * one, neutral * one)

    contact, powered, rest = rows("contact", "F_z"), rows("powered_flight", "F_x"), rows("resting", "F_z")
    c1n = cand("contact.c1n", "parameter", [(contact, 1.0)], neutral=0.5)
    mass = cand("vehicle.mass", "parameter", [(powered, 1.0), (rest, 10.0)], neutral=0.091)
    foam = cand("foam", "effect", [(contact, 1.0), (rows("contact", "M_x"), 0.5), (powered, 0.01)], scale=1e6)
    wind = cand("wind", "effect", [(powered, 1.0)], scale=0.8)
    listed = cand("listed", "effect", [(contact, 1.0)])
    split = cand("split", "effect", [(contact, 0.9), (powered, 1.0)])  # more of it in flight
    k1n = cand("contact.k1n", "parameter", [(contact, 1.0)], neutral=200.0)
    pool = [foam, wind, listed, split, k1n]
    # the measured residual: 3 units in contact F_z, 2 in powered F_x; none at rest
    ee.y[contact], ee.y[powered] = 3.0, 2.0
    assert R.PHASES[EE.where_explained(ee, [Term(c1n, 3.5 * one)])] == "contact"
    assert R.PHASES[EE.where_explained(ee, [Term(mass, 2.091 * one)])] == "powered_flight"
    assert EE.main_phase(ee, "vehicle.mass", 2.0 * one)[0] == R.PHASES.index("resting")  # its loads' own place
    assert EE.where_explained(ee, [Term(c1n, 0.5 * one)]) == -1  # at its neutral value it removes nothing
    ct, pw = R.PHASES.index("contact"), R.PHASES.index("powered_flight")
    assert [e.name for e in EE.same_phase_effects(ee, {ct}, pool, {"listed"})] == ["foam"]
    assert [e.name for e in EE.same_phase_effects(ee, {pw}, pool, {"listed"})] == ["wind", "split"]
    assert EE.same_phase_effects(ee, set(), pool, set()) == []
    # a constant acts where its loads are and where it removes residual: the mass at rest and in powered flight
    assert EE.edge_phases(ee, [Term(mass, 2.091 * one)]) == {R.PHASES.index("resting"), pw}
    assert EE.edge_phases(ee, [Term(c1n, 3.5 * one)]) == {ct}
    assert EE.edge_phases(ee, [Term(c1n, 0.5 * one)]) == set()
    phase, share = EE.main_phase(ee, "foam", np.array([1e6]))
    assert phase == ct and share == pytest.approx(1.25 / (1.25 + 1e-4))


# ---- wording ----------------------------------------------------------------------------------------
def test_signature_says_falls_with_for_a_negative_correlation():
    from rotochute_sim.analysis.discovery.explain import Explanation
    from rotochute_sim.analysis.discovery.verdict import finding

    exp = Explanation([], {"rms_position_mm": 10.0, "rms_attitude_deg": 1.0}, {}, None, [], [], "", [], [], {})
    sig = {
        "phase": "powered_flight",
        "axis": "M_z",
        "axis_words": "yaw moment",
        "share": 0.6,
        "grows_with": "rotor speed",
        "correlation": -0.31,
        "mean": -2e-4,
        "rms": 3e-4,
        "unit": "N m",
        "floor_rms": 5e-5,
    }
    text = finding(exp, sig)
    assert "falls with rotor speed (correlation -0.31)" in text
    assert "rms 0.0003 N m against a noise floor of 5e-05 N m (6.0x)" in text, text
    assert "No candidate explains the residual" in text
    sig["correlation"] = 0.4
    assert "grows with rotor speed" in finding(exp, sig)


def test_an_effect_taken_in_the_place_of_a_constant_at_its_edge_says_so():
    """The verdict and the JSON name the constant an effect replaced, its value and its plausible range, and an effect
    heard by the motion (off the shortlist of loads) as such."""
    from rotochute_sim.analysis.discovery.candidates import effect_candidate
    from rotochute_sim.analysis.discovery.explain import Explanation, Step
    from rotochute_sim.analysis.discovery.verdict import finding

    err = {"rms_position_mm": 58.6, "rms_attitude_deg": 3.0}
    edge = {"name": "contact.c1n", "value": 0.1, "range": [0.1, 2.0]}
    foam = Step(
        effect_candidate(lib.HardeningCushion), {"k3": 1.7e6}, {"k3": 2e5}, err, err, 0.06, 3, 3, instead_of=edge
    )
    exp = Explanation([foam], {"rms_position_mm": 62.2, "rms_attitude_deg": 3.0}, {}, None, [], [], "", [], [], {})
    text = finding(exp, None)
    assert (
        "taken in the place of contact.c1n, which the data pushed to the edge of its plausible range (0.1 of 0.1 to 2)"
        in text
    )
    assert exp.to_dict()["explanation"][0]["instead_of"] == edge
    foam.instead_of = {}
    assert "in the place of" not in finding(exp, None)
    assert exp.to_dict()["explanation"][0]["found_by"] == "loads" and "heard by the motion" not in finding(exp, None)
    foam.found_by = "motion"  # off the shortlist of loads, its replay at its typical size paid
    assert exp.to_dict()["explanation"][0]["found_by"] == "motion"
    assert "off the shortlist of loads (its loads at the measured pose say little of it), heard by the motion" in (
        finding(exp, None)
    )
    block = {"share": 0.01, "axis": "M_z", "phase": "contact", "snr_before": 1.3, "snr_after": 1.3}
    foam.blocks = [block]  # 1 % of its best block: not given as a share of what its loads explain
    assert "it explains little of the residual loads" in finding(exp, None) and "1% of" not in finding(exp, None)
    foam.blocks = [dict(block, share=0.3)]
    assert "it explains 30% of the residual above noise on M_z" in finding(exp, None)
    foam.found_by, foam.blocks = "loads", [block]  # found by its loads, yet 1 % of its best block: the same words
    assert "it explains little of the residual loads" in finding(exp, None) and "1% of" not in finding(exp, None)
    foam.blocks = []
    assert "it explains no block of the residual in particular" in finding(exp, None)
    assert (
        text.startswith("The shipped model misses the motion by 62.2 mm") and "\nThe model most likely lacks:" in text
    )


def test_one_trial_says_nothing_was_held_out():
    """With one trial the held-out errors are the fitted ones: the verdict, the JSON and the report's steps say
    nothing was held out instead of printing them as a check (and no leave-one-out folds)."""
    from types import SimpleNamespace

    from rotochute_sim.analysis.discovery.candidates import effect_candidate
    from rotochute_sim.analysis.discovery.explain import Explanation, Step
    from rotochute_sim.analysis.discovery.verdict import finding
    from rotochute_sim.reports.adapters import diagnosis_view

    err = {"rms_position_mm": 58.6, "rms_attitude_deg": 3.0}
    before = {"rms_position_mm": 62.2, "rms_attitude_deg": 3.0}
    step = Step(effect_candidate(lib.ClimbInflow), {"k": 0.12}, {"k": 0.02}, err, err, 0.06, 1, 1)
    one = Explanation([step], before, before, None, [], [], "", [], [], {}, trials=1)
    three = Explanation([step], before, before, None, [], [], "", [], [], {}, trials=3)
    text1, text3 = finding(one, None), finding(three, None)
    assert "held out 58.6" not in text1 and "leave-one-out" not in text1, text1
    assert "One trial: nothing could be held out of the fits" in text1
    assert "held out 58.6 mm" in text3 and "leave-one-out folds" in text3 and "One trial" not in text3
    assert one.to_dict()["held_out"] is False and three.to_dict()["held_out"] is True
    assert one.to_dict()["trials"] == 1
    # what diagnosis_view reads of a Diagnosis
    d1 = SimpleNamespace(before=before, candidates=[], best=None, verdict="", where=[], explanation=one)
    d3 = SimpleNamespace(before=before, candidates=[], best=None, verdict="", where=[], explanation=three)
    assert diagnosis_view(d1).steps[-1].held_out == {}
    assert diagnosis_view(d3).steps[-1].held_out == {"every term refitted": (58.6, 3.0)}
    alone = dataclasses.replace(step, heldout_alone={"rms_position_mm": 57.0, "rms_attitude_deg": 2.9})
    d3a = SimpleNamespace(**{**vars(d3), "explanation": dataclasses.replace(three, steps=[alone])})
    assert diagnosis_view(d3a).steps[-1].held_out == {
        "every term refitted": (58.6, 3.0),
        "it alone refitted": (57.0, 2.9),
    }
    assert diagnosis_view(d3).steps[-1].detail == "k = 0.12 s/m"  # in the unit the effect declares (units)
    heard = dataclasses.replace(step, found_by="motion")  # off the shortlist of loads: the report's step says so
    d3h = SimpleNamespace(**{**vars(d3), "explanation": dataclasses.replace(three, steps=[heard])})
    assert diagnosis_view(d3h).steps[-1].detail == "k = 0.12 s/m (heard by the motion)"


def test_the_verdict_names_the_files_that_changed_the_model(tmp_path):
    """diagnose --params cal.yaml speaks of the model with cal.yaml, not of the shipped one."""
    from rotochute_sim.analysis.discovery.explain import Explanation
    from rotochute_sim.analysis.discovery.verdict import finding
    from rotochute_sim.model.params import load_params

    exp = Explanation([], {"rms_position_mm": 10.0, "rms_attitude_deg": 1.0}, {}, None, [], [], "", [], [], {})
    assert finding(exp, None, load_params()).startswith("The shipped model misses")
    cal = tmp_path / "cal.yaml"
    cal.write_text("rotor:\n  motor_tau_up: 0.3\n")
    assert finding(exp, None, load_params([cal])).startswith(f"The model with {cal} misses")
    assert finding(exp, None, load_params(sets=["contact.mu=2.5"])).startswith(
        "The model with --set contact.mu=2.5 misses"
    )


def test_the_verdict_says_how_to_plan_the_flight_that_tells_a_confounded_pair_apart():
    """Each confounded pair gets the plan command that would tell it apart, which rotochute plan accepts as printed."""
    import argparse

    from rotochute_sim.analysis.discovery.explain import Explanation
    from rotochute_sim.analysis.discovery.verdict import finding
    from rotochute_sim.cli import plan

    pairs = [["vehicle.rotor_lag_tau", "rotor_drag"], ["rotor.thrust_lin+rotor.thrust_quad", "climb_inflow"]]
    before = {"rms_position_mm": 10.0, "rms_attitude_deg": 1.0}
    exp = Explanation([], before, {}, None, pairs, [], "", [], [], {})
    lines = [x for x in finding(exp, None).splitlines() if x.startswith("Try: rotochute plan")]
    parser = argparse.ArgumentParser()
    plan.configure_parser(parser)
    assert [parser.parse_args(x.split("rotochute plan ", 1)[1].split()).between for x in lines] == pairs
    assert not [x for x in finding(dataclasses.replace(exp, confounded=[]), None).splitlines() if "plan" in x]


def test_the_verdict_says_how_to_fit_the_whole_explanation_from_its_values():
    """With constants and effects in the explanation, one `rotochute fit` line fits them all jointly, each starting
    at the explanation's value: parsed by fit's own options, it builds the model with the constants set (file units
    -> SI) and the effects at their values; with constants alone it is the calibrate line."""
    import argparse

    from rotochute_sim.analysis.discovery.candidates import effect_candidate, parameter_candidate
    from rotochute_sim.analysis.discovery.explain import Explanation, Step
    from rotochute_sim.analysis.discovery.verdict import finding
    from rotochute_sim.cli import fit as fit_cli
    from rotochute_sim.effects.loader import load_effect

    m = build_model()
    err = {"rms_position_mm": 30.0, "rms_attitude_deg": 2.0}
    cg = Step(
        parameter_candidate("vehicle.cg_F[2]", m), {"vehicle.cg_F[2]": 0.2021}, {"vehicle.cg_F[2]": 1e-3}, err, err, 0.1
    )
    tilt = {"tilt_x": 0.0191, "tilt_y": -0.012}
    mis = Step(effect_candidate(lib.ThrustMisalignment), tilt, {"tilt_x": 1e-3, "tilt_y": 1e-3}, err, err, 0.1)
    exp = Explanation([cg, mis], {"rms_position_mm": 50.0, "rms_attitude_deg": 2.0}, {}, None, [], [], "", [], [], {})
    (line,) = [x for x in finding(exp, None).splitlines() if x.startswith("Try: rotochute fit")]
    assert "calibrate" not in finding(exp, None)
    parser = argparse.ArgumentParser()
    fit_cli.configure_parser(parser)
    args = parser.parse_args(["T1"] + line.split("rotochute fit TRIAL ... ", 1)[1].split())
    assert args.free == ["vehicle.cg_F[2]"] and args.out == "fitted.yaml"
    assert get_param(build_model(sets=args.set).params, "vehicle.cg_F[2]") == pytest.approx(0.2021, rel=1e-9)
    assert load_effect(args.effect[0]).p == pytest.approx(tilt)
    alone = dataclasses.replace(exp, steps=[cg])
    assert "Try: rotochute calibrate TRIAL ... --free vehicle.cg_F[2] --out cal.yaml" in finding(alone, None)
    assert "Try: rotochute fit" not in finding(alone, None)


# ---- the whole search on data the model did not make ------------------------------------------------
def _world_specs():
    from rotochute_sim.worlds.trialsets import STANDARD, TrialSpec

    def hop(rpm, psi, width, dur):
        return TrialSpec(f"hop-{rpm:.0f}rpm", ((0.0, 0.0, psi), (0.3, rpm, psi), (0.3 + width, 0.0, psi)), dur)

    drop = STANDARD[0]
    # short trials: a drop that settles, and two hops (2540 rpm, psi 180 deg; 3200 rpm, psi -90 deg) to rest
    return (
        TrialSpec(drop.name, drop.commands, 2.0, drop.init),
        hop(2540.0, 180.0, 1.0, 3.5),
        hop(3200.0, -90.0, 1.0, 3.5),
    )


#: effects a mismatch-world trial may fairly be blamed on though the world lacks them: they stand in for a
#: difference of form the world has (its cushion profile and contact law stiffen differently)
FAIR_STAND_INS = {"hardening_cushion"}


@functools.cache
def world_trial_paths(effects: str | None, standard: bool = False, world: str = "mismatch") -> list[Path]:
    """The trial directories of world_trials (made once, cached on disk)."""
    from rotochute_sim.worlds.trialsets import STANDARD, standard_trials

    spec = world if not effects else f"{world}:" + ",".join(effects.split(","))
    name = (effects or "none") + ("-standard" * standard)
    out = (
        Path(tempfile.gettempdir()) / "rotochute-test-discovery" / (name if world == "mismatch" else f"{world}-{name}")
    )
    return standard_trials(spec, out, specs=STANDARD if standard else _world_specs())


def world_trials(effects: str | None, standard: bool = False, world: str = "mismatch") -> tuple:
    """The short trials of a world (params/worlds) with hidden effects ("a,b" at their typical sizes), cached on
    disk; ``standard``: the issue's set instead (a drop and three hops, worlds.trialsets.STANDARD)."""
    from rotochute_sim.trials.load import load_trial

    return tuple(load_trial(p) for p in world_trial_paths(effects, standard, world))


def _variant(world: str, sets: tuple[str, ...]) -> str:
    """The part of a shared result's key naming another world or model settings (empty for the suite's own)."""
    return (f" {world}" if world != "mismatch" else "") + (f" {' '.join(sets)}" if sets else "")


@functools.cache
def calibration(world: str = "mismatch", sets: tuple[str, ...] = ()):
    """rotochute calibrate (its defaults) of the shipped model (with ``sets``) on the world without a hidden effect."""
    from rotochute_sim.analysis.calibrate import calibrate

    make = lambda: calibrate(world_trials(None, world=world), build_model(sets=sets), quiet=True)  # noqa: E731
    return once_per_run("calibration" + _variant(world, sets), make)


@functools.cache
def calibrated(world: str = "mismatch", sets: tuple[str, ...] = ()) -> str:
    """The overlay of ``calibration(world, sets)``, written once per test process."""
    import hashlib

    tag = f"-{hashlib.sha1(repr(sets).encode()).hexdigest()[:8]}" if sets else ""
    path = Path(tempfile.gettempdir()) / "rotochute-test-discovery" / f"cal-{world}{tag}-{os.getpid()}.yaml"
    calibration(world, sets).write(path, build_model(sets=sets).params)
    return str(path)


def diagnosed_calibrated(trials, world: str = "mismatch", sets: tuple[str, ...] = ()):
    """diagnose as a user runs it after calibrate: the model with the world's calibration overlay, the overlay handed
    on as the calibration (its covariance a prior where the trials are others: discovery.prior)."""
    import rotochute_sim as rs

    cal = calibrated(world, sets)
    return rs.diagnose(build_model(overlays=[cal], sets=sets), list(trials), calibration=[cal])


@functools.cache
def explained(
    effects: str | None,
    calibrate_first: bool = True,
    standard: bool = False,
    world: str = "mismatch",
    sets: tuple[str, ...] = (),
):
    """diagnose of a world's trials with the shipped model (with ``sets``; or the one calibrated on that world)."""
    from rotochute_sim.analysis import diagnose as D

    def make():
        if calibrate_first:
            return diagnosed_calibrated(world_trials(effects, standard, world), world, sets)
        return D.diagnose(world_trials(effects, standard, world), build_model(sets=sets), quiet=True)

    return once_per_run(f"explained {effects} {calibrate_first} {standard}" + _variant(world, sets), make)


def _combined(e: dict) -> float:
    """An error summary's position and attitude as one figure (mm, 10 mm per deg), as the output error counts them."""
    return math.hypot(e["rms_position_mm"], 10.0 * e["rms_attitude_deg"])


def _names(d) -> list[str]:
    return [s.candidate.name for s in d.explanation.steps]


def _summary(d) -> str:
    from rotochute_sim.analysis import diagnose as D

    return D.format_text(d)


@pytest.mark.slow
def test_mismatch_alone_blames_no_missing_physics():
    d = explained(None, calibrate_first=False)
    effects = [s.candidate.name for s in d.explanation.steps if s.candidate.kind == "effect"]
    assert set(effects) <= FAIR_STAND_INS, _summary(d)
    assert d.best is None or d.best in FAIR_STAND_INS, _summary(d)


@pytest.mark.slow
def test_explanation_halves_the_shipped_models_error():
    d = explained(None, calibrate_first=False)
    assert d.explanation.steps, _summary(d)
    before, after = d.explanation.before, d.explanation.steps[-1].error_after
    cost = lambda e: math.hypot(e["weighted_position_mm"], 10.0 * e["weighted_attitude_deg"])  # noqa: E731
    assert cost(after) <= 0.5 * cost(before), _summary(d)
    assert after["rms_position_mm"] < before["rms_position_mm"], _summary(d)


#: measured on the calibrated model: what the explanation named instead, or how it missed (strict: a fix shows)
NOT_YET_FOUND = {
    "rotor_drag": "vehicle.rotor_lag_tau in its place, named confounded with rotor_drag (2026-12-24 09:30, the "
    "issue's four trials): with the mass centre calibrated the explanation is contact.c1n, cg_F[2] and the rotor "
    "lag (108.5 -> 42.1 mm); rotor_drag screens at c_h 2.7e-4 (39 % explained, 0.5 % of the error). Found while "
    "calibrate left the mass centre to diagnose; on two hops it is found (c_h 1.85e-4), and with the flight the "
    "planner proposes for the pair (test_the_flight_planned_for_a_confounded_pair_finds_the_rotor_drag)",
    "hardening_cushion": "found at k3 1.21e6 (1.2e6 hidden; 102.3 -> 91.3 mm, 2026-12-24 20:20), heard by the motion "
    "at the search's last step, then contact.mu; but on the world without it the search takes the foam at 1.63e6 as "
    "the fair stand-in for that world's own stiffening foam (and contact.k1n at its floor): what the hidden foam adds "
    "beyond that is negative. Before the last step's hearing nothing was named (its loads act in contact, rank 21 "
    "of 30). With two 1.8 m drops added it is found (test_a_cushion_hardening_is_found_where_high_drops_compress_the_foam). "
    "Since the fits stop where the values do (2026-12-25 02:30, optimize.fit in units of each value's scale) found "
    "on the machine of 2026-12-25 at k3 1.06e6 beside contact.mu, the world without it blaming contact.c1n alone; "
    "not yet confirmed on another machine",
}
#: of those, found on some machines and not on others: the world's trials differ in their last bits between
#: processors (numba and numpy pick their libm and vector paths by CPU) and a landing's chaos carries that into the
#: search's path; make test-open reports such an effect either way (a non-strict xfail) and the suite leaves it out
#: (rotor_drag on the issue's four trials: not found on the machine of 2026-12-24 09:30, found on that of 2026-12-25
#: 00:00, an AMD EPYC whose calibration of the world without an effect lands elsewhere: make test-open's XPASS)
FOUND_ON_SOME_MACHINES: set[str] = {"rotor_drag", "hardening_cushion"}
#: effects judged on the issue's set of a drop and three hops: on the short set (two hops) rotor_drag alone cuts
#: 133.7 -> 121.4 mm, but fitted on one hop it raises the other's error (held out 144.3 mm): a fold that holds a
#: hop out has one hop left to learn an in-plane drag from (measured 2026-12-15 16:00)
NEEDS_THREE_HOPS = {"rotor_drag"}


#: RUN_OPEN (shared_runs; ``make test-open``) runs the effects not yet found as strict xfails (a fix shows); the
#: suite skips them, to stay within its time (each is a whole search that is known to miss)


def _open(name: str):
    """The mark of an effect not yet found: an xfail when open issues are run (strict unless some machines find
    it), else a skip saying so."""
    if RUN_OPEN:
        return pytest.mark.xfail(strict=name not in FOUND_ON_SOME_MACHINES, reason=NOT_YET_FOUND[name])
    return pytest.mark.skip(reason=f"not yet found (make test-open runs it as an xfail): {NOT_YET_FOUND[name]}")


@pytest.mark.slow
@pytest.mark.parametrize(
    "effect",
    [pytest.param(n, marks=_open(n)) if n in NOT_YET_FOUND else n for n in sorted(c.name for c in lib.LIBRARY)],
)
def test_each_hidden_effect_is_in_the_explanation(effect):
    _found_at_its_size(effect, explained(effect, standard=effect in NEEDS_THREE_HOPS), lambda: explained(None))


#: effects hidden at another than their typical size (half, twice), found at that size: measured 2026-12-24 on the
#: short trials, calibrated model: climb_inflow k 0.064 for 0.075, yaw_torque c_q 5.1e-10 for 1e-9 (missed until the
#: balanced error weighed each block as one unit: it cut 0.6 %), rotor_drag c_h 3.6e-4 for 4e-4, battery_sag r_int
#: 0.045 for 0.04; make test-open runs the first two (the suite has no time for them: 50-60 s each)
OTHER_SIZES = {"climb_inflow": {"k": 0.075}, "yaw_torque": {"c_q": 1e-9}}
#: of those, missed since the fits stop where the values do (2026-12-25 02:30): found before at c_q 5.1e-10; now the
#: calibrated model's explanation is contact.k1n and a foam in its place, and the yaw torque cuts the error by just
#: under the 1.5 % a step asks (balanced: not at all); a non-strict xfail, as the search's path decides it
OTHER_SIZES_MISSED = {
    "yaw_torque": "not named since 2026-12-25 02:30 (the fits' stop): contact.k1n, then hardening_cushion in its "
    "place; the yaw torque's best cut 1.5 % by size, under the step's bar, 0.0 % balanced (found before at 5.1e-10)"
}


@pytest.mark.slow
@pytest.mark.skipif(not RUN_OPEN, reason="a whole search for each effect: make test-open runs it")
@pytest.mark.parametrize(
    "effect",
    [
        pytest.param(n, marks=pytest.mark.xfail(strict=False, reason=OTHER_SIZES_MISSED[n]))
        if n in OTHER_SIZES_MISSED
        else n
        for n in sorted(OTHER_SIZES)
    ],
)
def test_an_effect_hidden_at_half_its_typical_size_is_found_at_that_size(effect):
    hidden = OTHER_SIZES[effect]
    spec = effect + ":" + ",".join(f"{k}={v:g}" for k, v in hidden.items())
    _found_at_its_size(effect, explained(spec), lambda: explained(None), hidden)


#: two drops from the menu's top height (params/plan.yaml drop_altitude), level and rolled 25 deg: the 1.2 m drop
#: leaves the foam too little compressed for a cubic hardening to show (2026-12-24: 50.8 -> 52.1 mm)
HIGH_DROPS = tuple(
    TrialSpec(
        f"drop-1.8m-roll{r:.0f}",
        ((0.0, 0.0, 180.0),),
        2.0,
        (("altitude", 1.8), ("roll", math.radians(r)), ("pitch", math.radians(-1.0))),
    )
    for r in (0.0, 25.0)
)


@pytest.mark.slow
@pytest.mark.skipif(not RUN_OPEN, reason="a whole search on five trials for each world: make test-open runs it")
@pytest.mark.xfail(
    strict=False,
    reason="found on the machine of 2026-12-24 (k3 1.28e6); on that of 2026-12-25 nothing is named on the five trials "
    "(the code before session 23, c0da63a, alike): the calibration of the world without an effect lands elsewhere; "
    "found there too since the fits stop where the values do (2026-12-25 02:30, make test-open's XPASS)",
)
def test_a_cushion_hardening_is_found_where_high_drops_compress_the_foam():
    """The hardening the short trials miss (NOT_YET_FOUND) is found at its size once two 1.8 m drops are flown too,
    and the same trials of the world without it blame no missing physics but a fair stand-in. Measured 2026-12-24:
    k3 1.28e6 (the world's 1.2e6) chosen in 5 of 5 folds, beside contact.c1n and k1n; without it contact.c1n alone.
    The planner's `--identify hardening_cushion.k3 contact.k1n` ranks 1.8 m drops first too, but rolled 25 and
    pitched 15 deg: flown twice, those tumble and nothing is found (80 mm left, only contact.c1n)."""
    from rotochute_sim.trials.load import load_trial
    from rotochute_sim.worlds.trialsets import standard_trials

    def search(effects):
        spec = "mismatch" if effects is None else f"mismatch:{effects}"
        out = Path(tempfile.gettempdir()) / "rotochute-test-discovery" / f"{effects or 'none'}-high-drops"
        trials = [load_trial(p) for p in standard_trials(spec, out, specs=_world_specs() + HIGH_DROPS)]
        return diagnosed_calibrated(trials)

    alone = functools.cache(lambda: search(None))
    _found_at_its_size("hardening_cushion", search("hardening_cushion"), alone)
    effects = {s.candidate.name for s in alone().explanation.steps if s.candidate.kind == "effect"}
    assert effects <= FAIR_STAND_INS, _summary(alone())


@pytest.mark.slow
@pytest.mark.skipif(not RUN_OPEN, reason="two whole searches and a plan on the issue's trials: make test-open runs it")
def test_the_flight_planned_for_a_confounded_pair_finds_the_rotor_drag():
    """What to fly next where the issue's four trials leave the rotor drag unfound (NOT_YET_FOUND): diagnose names
    the rotor lag confounded with rotor_drag, `rotochute plan --between` the pair proposes a flight, flown in the
    same world and added the rotor drag is found at its size and the pair no longer confounded. Measured
    2026-12-24: a 2800 rpm, 1.3 s hop at psi 0 (the markers part by up to 283 mm coasting, against a 105 mm floor);
    then c_h 2.58e-4 in 5 of 5 folds."""
    import json
    import subprocess
    import sys

    from rotochute_sim.trials.commands import read_commands
    from rotochute_sim.worlds.mismatch import MismatchWorld, simulate_trial

    d0 = explained("rotor_drag", standard=True)
    pair = next((p for p in d0.explanation.confounded if "rotor_drag" in p), None)
    if "rotor_drag" in _names(d0) or not pair:  # found on some machines (FOUND_ON_SOME_MACHINES): no tie to plan for
        pytest.skip("on this machine the four trials find rotor_drag by themselves: " + _summary(d0)[:300])
    paths = world_trial_paths("rotor_drag", standard=True)  # the files explained() read
    out = Path(tempfile.gettempdir()) / "rotochute-test-discovery" / f"rotor-drag-plan-{os.getpid()}"
    r = subprocess.run(
        [sys.executable, "-m", "rotochute_sim.cli", "plan", *map(str, paths), "--params", calibrated()]
        + ["--between", *pair, "--budget", "1", "--json", "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    best = json.loads(r.stdout)["trials"][0]
    init = best["init"] and {
        "altitude": best["init"]["altitude_m"],
        "roll": math.radians(best["init"]["roll_deg"]),
        "pitch": math.radians(best["init"]["pitch_deg"]),
    }
    world = MismatchWorld.from_spec("mismatch:rotor_drag", seed=2)
    new = simulate_trial(
        read_commands(out / "commands.csv"), init=init, world=world, seed=7, duration=best["duration_s"], name="planned"
    )
    d1 = diagnosed_calibrated([*world_trials("rotor_drag", standard=True), new])
    _found_at_its_size("rotor_drag", d1, lambda: None)
    assert frozenset(pair) not in {frozenset(p) for p in d1.explanation.confounded}, _summary(d1)


def _found_at_its_size(effect: str, d, alone, hidden: dict[str, float] | None = None) -> None:
    """The effect is in d's explanation with the right sign and order of magnitude of ``hidden`` (default: its
    typical size; the world's physics is its own); a fair stand-in is judged by what it adds beyond its value in
    ``alone()`` (the world without the effect)."""
    assert effect in _names(d), _summary(d)
    step = next(s for s in d.explanation.steps if s.candidate.name == effect)
    typ = hidden or next(c for c in lib.LIBRARY if c.name == effect).typical
    found = dict(step.params)
    if effect in FAIR_STAND_INS:  # it may stand in for the world's own physics too: what the hidden effect adds
        before = next((s for s in alone().explanation.steps if s.candidate.name == effect), None)
        if before is not None:  # beyond the world without it is what was found of it
            found = {k: v - before.params[k] for k, v in found.items()}
    for k, v in typ.items():
        assert found[k] * v > 0 and 0.3 * abs(v) < abs(found[k]) < 3.0 * abs(v), (k, step.params, found, v)


#: the other builds (params/worlds: the same forms as the mismatch world, other components and a mismatch of another
#: pattern), each measured on the model calibrated on it: what the explanation named instead. The third build was
#: written after the search's rules were set on the other two (2026-12-24 18:05), to judge them on a pattern no rule
#: was tuned on: there the first searches found six of the seven effects at their sizes and blamed nothing without a
#: hidden effect (the README's table)
OTHER_BUILDS_NOT_YET_FOUND: dict[str, dict[str, str]] = {
    "second_build": {},
    # hardening_cushion, missed here until the search's last step heard the effects off its shortlist by the motion
    # (2026-12-24 20:25: k3 1.95e6, 104.2 -> 98.9 mm; before, nothing named at 64.4 mm), was found on the machines of
    # 2026-12-24 and 2026-12-25 until the fits stopped where the values do (2026-12-25 02:30). So was the shaft tilt,
    # then taken at 0.0667, 0.0213 rad beside the mass centre moved by 21 and 16 of its calibrated sigma (the two
    # trade); held to the calibration as prior (discovery.prior, 2026-12-25 05:10) it is found at 0.0151, -0.0122
    "third_build": {
        "hardening_cushion": "taken at k3 1.21e6 beside vehicle.inertia_diag[1] (74.8 -> 66.9 mm), but the world "
        "without it now takes the foam at 1.01e6 as its fair stand-in (with contact.k1n): 2.0e5 beyond it, under "
        "the 30 % of 1.2e6 asked (found before: 1.95e6, the world without it blaming nothing)",
    },
}
OTHER_BUILDS = tuple(OTHER_BUILDS_NOT_YET_FOUND)
#: found on some machines and not on others (as FOUND_ON_SOME_MACHINES: the trials' last bits, then a landing's chaos,
#: and here the calibration of the world without an effect: 40.1 mm on the machine of 2026-12-24 09:35, 65.0 mm with
#: contact.k1n at the top of its range on that of 2026-12-25, the same code at c0da63a included): non-strict xfails
OTHER_BUILDS_ON_SOME_MACHINES = {
    "second_build": {
        "hardening_cushion": "not found on the machine of 2026-12-24 08:55 (contact.mu instead, 62.8 -> 61.3 mm fitted "
        "but not held out, so not taken: this world's foam is linear and softer than the model's; hardening_cushion "
        "screened at k3 -1.7e5, softening), found on that of 2026-12-25 00:00 (make test-open's XPASS); there not "
        "again since the calibration converged (2026-12-25 02:30: contact.k1n alone)",
        "battery_sag": "found on the machine of 2026-12-24 09:35 (r_int 0.089), not on that of 2026-12-25 00:05: the "
        "thrust curve named confounded with battery_sag, beside contact.k1n and a foam of 6.1e6 in its place; found "
        "there again (0.0885) once the calibration converged (2026-12-25 02:30: 65.0 -> 25.2 mm without an effect)",
    },
}


def _other_build_open(world: str, name: str):
    """Another world's searches run with the open issues (make test-open); the suite has no time for them."""
    if not RUN_OPEN:
        return pytest.mark.skip(reason="the other builds' searches run with make test-open")
    if name in OTHER_BUILDS_ON_SOME_MACHINES.get(world, {}):
        return pytest.mark.xfail(strict=False, reason=OTHER_BUILDS_ON_SOME_MACHINES[world][name])
    if name in OTHER_BUILDS_NOT_YET_FOUND[world]:
        return pytest.mark.xfail(strict=True, reason=OTHER_BUILDS_NOT_YET_FOUND[world][name])
    return ()


@pytest.mark.slow
@pytest.mark.parametrize(
    "world, effect",
    [
        pytest.param(w, n, marks=_other_build_open(w, n), id=f"{w}-{n}")
        for w in OTHER_BUILDS
        for n in sorted(c.name for c in lib.LIBRARY)
    ],
)
def test_each_hidden_effect_is_found_in_another_build(world, effect):
    _found_at_its_size(effect, explained(effect, world=world), lambda: explained(None, world=world))


@pytest.mark.slow
@pytest.mark.skipif(not RUN_OPEN, reason="the second build's searches run with make test-open")
def test_another_builds_yaw_torque_is_found_with_the_inertial_rotor_lag():
    """As printed, Eqs. 15-16 tilt the rotor when a tilted body turns, which the second build's rotor does not: with
    the lag held in inertial space (vehicle.rotor_lag_inertial=1, calibrated anew) its yaw torque is found, and its
    mismatch alone still blames nothing but a fair stand-in (FAIR_STAND_INS)."""
    inertial = ("vehicle.rotor_lag_inertial=1",)
    _found_at_its_size(
        "yaw_torque",
        explained("yaw_torque", world="second_build", sets=inertial),
        lambda: explained(None, world="second_build", sets=inertial),
    )
    alone = explained(None, world="second_build", sets=inertial)
    effects = {s.candidate.name for s in alone.explanation.steps if s.candidate.kind == "effect"}
    assert effects <= FAIR_STAND_INS, _summary(alone)  # its foam, linear and softer, may stand in as a hardening


@pytest.mark.slow
@pytest.mark.skipif(not RUN_OPEN, reason="the other builds' searches run with make test-open")
@pytest.mark.parametrize("world", OTHER_BUILDS)
def test_another_builds_mismatch_alone_blames_no_missing_physics(world):
    d = explained(None, world=world)
    effects = [s.candidate.name for s in d.explanation.steps if s.candidate.kind == "effect"]
    assert set(effects) <= FAIR_STAND_INS, _summary(d)
    # the error as the search judges it, position and attitude (10 mm per deg), where it named something: on the
    # second build the fair stand-ins trade a little position for attitude (2026-12-24: 35.8 -> 37.4 mm, 8.1 -> 5.2
    # deg); the third build names nothing
    if d.explanation.steps:
        before, after = d.explanation.before, d.explanation.steps[-1].error_after
        assert _combined(after) < _combined(before), _summary(d)


@pytest.mark.slow
def test_two_hidden_effects_are_both_found():
    d = explained("climb_inflow,yaw_torque")
    assert {"climb_inflow", "yaw_torque"} <= set(_names(d)), _summary(d)
    doc = d.to_json()
    assert [e["name"] for e in doc["explanation"]] == _names(d)
    assert doc["best"] in ("climb_inflow", "yaw_torque")
    for e in doc["explanation"]:
        assert {"name", "kind", "params", "sigma", "error_after", "heldout_after"} <= set(e)
        assert e["kind"] in ("effect", "parameter")
    assert isinstance(doc["confounded"], list)
    assert doc["held_out"] is True and "One trial" not in doc["verdict"]  # three trials: one held out at a time
    # each term's values are the whole explanation's joint fit (what the model needs together), each step's own
    # kept beside them; the last term's are the same, the first's moved as later terms took up part of its work
    final = {t.candidate.name: t.as_dict() for t in d.explanation.final.terms}
    assert all(e["params"] == final[e["name"]] for e in doc["explanation"])
    assert doc["explanation"][-1]["params_at_step"] == doc["explanation"][-1]["params"]
    assert doc["explanation"][0]["params_at_step"] != doc["explanation"][0]["params"]


@pytest.mark.slow
@pytest.mark.skipif(not RUN_OPEN, reason="the other builds' searches run with make test-open")
@pytest.mark.parametrize("world", OTHER_BUILDS)
def test_two_hidden_effects_are_both_found_in_another_build(world):
    """A climb inflow and an in-plane rotor drag hidden at once in each other build: both in the explanation, each at
    its size. Measured 2026-12-24 23:20 on the third build (never tried there before): climb_inflow k 0.107,
    rotor_drag c_h 1.9e-4, beside vehicle.mass (confounded with the climb inflow) and the foam's fair stand-in."""
    d = explained("climb_inflow,rotor_drag", world=world)
    for effect in ("climb_inflow", "rotor_drag"):
        _found_at_its_size(effect, d, lambda: explained(None, world=world))


@pytest.mark.slow
def test_explanation_lowers_the_error_on_a_trial_it_never_saw():
    _lowers_the_error_on_the_unseen_trial(world_trials("yaw_torque"))


def _lowers_the_error_on_the_unseen_trial(trials) -> None:
    """The shipped model's explanation found on the first two trials lowers the combined error (mm, 10 mm per
    deg) of the third, which it never saw."""
    from rotochute_sim.analysis import diagnose as D
    from rotochute_sim.analysis.discovery.candidates import build
    from rotochute_sim.analysis.replay import replay

    seen, unseen = trials[:2], trials[2]
    model = build_model()
    d = D.diagnose(seen, model, quiet=True)
    assert d.explanation.final is not None, _summary(d)
    m2 = build(model, d.explanation.final.terms)
    before, after = replay(model, unseen, d.restart), replay(m2, unseen, d.restart)
    e0, e1 = before.position_error["all"].rms, after.position_error["all"].rms
    a0, a1 = before.attitude_error["all"].rms, after.attitude_error["all"].rms
    assert math.hypot(e1, 10 * a1) < math.hypot(e0, 10 * a0), (e0, e1, a0, a1, _summary(d))


@pytest.mark.slow
@pytest.mark.skipif(not RUN_OPEN, reason="the second build's searches run with make test-open")
def test_another_builds_explanation_lowers_the_error_on_a_trial_it_never_saw():
    _lowers_the_error_on_the_unseen_trial(world_trials("climb_inflow", world="second_build"))


@pytest.mark.slow
def test_calibration_moves_constants_within_their_ranges_and_lowers_the_error(tmp_path):
    import yaml

    m = build_model()
    cal = calibration()  # the calibration the calibrated model of the tests above is built on
    for k in cal.names:
        lo, hi = cal.ranges[k]
        assert lo <= cal.values[k] <= hi
        assert cal.sigma[k] >= 0

    assert _combined(cal.after) < _combined(cal.before), cal.text()
    assert any(c["verdict"] == "identified" for c in cal.combinations), cal.text()
    path = tmp_path / "cal.yaml"
    cal.write(path, m.params)
    doc = yaml.safe_load(path.read_text())
    assert set(doc) - {"covariance"} <= {"rotor", "vehicle", "contact"}
    assert sorted(doc["covariance"]["params"]) == sorted(cal.names)  # what a sweep's Monte Carlo draws from
    m2 = build_model(overlays=[path])
    for k in cal.names:
        assert get_param(m2.params, k) == pytest.approx(cal.values[k], rel=1e-6)
