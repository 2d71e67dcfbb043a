"""The Python API (``import rotochute_sim as rs``): each public function on small data, the result objects'
summary / to_dict / to_dataframe / plot, to_dict against the command's --json, the fit's model, the reference.

The data: one 2.5 s hop (2800 rpm for 0.8 s) simulated by the model with climb_inflow k = 0.15 s/m
hidden, written as a trial directory and read back, so the API and the command read the same file.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

import rotochute_sim as rs
from rotochute_sim.analysis.phases import PHASES
from rotochute_sim.trials.format import write_trial

ROOT = Path(__file__).resolve().parents[1]
HOP = [(0.0, 0.0, 180.0), (0.3, 2800.0, 180.0), (1.1, 0.0, 180.0)]


def _cli(*args: str) -> dict:
    """`python -m rotochute_sim.cli ARGS --json` of this tree, parsed."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    out = subprocess.run(
        [sys.executable, "-m", "rotochute_sim.cli", *args, "--json"],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout)


def _same_json(d: dict) -> dict:
    """The document as --json prints it (tuples -> lists, keys as strings)."""
    return json.loads(json.dumps(d))


def _without_clock(d: dict) -> dict:
    """A result document without its wall-clock seconds (the only field that differs run to run)."""
    return {k: v for k, v in d.items() if k != "seconds"}


@pytest.fixture(scope="module")
def hop_dir(tmp_path_factory) -> Path:
    hidden = rs.build_model(effects=["climb_inflow:k=0.15"])
    run = rs.simulate(hidden, HOP, duration=2.5, trial=True, seed=3, name="hop")
    out = tmp_path_factory.mktemp("api") / "hop"
    write_trial(run.trial, out, length_unit="mm")
    return out


@pytest.fixture(scope="module")
def hop(hop_dir):
    return rs.load_trial(hop_dir)


@pytest.fixture(scope="module")
def base():
    return rs.build_model()


