"""Regression guard of the paper reproduction (rotochute reproduce): a few rows at a coarse setting.

Coarse setting: integrator.dt = 1 ms (shipped 0.5 ms), record step 10 ms.
FULL holds the full-resolution values (`rotochute reproduce --json`, shipped parameters,
recomputed 2026-12-13 after the joint calibration "calibrate.py stage all": thrust curve, motor
spin-up/down, ge_strength, flight command, hop ramp); the coarse run must stay within TIGHT of
them, and the rows in the paper band within 15 % of the paper (all 28 are, at the shipped calibration).
"""

import json

import numpy as np
import pytest

from rotochute_sim.cli.main import main
from rotochute_sim.model.vehicle import build_model
from rotochute_sim.scenarios import reproduce as rp

COARSE = ["integrator.dt=1"]
# full-resolution values of `rotochute reproduce --json --rows D1,F1,F4,F6,H0,H1,H5,H8,B1,B5` (2026-12-13,
# flat-centre cushion, drop roll 1.5 deg; 2026-12-25 every ground start settled as run.settled_state: H0 -0.17 %); computed by the model, not copied from the paper
FULL = {
    "D1": 12.901163,
    "F1": 69.188267,
    "F4": 1.207162,
    "F6": -1.485495,
    "H0": 1.317153,
    "H1": 0.936538,
    "H5": 0.914931,
    "H8": 1.485683,
    "B1": 277.000774,
    "B5": 253.436537,
}
IN_BAND = ["D1", "F1", "F4", "F6", "H0", "H1", "H5", "H8", "B1", "B5"]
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
    e = build_model().params.entry("rotor.thrust_lin")
    lin = 1.2 * e.value * 60.0 / (2.0 * np.pi)  # N/rpm, the file's unit
    rows, _ = rp.compute(build_model(sets=COARSE + [f"rotor.thrust_lin={lin:.6g}"]), ["H1"], 0.01, quiet=True)
    assert abs(rows[0].project / FULL["H1"] - 1) > TIGHT


def test_command_times_do_not_depend_on_record_step():
    """Flight-command switch times between integration steps are snapped to a step (reproduce._on_step), so
    the record step does not move the thrust peak or the apex."""
    sets = COARSE + ["scenarios.flight_t_boost=0.2814", "scenarios.flight_t_off=1.3604"]  # between 1 ms steps
    a, _ = rp.compute(build_model(sets=sets), ["F1", "F4"], 0.002, quiet=True)
    b, _ = rp.compute(build_model(sets=sets), ["F1", "F4"], 0.01, quiet=True)
    assert a[0].project == pytest.approx(b[0].project, rel=0.005)
    assert a[1].project == pytest.approx(b[1].project, rel=0.005)


def test_hop_ramp_commands():
    m = build_model()
    c = rp.hop_commands(m, 100.0, 0.5, 1.0)
    levels = np.asarray(rp.scen(m, "hop_ramp_levels"))
    assert c.rotor[-1] == 0.0 and c.time_s[-1] == pytest.approx(1.0)
    assert np.allclose(c.rotor[:-1], 100.0 * levels) and np.all(np.diff(c.rotor[:-1]) >= 0)  # ramped up
    assert np.allclose(c.psi, 0.5)
    short = rp.hop_commands(m, 100.0, 0.5, 0.1)  # ramp steps past the pulse are dropped
    assert list(short.rotor) == [100.0 * levels[0], 0.0]


def test_out_of_band_rows_carry_a_reason(capsys, monkeypatch):
    """An out-of-band row has a reason: under the table, as "note" in --json; in-band rows keep the 6 keys."""
    monkeypatch.setitem(rp.REASONS, "D1", "a documented physical reason")
    rows = [
        rp.Row("D1", "q", "cm", 14.0, 10.6),
        rp.Row("H0", "q", "deg", 1.32, 1.305),
        rp.Row("H5", "q", "m", 0.82, 1.2),
    ]
    text = rp.format_table(rows)
    assert "D1 out: a documented physical reason" in text and "H0 out" not in text
    assert "H5 out: " + rp.UNEXPECTED in text  # in band at the shipped calibration: says so
    d = [r.as_dict() for r in rows]
    assert d[0]["note"] == "a documented physical reason" and "note" not in d[1]
    assert set(d[0]) == {"id", "quantity", "unit", "paper", "project", "rel_error", "note"}
    # a parameter change that pushes D1 out (the spherical cushion of the first calibration) says so in --json
    sets = COARSE + ["hull.cushion_flat_radius=0"]
    assert (
        main(["reproduce", "--json", "--rows", "D1", "--record-dt", "0.01"] + sum([["--set", s] for s in sets], []))
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out[0]["id"] == "D1" and out[0]["note"] == rp.REASONS["D1"]


def test_html_report_lists_reasons(tmp_path):
    m = build_model(sets=COARSE + ["hull.cushion_flat_radius=0"])
    rows, res = rp.compute(m, ["D1", "D3"], 0.01, quiet=True)
    rp.write_report(tmp_path, rows, res)
    page = (tmp_path / "index.html").read_text()
    assert "Rows outside the band, and why" in page and "<b>D1</b>" in page and "<b>D3</b>" not in page


def test_json_rows_and_bad_input(capsys):
    assert (
        main(["reproduce", "--json", "--rows", "H0", "--record-dt", "0.01"] + sum([["--set", s] for s in COARSE], []))
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert [r["id"] for r in out] == ["H0"]
    assert set(out[0]) == {"id", "quantity", "unit", "paper", "project", "rel_error"}
    assert np.isclose(out[0]["rel_error"], out[0]["project"] / out[0]["paper"] - 1, atol=1e-5)
    assert main(["reproduce", "--rows", "X9"]) == 2
    err = capsys.readouterr().err
    assert "unknown row id" in err and len(err.strip().splitlines()) == 1


def test_all_table_ids_present():
    ids = (
        ["D1", "D2", "D3"]
        + [f"F{i}" for i in range(1, 8)]
        + ["H0"]
        + [f"H{i}" for i in range(1, 9)]
        + [f"B{i}" for i in range(1, 9)]
        + ["T1"]
    )
    assert list(rp.TARGETS) == ids


def test_horizontal_distance_is_shown_at_apex_and_at_touchdown(capsys):
    """H5-H8 (and B5-B8) are read at the apex; the touchdown reading is shown beside them (PAPER_TARGETS note)."""
    assert (
        main(["reproduce", "--json", "--rows", "H5", "--record-dt", "0.01"] + sum([["--set", s] for s in COARSE], []))
        == 0
    )
    row = json.loads(capsys.readouterr().out)[0]
    assert row["at_touchdown"] > row["project"] > 0  # the vehicle still travels after its apex
