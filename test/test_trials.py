"""Tests of rotochute_sim.trials.format: the rotochute-trial/1 format, round trip and every malformed-input error."""

import math

import numpy as np
import pytest
import yaml

from rotochute_sim.errors import TrialError, UserError
from rotochute_sim.model import frames as fr
from rotochute_sim.model.params import RPM
from rotochute_sim.sensing.markers import MarkerLayout, marker_positions_world_batch
from rotochute_sim.trials.format import FORMAT, InternalMass, Trial, is_bag_path, write_trial
from rotochute_sim.trials.load import load_trial

CG_F = np.array([-0.33, 0.0, 20.0]) * 1e-2


def make_trial(n=200, rate=500.0, occlude=True, truth=True, seed=0):
    """A small synthetic trial: slow rotation and climb, spinning rotor, a few occlusions and dropped frames."""
    rng = np.random.default_rng(seed)
    lay = MarkerLayout.default()
    frame = np.arange(n + 5)
    frame = np.delete(frame, [10, 11, 50, 120, 121])[:n]  # dropped frames
    t = frame / rate + rng.uniform(-2e-5, 2e-5, n)  # jittered stamps
    e = np.column_stack([0.1 * np.sin(t), 0.2 * t, 0.5 * t])
    pos = np.column_stack([0.3 * t, -0.1 * t, -0.2 - 0.5 * t])
    m = marker_positions_world_batch(pos, fr.T_IB(e), CG_F, 200.0 * t, lay)
    if occlude:
        m[5, 1] = np.nan
        m[17, 3] = np.nan
    tr = None
    if truth:
        w = fr.paper_to_world(pos)
        tr = {
            "time_s": t,
            "x_m": w[:, 0],
            "y_m": w[:, 1],
            "z_m": w[:, 2],
            "roll_deg": np.degrees(e[:, 0]),
            "pitch_deg": np.degrees(e[:, 1]),
            "yaw_deg": np.degrees(e[:, 2]),
            "rotor_speed_rpm": np.full(n, 200.0 * 60 / (2 * np.pi)),
            "u_m_s": np.full(n, 0.25),
        }
    return Trial(
        name="synthetic",
        description="test trial",
        frame_rate_hz=rate,
        layout=lay,
        internal_mass=InternalMass(0.06, math.pi),
        frame=frame,
        time=t,
        markers=m,
        marker_names=lay.names,
        cmd_time=np.array([0.0, 0.2]),
        rotor_cmd=np.array([0.0, 2540 * 2 * np.pi / 60]),
        servo_cmd=np.array([math.pi, math.pi]),
        truth=tr,
        extra={"operator": "me"},
        source="",
    )


@pytest.fixture
def trial_dir(tmp_path):
    return write_trial(make_trial(), tmp_path / "t1")


def test_round_trip(tmp_path):
    tr = make_trial()
    d = write_trial(tr, tmp_path / "rt")
    assert sorted(x.name for x in d.iterdir()) == ["commands.csv", "markers.csv", "trial.yaml", "truth.csv"]
    back = load_trial(d)
    assert back.name == tr.name and back.description == tr.description
    assert back.frame_rate_hz == 500.0
    assert back.marker_names == ("g1", "g2", "g3", "g4", "g5", "g6")
    np.testing.assert_array_equal(back.frame, tr.frame)
    np.testing.assert_allclose(back.time, tr.time, atol=1e-6)
    nan = np.isnan(tr.markers)
    np.testing.assert_array_equal(np.isnan(back.markers), nan)
    np.testing.assert_allclose(back.markers[~nan], tr.markers[~nan], atol=5.1e-7)  # 0.001 mm rounding
    np.testing.assert_allclose(back.rotor_cmd, tr.rotor_cmd, rtol=1e-8)
    np.testing.assert_allclose(back.servo_cmd, tr.servo_cmd, rtol=1e-8)
    assert back.internal_mass.d_im == pytest.approx(0.06)
    assert back.internal_mass.psi_im == pytest.approx(math.pi)
    assert set(back.truth) == set(tr.truth)
    for k in tr.truth:
        np.testing.assert_allclose(back.truth[k], tr.truth[k], rtol=1e-8, atol=1e-6)
    assert back.extra == {"operator": "me"}
    assert back.source == str(d)
    np.testing.assert_allclose(back.layout.base_F, tr.layout.base_F)


