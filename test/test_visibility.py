"""What the trials could have shown (discovery.visibility): the bar against root finding, the change an effect makes
against two replays computed apart, whether an effect pays unfitted on a drop made with it, and the verdict's words."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

import rotochute_sim.effects.library as lib
from rotochute_sim.analysis.discovery import visibility as VIS
from rotochute_sim.analysis.discovery.explain import MIN_GAIN, NOISE_GAIN


@pytest.mark.parametrize("now, p, floor", [(50.0, 1, 40.0), (50.0, 2, 2.0), (5.0, 1, 30.0), (120.0, 3, 10.0)])
def test_the_change_needed_is_the_least_the_search_would_take(now, p, floor):
    """needed_change(now, p, floor) is the root of: the cut hypot(now, m) - now equals the larger of NOISE_GAIN x
    floor and MIN_GAIN x p x hypot(now, m) (found here by root finding, not by the formula)."""

    def short(m: float) -> float:
        err = math.hypot(now, m)
        return (err - now) - max(NOISE_GAIN * floor, MIN_GAIN * p * err)

    m_star = brentq(short, 1e-9, 1e4 * now, xtol=1e-12)
    assert VIS.needed_change(now, p, floor) == pytest.approx(m_star, rel=1e-9)
    # the bar by share binds for a large error, the bar by the floor for a small one
    assert short(0.99 * m_star) < 0 < short(1.01 * m_star)


class Draft(lib.RoomDraft):
    """The library's room draft with a typical size of 3.2, -2.0 m/s (4x): enough to move a short drop."""

    typical = {"wind_x": 3.2, "wind_y": -2.0}


def _drop(effects=()):
    """A 0.8 s rotor-off drop made by the model with ``effects``, judged by the model without: the model, the
    shared context (to release) and the errors."""
    from rotochute_sim.analysis import residuals as R
    from rotochute_sim.analysis.discovery import optimize as O
    from rotochute_sim.analysis.replay import measure, replay_trials
    from rotochute_sim.model.simulator import Commands
    from rotochute_sim.model.vehicle import InitialCondition, Model, build_model
    from rotochute_sim.trials.synthetic import simulate_trial

    m = build_model()
    truth = Model(m.params, list(effects))
    tr = simulate_trial(
        truth, Commands.constant(0.0), init=InitialCondition(altitude=0.6, roll=0.05), duration=0.8, name="drop"
    )
    measured = [measure(tr, m)]
    runs = replay_trials(m, measured, "landings")
    poses = [R.marker_pose(x) for x in measured]
    rs = R.prepare(measured, m, runs, poses=poses)
    ctx = O.share(measured, poses, rs, [None], "landings", runs=runs)
    e = O.TrialError.of(runs[0], None)
    return m, ctx, O.Errors([e], [len(e.oe.vector)])


@pytest.fixture(scope="module")
def drop():
    """A 0.8 s rotor-off drop made by the model, its shared context, the model and its errors."""
    from rotochute_sim.analysis.discovery import optimize as O

    m, ctx, e = _drop()
    yield m, ctx, e
    O.release(ctx)


