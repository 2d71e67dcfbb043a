"""fit on data with a hidden effect: parameters within 15 %, position error down by 80 % or more."""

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
    assert r.reduction >= 0.8, F.format_text(r)
    doc = r.to_json()
    json.dumps(doc)
    assert {"effect", "params", "before", "after", "reduction", "covariance"} <= set(doc)
    # the covariance the sweep's Monte Carlo draws from: its diagonal is the square of the 95 % half-width / 1.96
    cov = doc["covariance"]
    for i, n in enumerate(cov["params"]):
        k = n.split(".")[-1]
        assert cov["matrix"][i][i] ** 0.5 * 1.96 == pytest.approx(r.ci95[k], rel=1e-9), n


def test_fit_rejects_nothing_to_fit():
    with pytest.raises(F.FitError):
        F.fit(hidden_trials(None), build_model(), None, [], quiet=True)