def test_round_trip_in_metres_and_without_truth(tmp_path):
    tr = make_trial(truth=False)
    d = write_trial(tr, tmp_path / "m", length_unit="m")
    assert yaml.safe_load((d / "trial.yaml").read_text())["length_unit"] == "m"
    back = load_trial(d)
    assert back.truth is None and back.length_unit == "m"
    ok = ~np.isnan(tr.markers)
    np.testing.assert_allclose(back.markers[ok], tr.markers[ok], atol=1e-6)


def test_truth_without_rotor_speed_before_its_first_sample_round_trips(tmp_path):
    """A bag's truth has no rotor speed before the first /rotor_speed message (NaN): written empty, read back NaN;
    an empty pose cell is still refused."""
    tr = make_trial()
    tr.truth["rotor_speed_rpm"][:3] = np.nan
    d = write_trial(tr, tmp_path / "t")
    back = load_trial(d)
    assert np.isnan(back.truth["rotor_speed_rpm"][:3]).all()
    np.testing.assert_allclose(back.truth["rotor_speed_rpm"][3:], tr.truth["rotor_speed_rpm"][3:], rtol=1e-6)
    tr.truth["z_m"][1] = np.nan
    with pytest.raises(TrialError, match="column 'z_m'"):
        load_trial(write_trial(tr, tmp_path / "z"))


def test_markers_csv_text_format(trial_dir):
    lines = (trial_dir / "markers.csv").read_text().splitlines()
    assert lines[0] == ("frame,time_s," + ",".join(f"g{i}_{a}" for i in range(1, 7) for a in "xyz"))
    row6 = lines[1 + 5].split(",")  # frame with g2 occluded
    assert row6[5:8] == ["", "", ""] and all(c for c in row6[2:5])
    assert (trial_dir / "commands.csv").read_text().splitlines()[0] == "time_s,rotor_speed_cmd_rpm,servo_cmd_deg"


def _python_rows(fmt, data):
    """The writer before the compiled one (trials/csvtext.py): Python's % per row, "nan" emptied."""
    return "\n".join([fmt % tuple(r) for r in data.tolist()]).replace("nan", "") + "\n"


@pytest.mark.parametrize("unit", ["mm", "m"])
def test_written_csv_files_are_the_python_writers_byte_for_byte(tmp_path, unit):
    """markers.csv, commands.csv and truth.csv as the row-by-row Python writer made them (occlusions, gaps, jitter)."""
    tr = make_trial(n=400, seed=4)
    tr.truth["p_deg_s"] = np.random.default_rng(5).normal(0.0, 1e-9, 400)  # tiny rates at rest: %g exponents
    tr.truth["n_contact"] = np.arange(400) % 7.0
    d = write_trial(tr, tmp_path / unit, length_unit=unit)
    names = tr.marker_names
    cfmt = "%.3f" if unit == "mm" else "%.6f"
    data = np.column_stack([tr.time, tr.markers.reshape(len(tr.time), -1) / (1e-3 if unit == "mm" else 1.0)])
    rows = _python_rows("%.6f" + ("," + cfmt) * (3 * len(names)), data).splitlines()
    markers = "frame,time_s," + ",".join(f"{n}_{a}" for n in names for a in "xyz") + "\n"
    markers += "".join(f"{f},{r}\n" for f, r in zip(tr.frame.tolist(), rows))
    assert (d / "markers.csv").read_text() == markers
    cmd = np.column_stack([tr.cmd_time, tr.rotor_cmd / RPM, np.degrees(tr.servo_cmd)])
    commands = "time_s,rotor_speed_cmd_rpm,servo_cmd_deg\n" + _python_rows("%.6f,%.9g,%.9g", cmd)
    assert (d / "commands.csv").read_text() == commands
    keys = list(tr.truth)
    tfmt = ",".join("%.6f" if k == "time_s" else "%.10g" for k in keys)
    truth = ",".join(keys) + "\n" + _python_rows(tfmt, np.column_stack([tr.truth[k] for k in keys]))
    assert (d / "truth.csv").read_text() == truth
    assert "e-" in truth and ",," in markers  # exponents and empty cells were in the sample