def test_an_effect_moves_the_motion_by_what_two_replays_apart_differ(drop):
    """A draft (3 m/s across the room, 4x its typical size so it moves a short drop) changes the judged motion of a
    drop by the RMS difference of the two models' replays, each judged alone; a climb inflow, which only acts through
    thrust, moves a rotor-off drop not at all: these trials cannot show it at any size."""
    from rotochute_sim.analysis import residuals as R
    from rotochute_sim.analysis.discovery import candidates as C
    from rotochute_sim.analysis.discovery import optimize as O
    from rotochute_sim.analysis.replay import replay
    from rotochute_sim.model.vehicle import Model

    m, ctx, now = drop

    draft = C.effect_candidate(Draft, "room_draft")
    climb = C.effect_candidate(lib.ClimbInflow)
    vis = {v.name: v for v in VIS.visibility(ctx, m, [], now, [climb, draft], floor_cost=5.0)}
    with_draft = Model(m.params, [Draft(wind_x=3.2, wind_y=-2.0)])
    apart = O.TrialError.of(replay(with_draft, ctx.measured[0], "landings"), None).oe.vector - now.weighted()

    def rms(v):
        return math.sqrt(np.mean(np.sum(v.reshape(-1, R.n_output()) ** 2, axis=1)))

    moves = rms(apart)
    assert moves > 1.0  # mm: the draft does move the drop
    assert vis["room_draft"].moves_mm == pytest.approx(moves, rel=1e-9)
    assert vis["room_draft"].needs_mm == pytest.approx(VIS.needed_change(now.cost, 2, 5.0), rel=1e-12)
    # the smallest size shown: by size or balanced (each block against its own level), whichever shows more
    balanced = now.with_balance(O.BlockBalance.of(now))
    by_size = VIS.needed_change(now.cost, 2, 5.0) / moves
    by_block = VIS.needed_change(balanced.cost, 2, 5.0) / rms(apart * balanced.weights())
    assert abs(by_size / by_block - 1.0) > 0.01  # the two differ: the smaller is taken
    assert vis["room_draft"].smallest == pytest.approx(min(by_size, by_block), rel=1e-9)
    # the trial has no draft: the draft unfitted at its typical size only adds error, it does not pay
    assert vis["room_draft"].error_at_typical_mm > vis["room_draft"].error_without_mm == pytest.approx(now.cost)
    assert not vis["room_draft"].pays
    assert vis["climb_inflow"].moves_mm == 0.0
    assert not vis["climb_inflow"].seen and math.isinf(vis["climb_inflow"].smallest)
    assert list(vis) == ["room_draft", "climb_inflow"]  # most visible first


def test_the_verdict_says_what_the_trials_cannot_show_and_how_to_fly_for_it():
    """An effect the trials cannot show at its typical size is named as such, with the flight that would; one they
    would show is given with the smallest size they could."""
    from rotochute_sim.analysis.discovery import verdict as V
    from rotochute_sim.analysis.discovery.explain import Explanation

    exp = Explanation([], {"rms_position_mm": 50.0, "rms_attitude_deg": 3.0}, {}, None, [], [], "", [], [], {}, 3)
    unseen = VIS.Visibility("hardening_cushion", {"k3": 1.2e6}, 4.0, 18.0, 4.5)
    seen = VIS.Visibility("climb_inflow", {"k": 0.15}, 340.0, 17.0, 0.05)
    text = V.finding(exp, None, None, [seen, unseen])
    assert "These trials cannot show, at their typical sizes: hardening_cushion" in text
    assert "moves the judged motion 4.0 mm RMS where the search needs a change of 18.0 mm" in text
    assert "only from about 4.5x that size: k3 5.4e+06" in text
    assert "climb_inflow 5% of typical (k 0.0075)" in text
    assert "Try: rotochute plan TRIAL ... --identify hardening_cushion.k3 --out next/" in text
    assert "--identify climb_inflow" not in text
    assert "at their typical sizes" not in V.finding(exp, None, None, [seen])
    assert unseen.to_dict()["error_at_typical_mm"] is None  # not computed: no NaN in the JSON


def test_an_effect_that_pays_unfitted_but_was_refused_says_why_and_is_not_proposed_again():
    """An effect that, unfitted at its typical size, cuts the error as a term must, but that the search fitted and
    refused: the verdict gives the search's reason instead of proposing the same fit, and the Try line leaves it
    out; one it never refused is still proposed."""
    from rotochute_sim.analysis.discovery import verdict as V
    from rotochute_sim.analysis.discovery.explain import Explanation

    why = (
        "battery_sag lowers the error by moving the rotor speed away from the measured one (weighted 78.6 -> 125.0 rpm)"
    )
    exp = Explanation([], {"rms_position_mm": 284.1, "rms_attitude_deg": 3.0}, {}, None, [], [], "", [], [], {}, 3)
    exp.refused = {"battery_sag": why}
    sag = VIS.Visibility("battery_sag", {"r_int": 0.08}, 90.0, 5.0, 0.1, 213.1, 284.1, pays=True)
    draft = VIS.Visibility("room_draft", {"wind_x": 0.8, "wind_y": -0.5}, 80.0, 5.0, 0.1, 215.1, 284.1, pays=True)
    text = V.finding(exp, None, None, [sag, draft])
    assert f"though the search did not take it: fitted, it was refused ({why})." in text, text
    assert "room_draft at its typical size" in text and "fit it and judge it on held-out trials" in text
    assert "Try: rotochute fit TRIAL ... --effect room_draft" in text and "--effect battery_sag" not in text
    assert exp.to_dict()["refused"] == {"battery_sag": why}