# ---- the package top ---------------------------------------------------------------------------
def test_import_is_cheap_and_lazy():
    """`import rotochute_sim` loads no submodule and no numpy (the CLI and nodes do not pay for the API)."""
    code = (
        "import sys, rotochute_sim; print(sorted(m for m in sys.modules if m.startswith(('rotochute_sim.', 'numpy'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.strip() == "[]"


def test_every_public_name_resolves_and_is_documented():
    import rotochute_sim

    assert set(rotochute_sim.__all__) == set(rotochute_sim._LAZY)
    for name in rotochute_sim.__all__:
        obj = getattr(rs, name)
        assert obj.__doc__ and obj.__doc__.strip(), name
        assert name in dir(rs)
    assert rs.effects.library.__name__ == "rotochute_sim.effects.library"
    lib = rs.effects.library_effects()
    assert lib["climb_inflow"] is rs.effects.library.ClimbInflow
    assert all(issubclass(c, rs.Effect) for c in lib.values())
    with pytest.raises(AttributeError):
        rs.no_such_name  # noqa: B018


# ---- load_trial, build_model, simulate ---------------------------------------------------------
def test_load_trial_paths_and_errors(hop_dir, hop):
    assert hop.name == "hop" and hop.n_frames == 1251  # 2.5 s at 500 Hz, both ends
    with pytest.raises(rs.UserError, match="commands"):
        rs.load_trial(hop_dir / "markers.csv", format="vicon-nexus")
    with pytest.raises(rs.UserError, match="motion-capture"):
        rs.load_trial(hop_dir, commands=hop_dir / "commands.csv")


def test_build_model_set_params_effects(tmp_path):
    a = rs.build_model(set={"contact.mu": 2.5})
    b = rs.build_model(set="contact.mu=2.5")
    ov = tmp_path / "ov.yaml"
    ov.write_text("contact:\n  mu: 2.5\neffects:\n  climb_inflow: {k: 0.2}\n")
    c = rs.build_model(params=ov)
    assert a.params.get("contact.mu") == b.params.get("contact.mu") == c.params.get("contact.mu") == 2.5
    assert rs.build_model().params.get("contact.mu") != 2.5
    assert [(e.name, e.p["k"]) for e in c.effects] == [("climb_inflow", 0.2)]
    eff = rs.effects.library.ClimbInflow(k=0.1)
    assert rs.build_model(effects=eff).effects == [eff]
    with pytest.raises(rs.UserError, match="contact.nope"):
        rs.build_model(set={"contact.nope": 1})


def test_simulate_commands_forms_agree(tmp_path, base):
    """Rows, a commands.csv and a Commands give the same run; a drop falls as a body in free fall does."""
    csv = tmp_path / "c.csv"
    csv.write_text("time_s,rotor_speed_cmd_rpm,servo_cmd_deg\n" + "\n".join(f"{t},{r},{d}" for t, r, d in HOP) + "\n")
    a = rs.simulate(base, HOP, duration=0.6)
    b = rs.simulate(base, csv, duration=0.6)
    c = rs.simulate(
        base,
        rs.Commands(np.array([0.0, 0.3, 1.1]), np.array([0, 2800, 0]) * math.pi / 30, np.full(3, math.pi)),
        duration=0.6,
    )
    assert np.array_equal(a.trajectory.x, b.trajectory.x) and np.array_equal(a.trajectory.x, c.trajectory.x)
    with pytest.raises(rs.UserError, match="row 1, column 1"):
        rs.simulate(base, [(0.5, 0, 180), (0.2, 100, 180)])
    with pytest.raises(rs.UserError, match="shape"):
        rs.simulate(base, [(0.0, 0.0)])
    # a drop from 1.0 m (mass center) falls freely at first: drag (~0.19 /m x v^2 for Table 1's C_D, S, m)
    # takes 0.15 mm off g t^2 / 2 by 0.1 s; the cushion (h below) touches no sooner than free fall
    # brings it there, and drag (< 10 % of g at the 4.3 m/s of impact) delays that by under 5 %
    drop = rs.simulate(base, [(0, 0, 180)], init={"altitude": 1.0}, duration=0.6)
    df = drop.to_dataframe()
    at = df.set_index("time_s").altitude_mm
    assert at.loc[0.1] == pytest.approx(1000.0 - 0.5 * 9.80665 * 0.1**2 * 1e3, abs=0.3)
    h = 1.0 - base.resting_altitude()
    touch = df.loc[df.phase != "unpowered_flight", "time_s"].iloc[0]
    assert math.sqrt(2 * h / 9.80665) <= touch <= 1.05 * math.sqrt(2 * h / 9.80665)
    d = drop.to_dict()
    assert d["apex_altitude_m"] == pytest.approx(1.0, abs=1e-6) and d["apex_time_s"] == 0.0
    assert set(df.phase) <= set(PHASES) and len(df) == len(drop.trajectory.t)
    assert "apex 1.000 m" in drop.summary()
    fig = drop.plot()
    assert len(fig.axes) == 3 and fig.axes[0].get_ylabel() == "mm"


def test_simulate_trial_is_what_the_command_writes(tmp_path, base):
    """simulate(trial=True) is the `rotochute simulate` trial: same markers for the same commands and seed."""
    csv = tmp_path / "c.csv"
    csv.write_text("time_s,rotor_speed_cmd_rpm,servo_cmd_deg\n0,0,180\n0.2,2600,180\n0.5,0,180\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-m", "rotochute_sim.cli", "simulate", "--commands", str(csv), "--duration", "1.0"]
    subprocess.run([*cmd, "--seed", "4", "--out", str(tmp_path / "T")], env=env, check=True, capture_output=True)
    run = rs.simulate(base, csv, duration=1.0, trial=True, seed=4)
    written = rs.load_trial(tmp_path / "T")
    # the file holds markers in mm with 3 decimals: the same markers within half of its 1 um resolution
    assert np.nanmax(np.abs(written.markers - run.trial.markers)) <= 0.5e-6 + 1e-12
    assert rs.simulate(base, csv, duration=1.0).trial is None


# ---- compare, diagnose, fit against their commands ---------------------------------------------
@pytest.mark.slow
def test_compare_result_and_json(hop_dir, hop, base):
    comp = rs.compare(base, hop)
    assert _same_json(comp.to_dict()) == _cli("compare", str(hop_dir))
    assert "overall: error" in comp.summary() and "(restart: hops)" in comp.summary()
    series = comp.to_dataframe()
    assert len(series) == hop.n_frames and set(series.phase) <= set(PHASES)
    ok = series.valid.to_numpy()
    err = (series.altitude_mm_simulated - series.altitude_mm_measured).to_numpy()
    assert np.allclose(series.altitude_mm_error.to_numpy()[ok], err[ok])
    rms = math.sqrt(np.mean(series.altitude_mm_error.to_numpy()[ok] ** 2))
    ch = comp.to_dataframe("channels").set_index(["channel", "phase"])
    assert ch.loc[("altitude_mm", "all"), "rms"] == pytest.approx(rms, rel=1e-9)
    assert comp.to_dataframe("trials").rms_position_mm.iloc[0] == pytest.approx(comp.rms_position_mm, rel=1e-5)
    with pytest.raises(rs.UserError, match="series, channels, trials"):
        comp.to_dataframe("nope")
    fig = comp.plot(channels=["altitude_mm", "pitch_deg"])
    assert len(fig.axes) == 2 and "altitude" in fig.axes[0].get_ylabel()
    r = comp.trials[0]
    assert isinstance(r, rs.Replay) and len(r.to_dataframe()) == hop.n_frames and len(r.plot().axes) == 4
    assert r.summary() in comp.summary() and r.to_dict() == comp.to_dict()["trials"][0]


@pytest.mark.slow
def test_diagnose_result_and_json(hop_dir, hop, base):
    d = rs.diagnose(base, [hop], params=False)
    assert d.best == "climb_inflow"
    cli = _cli("diagnose", str(hop_dir), "--no-params")
    assert _without_clock(_same_json(d.to_dict())) == _without_clock(cli)
    assert d.verdict in d.summary()
    cands = d.to_dataframe()
    assert cands.candidate.iloc[0] == "climb_inflow" and bool(cands.best.iloc[0])
    assert list(cands.candidate) == [c["effect"] for c in cli["candidates"]]
    res = d.to_dataframe("residuals")
    assert len(res) == len(d.residuals[0].t) and set(res.phase) <= set(PHASES)
    assert np.allclose(res.F_z_N.to_numpy(), d.residuals[0].residual_body()[:, 2])
    assert len(d.to_dataframe("where")) == len(d.where)
    vis = d.to_dataframe("visibility")  # the effects left out (climb_inflow is in the explanation)
    assert list(vis.name) == [v["name"] for v in cli["visibility"]] and "climb_inflow" not in set(vis.name)
    assert len(vis) >= 5 and (vis.moves_mm >= 0).all()
    steps = d.to_dataframe("explanation")
    assert steps.name.iloc[0] == "climb_inflow" and list(steps.name) == [s["name"] for s in cli["explanation"]]
    assert list(steps.found_by) == [s["found_by"] for s in cli["explanation"]] and steps.found_by.iloc[0] == "loads"
    fig = d.plot()
    assert len(fig.axes) == 3 and fig.axes[0].get_title() == "best: climb_inflow"


@pytest.mark.slow
def test_fit_result_json_model_and_overlay(hop_dir, hop, base, tmp_path):
    f = rs.fit(base, [hop], effect="climb_inflow", max_iter=2)
    cli_overlay = tmp_path / "cli.yaml"
    cli = _cli("fit", str(hop_dir), "--effect", "climb_inflow", "--max-iter", "2", "--out", str(cli_overlay))
    assert _without_clock(_same_json(f.to_dict())) == _without_clock(cli)
    assert f.params["k"] == pytest.approx(0.15, rel=0.05) and f.reduction > 0.5
    assert "fitted (constants in their files' units" in f.summary()
    # the fitted model reproduces the fitted error, directly and through its overlay
    assert [(e.name, e.p["k"]) for e in f.model.effects] == [("climb_inflow", f.params["k"])]
    again = rs.compare(f.model, hop, restart=f.restart)
    assert again.to_dict()["overall"]["rms_position_mm"] == f.after["rms_position_mm"]
    path = f.write_overlay(tmp_path / "api.yaml")
    assert path.read_text() == cli_overlay.read_text()
    via = rs.compare(rs.build_model(params=path), hop, restart=f.restart)
    assert via.rms_position_mm == pytest.approx(f.after["rms_position_mm"], rel=1e-4)
    p = f.to_dataframe()
    assert list(p.name) == ["k"] and p.value.iloc[0] == f.params["k"] and p.kind.iloc[0] == "effect"
    ch = f.to_dataframe("channels").set_index("channel")
    assert ch.loc["altitude_mm", "after"] < ch.loc["altitude_mm", "before"]
    assert list(f.to_dataframe("history").combined_error_mm) == f.history
    fig = f.plot()
    assert len(fig.axes) == 2 and len(fig.axes[0].lines[0].get_xdata()) == len(f.history)


# ---- the API reference -------------------------------------------------------------------------
@pytest.mark.slow
def test_api_reference_builds_and_lists_every_public_name(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    subprocess.run(
        [sys.executable, "docs/build_api.py", str(tmp_path)], cwd=ROOT, env=env, check=True, capture_output=True
    )
    page = (tmp_path / "rotochute_sim.html").read_text()
    for name in rs.__all__:
        if name == "effects":  # a module: its own page, linked from the front page
            assert (tmp_path / "rotochute_sim" / "effects.html").is_file() and "rotochute_sim/effects.html" in page
        else:
            assert f'id="{name}"' in page, name
    assert "restart" in (tmp_path / "rotochute_sim" / "api.html").read_text()


@pytest.mark.slow
def test_calibrate_result_json_model_and_overlay(hop_dir, hop, base, tmp_path):
    free = ["rotor.thrust_lin", "vehicle.cd_powered"]
    cal = rs.calibrate(base, [hop], free=free, max_iter=3)
    cli_overlay = tmp_path / "cli.yaml"
    cli = _cli("calibrate", str(hop_dir), "--free", *free, "--max-iter", "3", "--out", str(cli_overlay))
    assert _without_clock(_same_json(cal.to_dict())) == _without_clock(cli)
    assert cal.summary() == cal.text() and "calibration of 2 constants" in cal.summary()
    consts = cal.to_dataframe().set_index("name")
    assert list(consts.index) == free
    for k in free:
        assert (
            consts.loc[k, "value"] == cal.values[k] and consts.loc[k, "low"] <= cal.values[k] <= consts.loc[k, "high"]
        )
        assert cal.model.params.get(k) == pytest.approx(cal.values[k], rel=1e-12)
    assert len(cal.to_dataframe("combinations")) == len(free)
    # the calibrated model reproduces the error calibrate reports, directly and through its overlay
    again = rs.compare(cal.model, hop, restart=cal.restart)
    assert again.rms_position_mm == pytest.approx(cal.after["rms_position_mm"], rel=1e-4)
    # and per phase (compare's replay against the fit's own, in its workers)
    (run,) = again.trials
    assert set(cal.after["per_phase"]) == {p for p in run.position_error if p != "all" and run.position_error[p].n}
    for ph, e in cal.after["per_phase"].items():
        assert e["rms_position_mm"] == pytest.approx(run.position_error[ph].rms, rel=1e-4, abs=1e-3), ph
        assert e["rms_attitude_deg"] == pytest.approx(run.attitude_error[ph].rms, rel=1e-4, abs=1e-3), ph
        assert f"\n{ph:<18}" in cal.text()
    path = cal.write_overlay(tmp_path / "api.yaml")
    assert path.read_text() == cli_overlay.read_text()
    # the overlay names the trials it was fitted on (diagnose takes it as a prior on others only)
    assert yaml.safe_load(path.read_text())["covariance"]["trials"] == [hop.fingerprint()] == cal.trials
    fig = cal.plot()
    assert [t.get_text() for t in fig.axes[0].get_yticklabels()] == free


def test_plan_result_json_frame_and_figure(hop_dir, hop, base, tmp_path):
    """rs.plan is rotochute plan: the same document (but the clock), a frame of the ranked flights, a figure of their
    interval shrink, and the command's errors for a bad request."""
    res = rs.plan(base, [hop], identify=["contact.k1n"], kinds=("drop",), budget=3)
    cli = _cli("plan", str(hop_dir), "--identify", "contact.k1n", "--kinds", "drop", "--budget", "3")
    assert _without_clock(_same_json(res.to_dict())) == _without_clock(cli)
    frame = res.to_dataframe()
    assert list(frame["rank"]) == [1, 2, 3] and set(frame["kind"]) == {"drop"}
    assert list(frame["interval_shrink"]) == [t["interval_shrink"] for t in cli["trials"]]
    assert frame["interval_shrink"].is_monotonic_increasing and frame["interval_shrink"].iloc[0] < 1.0
    assert frame["rotor_separation_rpm"].isna().all() and "drop_altitude_m" in frame
    # constants identified, not two explanations parted: named as such, no separation
    assert cli["identify"] == ["contact.k1n"] and "between" not in cli
    assert all(t["predicted_separation_mm"] is None for t in cli["trials"]) and frame["separation_mm"].isna().all()
    labels = [t.get_text() for t in res.plot().axes[0].get_yticklabels()]
    assert labels == [s.flight.describe() for s in res.ranked]
    from rotochute_sim.analysis.plan.planner import write_plan

    paths = write_plan(res, tmp_path / "next")
    assert paths["figure"].name == "interval_shrink.png" and paths["figure"].stat().st_size > 0
    assert json.loads(paths["json"].read_text()) == _same_json(res.to_dict())
    with pytest.raises(rs.UserError, match="not both"):
        rs.plan(base, [hop], between=["climb_inflow", "contact.k1n"], identify=["contact.k1n"])
    with pytest.raises(rs.UserError, match="not one: vehicle.nothing"):
        rs.plan(base, [hop], identify=["vehicle.nothing"])


def test_calibrate_text_says_where_the_attitude_rose_while_the_judged_error_fell():
    """The phase table and the error as the fit judges it; a phase whose attitude error rose by more than 10 % is
    named, and none is where none rose."""
    from rotochute_sim.analysis.replay import phase_lines as _phase_lines

    def summary(w_pos, w_att, contact_att):
        phases = {
            "powered_flight": {"rms_position_mm": 100.0, "rms_attitude_deg": 2.0, "n": 10},
            "contact": {"rms_position_mm": 60.0, "rms_attitude_deg": contact_att, "n": 10},
        }
        return {"per_phase": phases, "weighted_position_mm": w_pos, "weighted_attitude_deg": w_att}

    lines = _phase_lines(summary(117.1, 6.33, 18.0), summary(20.0, 3.44, 31.3))
    text = "\n".join(lines)
    assert "\ncontact" + " " * 19 + "60.0 -> 60.0" + " " * 4 + "18.00 -> 31.30\n" in text, text
    assert "117.1 -> 20.0 mm, 6.33 -> 3.44 deg; the attitude error rises in contact," in text, text
    assert "rises" not in "\n".join(_phase_lines(summary(117.1, 6.33, 18.0), summary(20.0, 3.44, 19.0)))
    assert _phase_lines({}, {}) == []