def test_example_from_conventions(tmp_path):
    """The trial.yaml of docs/CONVENTIONS.md section 3 verbatim, with a two-row markers.csv."""
    d = tmp_path / "conv"
    d.mkdir()
    (d / "trial.yaml").write_text(
        "format: rotochute-trial/1\nname: flight-test-2540rpm          # free text\ndescription: free text\n"
        "frame_rate_hz: 500\nlength_unit: mm\nmarkers_cm:\n  g1: [0.0, -6.0, 21.0]\n  g2: [6.0, 0.0, 21.0]\n"
        "  g3: [0.0, 6.0, 21.0]\n  g6: [0.0, 0.0, 0.5]\nrotor_markers:\n  radius_cm: 2.0\n  wl_cm: 14.0\n"
        "  names: [g4, g5]\ninternal_mass: {d_im_cm: 6.0, psi_im_deg: 180.0}\n"
    )
    hdr = "frame,time_s," + ",".join(f"g{i}_{a}" for i in range(1, 7) for a in "xyz")
    (d / "markers.csv").write_text(
        hdr + "\n0,0.000,0.12,-60.03,210.4" + ",1,2,3" * 5 + "\n2,0.004,,," + ",1,2,3" * 5 + "\n"
    )
    (d / "commands.csv").write_text("time_s,rotor_speed_cmd_rpm,servo_cmd_deg\n0.000,0,180\n0.200,2540,180\n")
    tr = load_trial(d)
    np.testing.assert_allclose(tr.markers[0, 0], [0.12e-3, -60.03e-3, 210.4e-3])
    assert np.isnan(tr.markers[1, 0]).all()
    assert tr.command_at(0.1) == (0.0, pytest.approx(math.pi))
    assert tr.command_at(0.2)[0] == pytest.approx(2540 * 2 * math.pi / 60)
    assert tr.command_at(-1.0) == (0.0, pytest.approx(math.pi))  # before the first row: motor off, start psi_im
    rot, srv = tr.command_at(np.array([0.0, 0.3]))
    np.testing.assert_allclose(rot, [0.0, 2540 * 2 * math.pi / 60])
    assert tr.duration == pytest.approx(0.004)
    assert tr.name == "flight-test-2540rpm"


def _edit(path, old, new):
    s = path.read_text()
    assert old in s, (old, s[:300])
    path.write_text(s.replace(old, new, 1))


def _err(d, match):
    with pytest.raises(TrialError, match=match) as ei:
        load_trial(d)
    msg = str(ei.value)
    assert "\n" not in msg and isinstance(ei.value, UserError)
    return msg


@pytest.mark.parametrize("fname", ["trial.yaml", "markers.csv", "commands.csv"])
def test_missing_file(trial_dir, fname):
    (trial_dir / fname).unlink()
    msg = _err(trial_dir, "file not found")
    assert fname in msg


def test_missing_directory(tmp_path):
    _err(tmp_path / "nope", "no such trial directory")
    f = tmp_path / "x.csv"
    f.write_text("a\n")
    _err(f, "expected a trial directory")


def test_path_to_trial_yaml_accepted(trial_dir):
    assert load_trial(trial_dir / "trial.yaml").source == str(trial_dir)


@pytest.mark.parametrize(
    "key", ["format", "frame_rate_hz", "length_unit", "markers_cm", "rotor_markers", "internal_mass"]
)
def test_missing_required_yaml_key(trial_dir, key):
    y = trial_dir / "trial.yaml"
    meta = yaml.safe_load(y.read_text())
    del meta[key]
    y.write_text(yaml.safe_dump(meta))
    msg = _err(trial_dir, f"missing required key '{key}'")
    assert "trial.yaml" in msg