def test_an_effect_that_pays_at_its_typical_size_unfitted_says_so():
    """A drop made with a draft of exactly the effect's typical size, judged by the model without it: the draft at
    its typical size, unfitted, removes most of the error (what the trial has is what it adds) and pays as a term
    must (explain.pays_for_itself, the search's own bar); the verdict proposes fitting it."""
    from rotochute_sim.analysis.discovery import candidates as C
    from rotochute_sim.analysis.discovery import explain as X
    from rotochute_sim.analysis.discovery import optimize as O
    from rotochute_sim.analysis.discovery import verdict as V
    from rotochute_sim.analysis.discovery.explain import Explanation

    m, ctx, now = _drop([Draft(wind_x=3.2, wind_y=-2.0)])
    try:
        (v,) = VIS.visibility(ctx, m, [], now, [C.effect_candidate(Draft, "room_draft")], floor_cost=5.0)
    finally:
        O.release(ctx)
    assert now.cost > 5.0 and v.error_without_mm == pytest.approx(now.cost)
    # the same model and draft: what is left is the replay's estimated starts carried through the bounce (7 % here)
    assert v.error_at_typical_mm < 0.1 * now.cost
    assert v.pays and X.pays_for_itself(now.cost, v.error_at_typical_mm, 2, 5.0)
    assert not X.pays_for_itself(now.cost, now.cost * (1 - 0.02), 2, 5.0)  # 2 % for two parameters: below 1.5 % each
    exp = Explanation([], {"rms_position_mm": now.cost, "rms_attitude_deg": 1.0}, {}, None, [], [], "", [], [], {}, 1)
    text = V.finding(exp, None, None, [v])
    assert "room_draft at its typical size (wind_x = 3.2, wind_y = -2), unfitted, lowers the error" in text
    assert "Try: rotochute fit TRIAL ... --effect room_draft" in text
    # beside an explanation's effect, fitted with it
    found = next(c for c in C.library(m) if c.name == "climb_inflow")
    step = X.Step(found, {"k": 0.1}, {"k": 0.01}, {}, {}, 0.3)
    exp.steps = [step]
    assert "Try: rotochute fit TRIAL ... --effect climb_inflow --effect room_draft" in V.finding(exp, None, None, [v])


def test_what_the_search_replayed_at_those_values_is_not_replayed_again(drop, monkeypatch):
    """Visibility judges through the search's own replay (optimize.judge): an effect the search's last step already
    replayed at its typical size on the same explanation (its hearing) costs no replay, and gives the same errors."""
    from rotochute_sim.analysis.discovery import candidates as C
    from rotochute_sim.analysis.discovery import optimize as O

    m, ctx, now = drop
    ctx.memo.clear()  # the module's drop: forget what the tests before judged on it
    draft = C.effect_candidate(Draft, "room_draft")
    heard = O.judge([(O.Problem(ctx, m, [draft], now.sizes), draft.typical(), [0])])[0]
    jobs = []
    real = O.evaluate
    monkeypatch.setattr(O, "evaluate", lambda c, js, workers=None: jobs.append(len(js)) or real(c, js, 1))
    climb = C.effect_candidate(lib.ClimbInflow)
    vis = {v.name: v for v in VIS.visibility(ctx, m, [], now, [draft, climb], floor_cost=5.0)}
    assert jobs == [1]  # the climb inflow alone was new
    assert vis["room_draft"].error_at_typical_mm == heard.cost


def test_an_empty_error_vector_is_refused_not_judged_as_nan():
    """No samples compared: the combined RMS refuses (an RMS of nothing is neither zero nor NaN)."""
    from rotochute_sim.analysis.discovery import optimize as O

    with pytest.raises(ValueError, match="empty error vector"):
        O.combined_rms(np.zeros(0))
    assert O.combined_rms(np.full(2 * O.R.n_output(), 3.0)) == pytest.approx(3.0 * math.sqrt(O.R.n_output()))
