"""`rotochute compare`: round trip simulate -> trial files -> estimator -> model, and an effect the model lacks."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rotochute_sim.analysis.compare import PHASE_CODES, PHASES, compare_trial, compare_trials, phase_labels
from rotochute_sim.cli.main import main as cli_main
from rotochute_sim.cli.simulate import simulate_trial
from rotochute_sim.effects import Effect
from rotochute_sim.model.simulator import Commands
from rotochute_sim.model.vehicle import InitialCondition, build_model
from rotochute_sim.trials.format import write_trial
from rotochute_sim.trials.load import load_trial

RPM = math.pi / 30.0
NOISE = 0.5e-3  # m, marker noise of the spec'd round trip


def _hop(rpm: float) -> Commands:
    """Rotor at rpm from 0.2 s to 0.6 s, internal mass at 180 deg."""
    return Commands(np.array([0.0, 0.2, 0.6]), np.array([0.0, rpm * RPM, 0.0]), np.full(3, math.pi))


class SideForce(Effect):
    """Test-only: a constant push along J_B (body right) while the motor is powered."""

    name = "test_side_force"
    params = {"force": 0.02}  # N; ~0.22 m/s^2 on the 91 g vehicle -> ~18 mm over the 0.4 s pulse

    def loads(self, s):
        f = np.array([0.0, self.p["force"] if s.powered else 0.0, 0.0])
        return f, np.zeros(3)


@pytest.fixture(scope="module")
def model():
    return build_model()


@pytest.fixture(scope="module")
def HOP(model):
    """A hop from rest whose apex is 0.15-1 m above the ground: the rotor speed is chosen for the current thrust parameters."""
    for rpm in (3000, 3500, 4000, 4500, 5000, 6000):
        tr = simulate_trial(model, _hop(rpm), noise_m=0.0, duration=1.2)
        if tr.truth["z_m"].max() > 0.2:
            return _hop(rpm)
    pytest.fail("no rotor speed up to 6000 rpm lifts the model 15 cm: thrust parameters?")


@pytest.fixture(scope="module")
def hop_dir(model, HOP, tmp_path_factory):
    d = tmp_path_factory.mktemp("hop") / "hop"
    write_trial(simulate_trial(model, HOP, noise_m=NOISE, seed=1, duration=1.6, name="hop"), d)
    return d


def test_round_trip_hop_matches_truth(model, hop_dir):
    """Same model both sides, 0.5 mm noise: errors within 2 mm and 0.5 deg (estimator noise ~0.5 mm / 0.2 deg)."""
    tc = compare_trial(load_trial(hop_dir), model)
    assert tc.start.mode == "settled" and tc.diverged is None
    assert tc.position_error["all"].rms < 2.0 and tc.attitude_error["all"].rms < 0.5
    # against the truth.csv the simulator wrote: the re-run model and the estimate both stay close
    assert tc.truth_errors["simulated"]["rms_position_mm"] < 2.0
    assert tc.truth_errors["simulated"]["rms_attitude_deg"] < 0.5
    assert tc.truth_errors["measured"]["rms_position_mm"] < 2.0
    assert tc.truth_errors["measured"]["rms_attitude_deg"] < 0.5
    # the hop goes through every phase, in the physical order
    dur = tc.phase_durations()
    assert all(dur[p] > 0.02 for p in PHASES), dur
    first = {p: tc.t[np.argmax(tc.phase == PHASE_CODES[p])] for p in PHASES}
    assert first["resting"] < first["powered_flight"] < first["unpowered_flight"]
    assert 0.2 < first["powered_flight"] < 0.6  # lift-off while the rotor is commanded (0.2-0.6 s)


def test_effect_missing_from_model_shows_where_it_acts(model, HOP, tmp_path):
    """A side force in the 'real' vehicle only: the error appears in cross range / v while powered, not at rest."""
    real = build_model(effects=[SideForce(force=0.02)])
    d = write_trial(simulate_trial(real, HOP, noise_m=NOISE, seed=2, duration=1.2, name="side"), tmp_path / "side")
    trial = load_trial(d)
    tc = compare_trial(trial, model)  # the model lacks the effect
    e = tc.errors
    rest, pw = PHASE_CODES["resting"], PHASE_CODES["powered_flight"]
    before = tc.t < 0.2  # resting before the motor starts
    assert np.nanmax(np.abs(tc.error("y_mm")[before])) < 2.0
    assert e["y_mm"]["powered_flight"].rms > 5.0
    assert e["y_mm"]["powered_flight"].rms > 5 * e["y_mm"]["resting"].rms if np.any(tc.phase[before] == rest) else True
    assert e["v_m_s"]["powered_flight"].rms > 3 * e["u_m_s"]["powered_flight"].rms  # lateral, not forward
    # the cross-range error first exceeds 3 mm while the rotor is commanded
    k = int(np.argmax(np.abs(np.nan_to_num(tc.error("y_mm"))) > 3.0))
    assert tc.rotor_cmd_rpm[k] > 0 and tc.phase[k] in (pw, PHASE_CODES["contact"])
    # with the effect in the model the comparison is clean again: the error was the effect's
    tc2 = compare_trial(trial, real)
    assert tc2.errors["y_mm"]["powered_flight"].rms < 1.0 < e["y_mm"]["powered_flight"].rms / 5


def test_drop_starts_from_measured_state(model, tmp_path):
    """A drop test starts the model at the measured state (within 2 mm, 0.5 deg) and follows the free fall within 2 mm."""
    init = InitialCondition.parse("altitude=1.2,roll=4,pitch=-3")
    d = write_trial(
        simulate_trial(model, Commands.constant(0.0, math.pi), init=init, noise_m=NOISE, seed=4, duration=0.8),
        tmp_path / "drop",
    )
    tc = compare_trial(load_trial(d), model)
    ic = tc.start.init
    assert tc.start.mode == "measured"
    assert ic.altitude == pytest.approx(1.2, abs=2e-3)
    assert math.degrees(ic.roll) == pytest.approx(4.0, abs=0.5) and math.degrees(ic.pitch) == pytest.approx(
        -3.0, abs=0.5
    )
    fall = tc.t < 0.3  # before the impact (at ~0.49 s) amplifies start errors
    pos_err = np.linalg.norm(np.column_stack([tc.error(k) for k in ("x_mm", "y_mm", "altitude_mm")])[fall], axis=1)
    assert np.sqrt(np.mean(pos_err**2)) < 2.0
    assert tc.phase[0] == PHASE_CODES["unpowered_flight"] and PHASE_CODES["contact"] in tc.phase


def test_phase_labels_rules():
    """Contact by the lowest hull point, rest by speed and rate, flight by the commanded rotor; short runs merge."""
    t = np.arange(10) * 0.002
    low = np.array([0.0, 0.0, 0.0, 0.01, 0.01, 0.01, 0.01, 0.0, 0.0, 0.0])
    vel = np.zeros((10, 3))
    vel[7:, 2] = 1.0  # the landing: in contact and fast
    om = np.zeros((10, 3))
    cmd = np.array([0, 0, 0, 300, 300, 0, 0, 0, 0, 0], float)
    ph = phase_labels(t, low, vel, om, cmd, min_phase_s=0.0)
    assert [PHASES[c] for c in ph] == ["resting"] * 3 + ["powered_flight"] * 2 + ["unpowered_flight"] * 2 + [
        "contact"
    ] * 3
    ph2 = phase_labels(t, low, vel, om, cmd, min_phase_s=0.005)  # runs of 2 frames (4 ms) join the one before
    assert PHASES[ph2[3]] == "resting" and PHASES[ph2[5]] == "resting"


def test_cli_json_and_report(hop_dir, tmp_path, capsys):
    """--json prints trials/overall/channels/phases; --report writes index.html and the paper figures (PNG, SVG) it links."""
    rep = tmp_path / "rep"
    assert cli_main(["compare", str(hop_dir), "--json", "--report", str(rep)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) >= {"trials", "overall", "channels", "phases"}
    assert doc["overall"]["rms_position_mm"] < 2.0 and doc["overall"]["rms_attitude_deg"] < 0.5
    assert doc["trials"][0]["name"] == "hop" and doc["trials"][0]["start"]["mode"] == "settled"
    assert set(doc["phases"]) == set(PHASES)
    assert (
        doc["channels"]["altitude_mm"]["unit"] == "mm"
        and "powered_flight" in doc["channels"]["altitude_mm"]["by_phase"]
    )
    html = (rep / "index.html").read_text()
    figs = sorted(p.name for p in rep.glob("*.png")) + sorted(p.name for p in rep.glob("*.svg"))
    assert figs == ["hop_ground_track.png", "hop_motion.png", "hop_ground_track.svg", "hop_motion.svg"]
    assert all(f"href='{p}'" in html for p in figs) and "id='verdict'" in html
    assert cli_main(["compare", str(tmp_path / "nope")]) == 2
    assert "nope" in capsys.readouterr().err


def test_compare_trials_pools(model, hop_dir):
    """Pooled statistics over two trials equal the per-trial ones when the trials are the same."""
    tr = load_trial(hop_dir)
    one = compare_trials([tr], model)
    two = compare_trials([tr, tr], model)
    assert two.rms_position_mm == pytest.approx(one.rms_position_mm, rel=1e-9)
    assert two.channel_stats("pitch_deg", "powered_flight").n == 2 * one.channel_stats("pitch_deg", "powered_flight").n