def test_missing_nested_key(trial_dir):
    y = trial_dir / "trial.yaml"
    meta = yaml.safe_load(y.read_text())
    del meta["internal_mass"]["psi_im_deg"]
    y.write_text(yaml.safe_dump(meta))
    _err(trial_dir, "internal_mass.psi_im_deg")


def test_unknown_format_version(trial_dir):
    _edit(trial_dir / "trial.yaml", FORMAT, "rotochute-trial/2")
    _err(trial_dir, "unsupported format 'rotochute-trial/2'; expected 'rotochute-trial/1'")


def test_invalid_yaml_names_line(trial_dir):
    (trial_dir / "trial.yaml").write_text("format: rotochute-trial/1\nname: [unclosed\n")
    _err(trial_dir, r"trial\.yaml:\d+:\d+: not valid YAML")


@pytest.mark.parametrize("unit", ["cm", "inch", 3])
def test_bad_length_unit(trial_dir, unit):
    _edit(trial_dir / "trial.yaml", "length_unit: mm", f"length_unit: {unit}")
    _err(trial_dir, "'length_unit' must be mm or m")


def test_bad_frame_rate(trial_dir):
    _edit(trial_dir / "trial.yaml", "frame_rate_hz: 500.0", "frame_rate_hz: fast")
    _err(trial_dir, "'frame_rate_hz' must be a finite number")


def test_unknown_yaml_keys_kept_in_extra(trial_dir):
    with open(trial_dir / "trial.yaml", "a") as f:
        f.write("camera_count: 12\nweather: {wind: none}\n")
    tr = load_trial(trial_dir)
    assert tr.extra["camera_count"] == 12 and tr.extra["weather"] == {"wind": "none"}


def test_misnamed_column(trial_dir):
    _edit(trial_dir / "markers.csv", "g2_y", "g2_Y")
    msg = _err(trial_dir, r"markers\.csv:1: missing column\(s\) g2_y; expected columns frame, time_s, g1_x")
    assert "g6_z" in msg


def test_missing_command_column(trial_dir):
    _edit(trial_dir / "commands.csv", "servo_cmd_deg", "servo")
    _err(trial_dir, "expected columns time_s, rotor_speed_cmd_rpm, servo_cmd_deg")


def test_truth_missing_column(trial_dir):
    _edit(trial_dir / "truth.csv", "yaw_deg", "heading_deg")
    _err(trial_dir, r"truth\.csv:1: missing column\(s\) yaw_deg")


def test_non_number_cell_names_line_and_column(trial_dir):
    p = trial_dir / "markers.csv"
    lines = p.read_text().splitlines()
    cells = lines[3].split(",")
    cells[4] = "12.3abc"  # g1_z on file line 4, column 5
    lines[3] = ",".join(cells)
    p.write_text("\n".join(lines) + "\n")
    _err(trial_dir, r"markers\.csv:4:5: column 'g1_z': expected a number, got '12.3abc'")


def test_nan_literal_and_underscore_rejected(trial_dir):
    p = trial_dir / "commands.csv"
    s = p.read_text().splitlines()
    s[2] = "0.200000,nan,180"
    p.write_text("\n".join(s) + "\n")
    _err(trial_dir, r"commands\.csv:3:2: column 'rotor_speed_cmd_rpm': expected a finite number")
    s[2] = "0.200000,2_540,180"
    p.write_text("\n".join(s) + "\n")
    _err(trial_dir, r"commands\.csv:3:2: .*expected a number, got '2_540'")


def test_empty_cell_where_not_allowed(trial_dir):
    p = trial_dir / "commands.csv"
    s = p.read_text().splitlines()
    s[1] = "0.000000,,180"
    p.write_text("\n".join(s) + "\n")
    _err(trial_dir, r"commands\.csv:2:2: .*empty cells are not allowed")
    p2 = trial_dir / "markers.csv"
    s = p2.read_text().splitlines()
    s[7] = "6,," + s[7].split(",", 2)[2]
    p2.write_text("\n".join(s) + "\n")
    _err(trial_dir, r"markers\.csv:8:2: column 'time_s'")


