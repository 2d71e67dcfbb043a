"""Regression guard of the paper reproduction (rotochute reproduce): a few rows at a coarse setting.

Coarse setting: integrator.dt = 1 ms (shipped 0.5 ms), record step 10 ms, 6 s settle (shipped 12 s).
FULL holds the full-resolution values (`rotochute reproduce --json`, shipped parameters,
computed 2026-12-13 at commit "reproduce: calibrated thrust, motor, ..."); the coarse run
must stay within TIGHT of them (coarse - full was < 1.7 % when written), and the rows in
the paper band within 15 % of the paper. D1 is outside the paper band (the bounce is set
by the Table 1 contact constants, see bench/calibration_notes.md) and is guarded against
FULL only.
"""
import json

import numpy as np
import pytest

from rotochute_sim import reproduce as rp
from rotochute_sim.cli import main
from rotochute_sim.model import build_model

COARSE = ["integrator.dt=1", "scenarios.settle_time=6"]
FULL = {"D1": 10.599057, "F1": 74.608077, "F4": 1.240541, "H0": 1.305477, "H1": 0.962187, "B1": 287.324431}
IN_BAND = ["F1", "F4", "H0", "H1", "B1"]
TIGHT = 0.05


@pytest.fixture(scope="module")
def coarse_rows():
    rows, _ = rp.compute(build_model(sets=COARSE), list(FULL), record_dt=0.01, quiet=True)
    return {r.id: r for r in rows}


@pytest.mark.parametrize("rid", IN_BAND)
def test_row_within_paper_band(coarse_rows, rid):
    r = coarse_rows[rid]
    assert abs(r.rel_error) <= rp.BAND, f"{rid}: project {r.project:.4g} vs paper {r.paper:g} ({r.rel_error:+.1%})"


@pytest.mark.parametrize("rid", list(FULL))
def test_row_near_full_resolution_value(coarse_rows, rid):
    r = coarse_rows[rid]
    assert r.project == pytest.approx(FULL[rid], rel=TIGHT), f"{rid}: {r.project:.5g} moved from {FULL[rid]:.5g}"


def test_guard_fails_when_physics_moves():
    """The guard can fail: a 20 % stronger rotor moves H1 out of the tight band of FULL."""
    rows, _ = rp.compute(build_model(sets=COARSE + ["rotor.thrust_lin=0.588e-3"]), ["H1"], 0.01, quiet=True)
    assert abs(rows[0].project / FULL["H1"] - 1) > TIGHT


def test_json_rows_and_bad_input(capsys):
    assert main(["reproduce", "--json", "--rows", "H0", "--record-dt", "0.01"] + sum([["--set", s] for s in COARSE], [])) == 0
    out = json.loads(capsys.readouterr().out)
    assert [r["id"] for r in out] == ["H0"]
    assert set(out[0]) == {"id", "quantity", "unit", "paper", "project", "rel_error"}
    assert np.isclose(out[0]["rel_error"], out[0]["project"] / out[0]["paper"] - 1, atol=1e-5)
    assert main(["reproduce", "--rows", "X9"]) == 2
    err = capsys.readouterr().err
    assert "unknown row id" in err and len(err.strip().splitlines()) == 1


def test_all_table_ids_present():
    ids = ["D1", "D2", "D3"] + [f"F{i}" for i in range(1, 8)] + ["H0"] + [f"H{i}" for i in range(1, 9)] \
        + [f"B{i}" for i in range(1, 9)] + ["T1"]
    assert list(rp.TARGETS) == ids