def test_wrong_cell_count(trial_dir):
    p = trial_dir / "markers.csv"
    s = p.read_text().splitlines()
    s[9] = s[9].rsplit(",", 1)[0]
    p.write_text("\n".join(s) + "\n")
    _err(trial_dir, r"markers\.csv:10: expected 20 comma-separated cells as in the header, got 19")


def test_decreasing_time(trial_dir):
    p = trial_dir / "markers.csv"
    s = p.read_text().splitlines()
    s[20], s[21] = s[21], s[20]
    p.write_text("\n".join(s) + "\n")
    _err(trial_dir, r"markers\.csv:22: column '(frame|time_s)' must be increasing")


def test_decreasing_command_time(trial_dir):
    (trial_dir / "commands.csv").write_text("time_s,rotor_speed_cmd_rpm,servo_cmd_deg\n0.5,0,180\n0.2,100,180\n")
    _err(trial_dir, r"commands\.csv:3: column 'time_s' must be non-decreasing")


def test_duplicate_marker_time_is_error(trial_dir):
    p = trial_dir / "markers.csv"
    s = p.read_text().splitlines()
    c = s[31].split(",")
    c[1] = s[30].split(",")[1]
    s[31] = ",".join(c)
    p.write_text("\n".join(s) + "\n")
    _err(trial_dir, r"markers\.csv:32: column 'time_s' must be increasing")


def test_partially_occluded_marker(trial_dir):
    p = trial_dir / "markers.csv"
    s = p.read_text().splitlines()
    c = s[12].split(",")
    c[12] = ""  # g4_y only (columns: frame,time, g1 2..4, ..., g4 11..13)
    s[12] = ",".join(c)
    p.write_text("\n".join(s) + "\n")
    _err(trial_dir, r"markers\.csv:13: marker g4 is partly empty \(g4_y empty\)")


def test_non_integer_frame(trial_dir):
    p = trial_dir / "markers.csv"
    s = p.read_text().splitlines()
    s[4] = "3.5" + s[4][s[4].index(",") :]
    p.write_text("\n".join(s) + "\n")
    _err(trial_dir, r"markers\.csv:5:1: column 'frame': expected an integer")


def test_negative_rotor_command(trial_dir):
    (trial_dir / "commands.csv").write_text("time_s,rotor_speed_cmd_rpm,servo_cmd_deg\n0,-5,180\n")
    _err(trial_dir, r"commands\.csv:2:2: .*>= 0 rpm")


@pytest.mark.parametrize(
    "markers_cm, match",
    [
        ({"g1": [0, -6, 21], "g2": [6, 0, 21]}, "missing g3"),
        ({"g1": [0, -6, 21], "g2": [0, 0, 21], "g3": [0, 6, 21]}, "collinear"),
    ],
)
def test_bad_marker_layout(trial_dir, markers_cm, match):
    y = trial_dir / "trial.yaml"
    meta = yaml.safe_load(y.read_text())
    meta["markers_cm"] = markers_cm
    y.write_text(yaml.safe_dump(meta))
    _err(trial_dir, match)


def test_occlusions_gaps_and_jitter_are_normal(trial_dir):
    tr = load_trial(trial_dir)
    assert np.isnan(tr.markers[5, 1]).all() and np.isnan(tr.markers[17, 3]).all()
    assert np.isfinite(np.delete(tr.markers, [5, 17], axis=0)).all()
    assert np.any(np.diff(tr.frame) > 1)
    assert tr.n_frames == 200


def test_blank_lines_crlf_and_bom_tolerated(trial_dir):
    p = trial_dir / "commands.csv"
    p.write_bytes(b"\xef\xbb\xbftime_s,rotor_speed_cmd_rpm,servo_cmd_deg\r\n0.0,0,180\r\n\r\n0.2,2540,180\r\n")
    tr = load_trial(trial_dir)
    np.testing.assert_allclose(tr.cmd_time, [0.0, 0.2])


def test_bag_paths_dispatch(tmp_path, monkeypatch):
    assert is_bag_path(tmp_path / "run.mcap") and is_bag_path(tmp_path / "run.db3")
    b = tmp_path / "bag"
    b.mkdir()
    (b / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    assert is_bag_path(b) and not is_bag_path(tmp_path)
    import sys
    import types

    fake = types.ModuleType("rotochute_sim.trials.bags")
    fake.load_bag_trial = lambda path: ("bag", str(path))
    monkeypatch.setitem(sys.modules, "rotochute_sim.trials.bags", fake)
    assert load_trial(b) == ("bag", str(b))


def test_large_csv_round_trips(tmp_path):
    """A 100 000-frame take (200 s at 500 Hz) reads back whole, gaps in place (its speed is a bench figure)."""
    tr = make_trial(n=100_000, occlude=False, truth=False)
    tr.markers[::97, 2] = np.nan
    d = write_trial(tr, tmp_path / "big")
    back = load_trial(d)
    assert back.markers.shape == (100_000, 6, 3)
    assert np.isnan(back.markers[::97, 2]).all()
    np.testing.assert_allclose(back.markers[1::97], tr.markers[1::97], atol=1e-6)


def test_window_is_a_trial_of_its_own_frames_and_the_commands_in_force():
    """Trial.window keeps the frames in [t0, t1) on the trial's clock, starts its commands with the one in force at
    its first frame (rotor and servo, the servo also as the internal mass's start angle) and cuts the truth alike."""
    tr = make_trial(truth=True)
    tr.cmd_time = np.array([0.0, 0.2, 0.5])
    tr.rotor_cmd = np.array([0.0, 2540.0, 0.0]) * RPM
    tr.servo_cmd = np.array([math.pi, 0.5, 0.25])
    w = tr.window(0.3, 0.6, "part")
    inside = (tr.time >= 0.3) & (tr.time < 0.6)
    assert np.array_equal(w.time, tr.time[inside]) and np.array_equal(w.frame, tr.frame[inside])
    assert np.array_equal(w.markers, tr.markers[inside], equal_nan=True)
    assert w.name == "part" and w.extra["operator"] == "me" and w.extra["window_s"][0] == w.time[0]
    # the command in force at the first frame (0.2 s: 2540 rpm, 0.5 rad), then the later one
    assert np.allclose(w.cmd_time, [w.time[0], 0.5]) and np.allclose(w.rotor_cmd, [2540.0 * RPM, 0.0])
    assert np.allclose(w.servo_cmd, [0.5, 0.25]) and w.internal_mass == InternalMass(0.06, 0.5)
    for t in (0.35, 0.55):
        assert w.command_at(t) == tr.command_at(t)
    assert np.array_equal(w.truth["time_s"], tr.truth["time_s"][inside])
    assert np.array_equal(w.truth["u_m_s"], tr.truth["u_m_s"][inside])
    with pytest.raises(TrialError, match="no frame between"):
        tr.window(5.0, 6.0, "empty")


def test_fingerprint_names_the_recording_not_its_file(tmp_path):
    """A trial and its files read back share a fingerprint (rounded as written: 1 um, 1 us); renamed, still; one
    marker moved by 10 um, or another command, gives another."""
    import copy

    tr = make_trial()
    back = load_trial(write_trial(tr, tmp_path / "fp"))
    assert back.fingerprint() == tr.fingerprint()
    renamed = copy.copy(tr)
    renamed.name = "another name"
    assert renamed.fingerprint() == tr.fingerprint()
    moved = copy.deepcopy(tr)
    moved.markers[40, 2, 0] += 1e-5
    assert moved.fingerprint() != tr.fingerprint()
    cmd = copy.deepcopy(tr)
    cmd.rotor_cmd[1] *= 1.01
    assert cmd.fingerprint() != tr.fingerprint()
