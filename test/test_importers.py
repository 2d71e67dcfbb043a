"""Motion-capture exports (Vicon Nexus, OptiTrack Motive, Vicon Tracker) written from a simulated trial, imported back.

The exports are written to each vendor's published layout from a short simulated hop (gaps,
a subject prefix on every label, frame numbers not starting at 1, a Devices section before the
Trajectories, Motive's Y-up metres); imported, they must give the compare errors of the native trial
they came from to 0.1 mm.  Each malformed file gets its one-line error and exit 2 through the CLI.
"""

from __future__ import annotations

import argparse
import copy
import math

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from rotochute_sim.analysis.channels import CHANNELS
from rotochute_sim.analysis.compare import compare_trial, compare_trials, summary_text
from rotochute_sim.cli.common import add_trial_arguments, trials_from_args
from rotochute_sim.cli.main import main as cli_main
from rotochute_sim.errors import TrialError
from rotochute_sim.model.frames import D, paper_to_world
from rotochute_sim.model.simulator import Commands
from rotochute_sim.model.vehicle import build_model
from rotochute_sim.sensing.estimator import pose_from_markers
from rotochute_sim.trials.format import read_trial_dir, write_trial
from rotochute_sim.trials.load import load_trial
from rotochute_sim.trials.synthetic import simulate_trial

RPM = math.pi / 30.0
SUBJECT = "Rotochute"
#: the file's marker order differs from the trial's; the exports carry one marker the vehicle has not
ORDER = ("g6", "g2", "g1", "g5", "g3", "g4")
POS_TOL_MM = 0.1  # the tolerance on compare errors of an import vs its native trial


# ---- the simulated take ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def model():
    return build_model()


@pytest.fixture(scope="module")
def native(model, tmp_path_factory):
    """A 1.2 s hop (rotor 0.2-0.6 s) with 0.5 mm noise and 2 % occlusions, written and read back as a trial directory."""
    for rpm in (3500, 4000, 4500, 5000, 6000):
        cmd = Commands(np.array([0.0, 0.2, 0.6]), np.array([0.0, rpm * RPM, 0.0]), np.full(3, math.pi))
        tr = simulate_trial(model, cmd, noise_m=5e-4, occlusion=0.02, seed=3, duration=1.2, name="hop")
        if tr.truth["z_m"].max() > 0.2:  # a real hop: lift-off, flight, landing
            d = write_trial(tr, tmp_path_factory.mktemp("native") / "hop")
            return load_trial(d), d
    pytest.fail("no rotor speed up to 6000 rpm makes a hop: thrust parameters?")


@pytest.fixture(scope="module")
def native_cmp(native, model):
    return compare_trial(native[0], model)


def _cells(v: np.ndarray, fmt: str = "%.6f") -> list[str]:
    return ["" if not np.isfinite(x) else fmt % x for x in v]


def _marker(trial, name: str) -> np.ndarray:
    return trial.markers[:, trial.marker_names.index(name), :]


def write_nexus(
    trial, path, first_frame=1001, devices=True, subject=SUBJECT, order=ORDER, rate=None, extra_marker=True
):
    """A Vicon Nexus CSV export of the trial: Devices (2 sub frames a frame), Trajectories (mm, Z up), Model Outputs."""
    rate = trial.frame_rate_hz if rate is None else rate
    frames = trial.frame + first_frame
    lines = []
    if devices:
        lines += ["Devices", f"{2 * rate:g}", ",,Force Plate 1 - Force,,", "Frame,Sub Frame,Fx,Fy,Fz", ",,N,N,N"]
        lines += [f"{f},{s},0,0,{0.9 + 0.01 * s:.3f}" for f in frames for s in range(2)]
        lines.append("")
    names = [f"{subject}:{n}" for n in order] + ([f"{subject}:antenna"] if extra_marker else [])
    lines += ["Trajectories", f"{rate:g}", ",," + ",".join(f"{n},," for n in names)]
    lines += ["Frame,Sub Frame," + ",".join(["X,Y,Z"] * len(names)), ",," + ",".join(["mm,mm,mm"] * len(names))]
    for k, f in enumerate(frames):
        row = [str(f), "0"]
        for n in order:
            row += _cells(_marker(trial, n)[k] * 1e3)
        if extra_marker:
            row += _cells(_marker(trial, "g6")[k] * 1e3 + np.array([0.0, 0.0, 30.0]))
        lines.append(",".join(row))
    lines += ["", "Model Outputs", f"{rate:g}", ",,Rotochute:Angle,,", "Frame,Sub Frame,X,Y,Z", ",,deg,deg,deg"]
    lines += [f"{f},0,0,0,0" for f in frames[:5]]
    path.write_text("\n".join(lines) + "\n")
    return path


def write_motive(trial, path, first_frame=250, units="Meters", rate_line=None):
    """An OptiTrack Motive CSV export (format 1.23): Y up, metres; rigid body, Marker and Rigid Body Marker columns."""
    scale = {"Meters": 1.0, "Millimeters": 1e3}[units]
    rate = trial.frame_rate_hz
    frames = trial.frame + first_frame
    n = len(frames)
    meta = (
        f"Format Version,1.23,Take Name,hop,Take Notes,,Capture Frame Rate,{rate:.6f},"
        f"Export Frame Rate,{rate if rate_line is None else rate_line:.6f},Capture Start Time,2026-12-15 10.00.00.000 AM,"
        f"Total Frames in Take,{n},Total Exported Frames,{n},Rotation Type,Quaternion,Length Units,{units},"
        "Coordinate Space,Global"
    )
    kinds, names, ids, qty, heads = ["", "Type"], ["", "Name"], ["", "ID"], ["", ""], ["Frame", "Time (Seconds)"]
    cols = []  # (kind, name, quantity, axes, (N, k) data)
    pose = np.column_stack([np.zeros((n, 3)), np.ones(n), _marker(trial, "g6") * 0.0])
    cols.append(("Rigid Body", SUBJECT, "Rotation", "XYZW", pose[:, :4]))
    cols.append(("Rigid Body", SUBJECT, "Position", "XYZ", pose[:, 4:]))
    cols.append(("Rigid Body", SUBJECT, "Mean Marker Error", " ", np.zeros((n, 1))))

    def motive_axes(m):  # world Z up -> Motive Y up: x = X, y = Z, z = -Y
        return np.column_stack([m[:, 0], m[:, 2], -m[:, 1]])

    for nm in ORDER:
        cols.append(("Marker", f"{SUBJECT}:{nm}", "Position", "XYZ", motive_axes(_marker(trial, nm))))
    for nm in ("g1", "g2", "g3", "g6"):  # the solve's markers: 2 mm off, must not be taken over the measured ones
        cols.append(("Rigid Body Marker", f"{SUBJECT}:{nm}", "Position", "XYZ", motive_axes(_marker(trial, nm)) + 2e-3))
    cols.append(("Marker", "Unlabeled 1001", "Position", "XYZ", motive_axes(_marker(trial, "g1")) + 0.3))
    for kind, name, q, axes, _ in cols:
        for a in axes:
            kinds.append(kind)
            names.append(name)
            ids.append("1" if kind == "Rigid Body" else "A1B2")
            qty.append(q)
            heads.append(a.strip())
    data = np.column_stack([c[4] for c in cols])
    lines = [meta, "", ",".join(kinds), ",".join(names), ",".join(ids), ",".join(qty), ",".join(heads)]
    for k, f in enumerate(frames):
        t = (f - frames[0]) / rate
        lines.append(
            ",".join([str(f), f"{t:.6f}"] + _cells(data[k] * np.where(np.arange(data.shape[1]) < 7, 1, scale)))
        )
    path.write_text("\n".join(lines) + "\n")
    return path


def body_markers_only(trial):
    """A copy of the trial without its rotor markers (a Tracker object is made of the body-fixed ones)."""
    out = copy.copy(trial)
    out.markers = trial.markers.copy()
    for n in trial.layout.rotor_names:
        out.markers[:, trial.marker_names.index(n), :] = np.nan
    return out


def tracker_pose(trial):
    """Per frame the pose a Tracker object at F (base_link axes) reports: the rigid fit of the body markers; NaN where none."""
    T, r_F, _, ok = pose_from_markers(body_markers_only(trial).markers, trial.layout, np.zeros(3))
    R_w = D @ T @ D  # base_link -> world
    rv = np.degrees(Rotation.from_matrix(R_w).as_rotvec())
    pos = paper_to_world(r_F) * 1e3
    out = np.column_stack([rv, pos])
    out[~ok] = np.nan
    return out


def write_tracker(trial, path, first_frame=40, obj=f"{SUBJECT}:{SUBJECT}", pose=None):
    """A Vicon Tracker object CSV: Objects section, helical angles in deg, translations in mm; a second object (the wand)."""
    pose = tracker_pose(trial) if pose is None else pose
    frames = trial.frame + first_frame
    lines = ["Objects", f"{trial.frame_rate_hz:g}"]
    lines.append(f",,Global Angle Wand:Wand,,,Global Position Wand:Wand,,,Global Angle {obj},,,Global Position {obj},,")
    lines += ["Frame,Sub Frame," + ",".join(["RX,RY,RZ,TX,TY,TZ"] * 2), ",," + ",".join(["deg,deg,deg,mm,mm,mm"] * 2)]
    for k, f in enumerate(frames):
        lines.append(",".join([str(f), "0", "0", "0", "0", "100", "200", "0"] + _cells(pose[k])))
    path.write_text("\n".join(lines) + "\n")
    return path


# ---- round trips -------------------------------------------------------------------------------
def _same_compare(tc, ref, channels):
    """Imported vs native comparison: position error RMS and the error of each channel agree (0.1 mm, 1e-3 in the others)."""
    assert tc.position_error["all"].rms == pytest.approx(ref.position_error["all"].rms, abs=POS_TOL_MM)
    assert tc.attitude_error["all"].rms == pytest.approx(ref.attitude_error["all"].rms, abs=1e-3)
    np.testing.assert_array_equal(tc.valid, ref.valid)
    for key in channels:
        tol = POS_TOL_MM if key.endswith("_mm") else 1e-3
        e, e0 = tc.error(key), ref.error(key)
        assert np.nanmax(np.abs(e - e0)) < tol, key
        assert tc.errors[key]["all"].rms == pytest.approx(ref.errors[key]["all"].rms, abs=tol), key


ALL = [c.key for c in CHANNELS]
POSE = [c.key for c in CHANNELS if c.group != "rotor"]


def test_nexus_round_trip(native, native_cmp, model, tmp_path):
    """Devices first, subject prefix, frames from 1001, gaps, shuffled columns: the native trial's markers, times and errors."""
    trial, d = native
    f = write_nexus(trial, tmp_path / "take.csv")
    imp = load_trial(f, fmt="vicon-nexus", commands=d / "commands.csv")
    np.testing.assert_array_equal(imp.frame, trial.frame + 1001)
    np.testing.assert_allclose(imp.time, trial.time, atol=1e-9)
    np.testing.assert_array_equal(np.isnan(imp.markers), np.isnan(trial.markers))
    assert np.isnan(trial.markers).any()  # the take has gaps
    np.testing.assert_allclose(imp.markers, trial.markers, atol=1e-8, equal_nan=True)
    assert imp.extra["imported"]["file"] == "take.csv" and imp.extra["imported"]["columns"]["g1"] == "Rotochute:g1"
    assert "channels_absent" not in imp.extra
    _same_compare(compare_trial(imp, model), native_cmp, ALL)


def test_semicolon_separated_export(native, tmp_path):
    """The same Nexus export re-saved with ';' between the cells reads the same."""
    trial, d = native
    f = write_nexus(trial, tmp_path / "take.csv")
    g = tmp_path / "semi.csv"
    g.write_text(f.read_text().replace(",", ";"))
    a = load_trial(f, fmt="vicon-nexus", commands=d / "commands.csv")
    b = load_trial(g, fmt="vicon-nexus", commands=d / "commands.csv")
    np.testing.assert_array_equal(a.markers, b.markers)


def test_motive_round_trip_y_up_metres(native, native_cmp, model, tmp_path):
    """Y up, metres, frames from 250; Marker columns taken over the Rigid Body Markers of the same names."""
    trial, d = native
    f = write_motive(trial, tmp_path / "take.csv")
    imp = load_trial(f, fmt="motive", commands=d / "commands.csv")
    np.testing.assert_array_equal(imp.frame, trial.frame + 250)
    np.testing.assert_allclose(imp.time, trial.time, atol=1e-6)
    np.testing.assert_allclose(imp.markers, trial.markers, atol=1e-6, equal_nan=True)  # Motive writes 1 um
    assert imp.extra["imported"]["columns"]["g1"] == "Marker Rotochute:g1"
    assert imp.extra["imported"]["metadata"]["header"]["Length Units"] == "Meters"
    _same_compare(compare_trial(imp, model), native_cmp, ALL)
    # with the file's axes taken as Z up the vehicle lies on its side: the axes option is what turns it
    side = load_trial(f, fmt="motive", commands=d / "commands.csv", up="z")
    np.testing.assert_allclose(side.markers[:, :, 1], trial.markers[:, :, 2], atol=1e-6)


def test_motive_millimetres_and_units_option(native, tmp_path):
    """A Motive export in millimetres is converted; --units that contradicts the file's Length Units is refused."""
    trial, d = native
    f = write_motive(trial, tmp_path / "take.csv", units="Millimeters")
    imp = load_trial(f, fmt="motive", commands=d / "commands.csv", units="mm")
    np.testing.assert_allclose(imp.markers, trial.markers, atol=1e-6, equal_nan=True)
    with pytest.raises(
        TrialError, match=r"take.csv:1:\d+: the file says its lengths are in Millimeters, --units says m"
    ):
        load_trial(f, fmt="motive", commands=d / "commands.csv", units="m")


def test_tracker_pose_only(native, native_cmp, model, tmp_path):
    """A Tracker object export: pose channels as the native trial's, rotor speed absent and said to be."""
    trial, d = native
    f = write_tracker(trial, tmp_path / "objects.csv")
    imp = load_trial(f, fmt="vicon-tracker", commands=d / "commands.csv")
    assert imp.extra["channels_absent"] == ["rotor_speed"]
    for n in imp.layout.rotor_names:
        assert np.isnan(_marker(imp, n)).all()
    tc = compare_trial(imp, model)
    # Without a rotor measurement a start takes the commanded rotor speed (the estimator's fill); the native
    # trial without its rotor markers is the like-for-like reference, whatever the start: its compare errors
    # are the import's to 0.1 mm; the native trial's own position error too (a start at rest needs no rotor)
    assert tc.start.init.rotor_speed == pytest.approx(float(trial.command_at(tc.start.t0)[0]))
    assert tc.position_error["all"].rms == pytest.approx(native_cmp.position_error["all"].rms, abs=POS_TOL_MM)
    ref = compare_trial(body_markers_only(trial), model)
    _same_compare(tc, ref, POSE)
    # the measured pose is the native trial's own where its body markers give one (elsewhere the native
    # estimate had the rotor shaft to help; a Tracker object is made of the body markers; the rates near
    # those frames differ by the differencing window); tolerance: the export's 1e-6 mm, 1e-6 deg
    both = ref.valid & native_cmp.valid
    assert both.sum() >= 0.95 * native_cmp.valid.sum()
    for c in CHANNELS:
        if c.group in ("position", "attitude"):
            np.testing.assert_allclose(tc.measured[c.key][both], native_cmp.measured[c.key][both], atol=1e-4)
    assert tc.errors["rotor_speed_rpm"]["all"].n == 0 and native_cmp.errors["rotor_speed_rpm"]["all"].n > 0
    comp = compare_trials([imp], model)
    assert comp.to_json()["trials"][0]["channels_absent"] == ["rotor_speed"]
    assert "not measured: rotor_speed" in summary_text(comp)
    # diagnose's pose of the marker body: the same as from the native body markers
    from rotochute_sim.analysis.replay import measure
    from rotochute_sim.analysis.residuals import marker_pose

    p, p0 = marker_pose(measure(imp, model)), marker_pose(measure(body_markers_only(trial), model))
    np.testing.assert_array_equal(p.valid, p0.valid)
    np.testing.assert_allclose(p.pos_F_I, p0.pos_F_I, atol=1e-6)


def test_tracker_euler_and_object_origin(native, tmp_path):
    """Euler XYZ angles (rotation option) and an object origin away from F (layout file) give the same markers."""
    trial, d = native
    pose = tracker_pose(trial)
    ok = np.isfinite(pose).all(axis=1)
    origin_F = np.array([0.0, 0.0, 0.21])  # object origin on the base plane, m from F
    R = Rotation.from_rotvec(np.radians(pose[ok, :3]))
    pose[ok, :3] = R.as_euler("XYZ", degrees=True)
    pose[ok, 3:] += R.apply(D @ origin_F) * 1e3  # the origin in world, mm
    f = write_tracker(trial, tmp_path / "objects.csv", pose=pose)
    lay = tmp_path / "layout.yaml"
    lay.write_text(yaml.safe_dump({"object_origin_cm": [0.0, 0.0, 21.0]}))
    a = load_trial(f, fmt="vicon-tracker", commands=d / "commands.csv", rotation="euler-xyz", layout=lay)
    b = load_trial(write_tracker(trial, tmp_path / "o2.csv"), fmt="vicon-tracker", commands=d / "commands.csv")
    np.testing.assert_allclose(a.markers, b.markers, atol=1e-8, equal_nan=True)
    # a Y-up export: positions and the object's axes both in the turned frame (p = A^T p_w, R = A^T R_w A)
    A = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    pose = tracker_pose(trial)
    R = Rotation.from_rotvec(np.radians(pose[ok, :3])).as_matrix()
    pose[ok, :3] = np.degrees(Rotation.from_matrix(A.T @ R @ A).as_rotvec())
    pose[ok, 3:] = pose[ok, 3:] @ A  # row vectors: (A^T p)^T = p^T A
    c = load_trial(
        write_tracker(trial, tmp_path / "o3.csv", pose=pose), fmt="vicon-tracker", commands=d / "commands.csv", up="y"
    )
    np.testing.assert_allclose(c.markers, b.markers, atol=1e-8, equal_nan=True)


def test_cli_import_writes_a_trial_with_the_files_metadata(native, tmp_path, capsys):
    """`rotochute import` writes a rotochute-trial/1 directory: the markers, the layout and the original file's name and metadata."""
    trial, d = native
    f = write_nexus(trial, tmp_path / "take 7.csv")
    out = tmp_path / "imported"
    assert cli_main(["import", "vicon-nexus", str(f), "--commands", str(d / "commands.csv"), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "g1 <- 'Rotochute:g1'" in err and "antenna" in err  # the choice, explained; the unused column named
    back = read_trial_dir(out)
    np.testing.assert_allclose(back.markers, trial.markers, atol=2e-6, equal_nan=True)  # markers.csv: 0.001 mm
    meta = yaml.safe_load((out / "trial.yaml").read_text())
    assert meta["imported"]["file"] == "take 7.csv" and meta["imported"]["format"] == "vicon-nexus"
    assert meta["imported"]["metadata"]["sections"] == {
        "Devices": 1,
        "Trajectories": 2 * len(trial.frame) + 7,
        "Model Outputs": 3 * len(trial.frame) + 13,
    }
    assert meta["markers_cm"]["g1"] == [0.0, -6.0, 21.0] and meta["internal_mass"]["psi_im_deg"] == 180.0
    # the pose-only import keeps saying what it lacks once written
    out2 = tmp_path / "pose"
    ft = write_tracker(trial, tmp_path / "objects.csv")
    assert (
        cli_main(["import", "vicon-tracker", str(ft), "--commands", str(d / "commands.csv"), "--out", str(out2)]) == 0
    )
    assert "not measured: rotor_speed" in capsys.readouterr().err
    assert read_trial_dir(out2).extra["channels_absent"] == ["rotor_speed"]


def test_trial_options_reach_the_importer(native, tmp_path, capsys):
    """--format/--commands/--map/--t0 of the analysis commands' shared options load an export on the fly."""
    trial, d = native
    f = write_nexus(trial, tmp_path / "take.csv", subject="Veh", order=ORDER)
    text = f.read_text().replace("Veh:g1,", "Veh:left,").replace("Veh:g2,", "Veh:front,")
    f.write_text(text)
    p = argparse.ArgumentParser()
    add_trial_arguments(p)
    args = p.parse_args(
        [
            str(f),
            "--format",
            "vicon-nexus",
            "--commands",
            str(d / "commands.csv"),
            "--map",
            "g1=left,g2=Veh:front",
            "--t0",
            "0.5",
        ]
    )
    (imp,) = trials_from_args(args, "compare")
    np.testing.assert_allclose(imp.time, trial.time + 0.5, atol=1e-9)
    np.testing.assert_allclose(imp.markers, trial.markers, atol=1e-8, equal_nan=True)
    assert "--map g1=left" in capsys.readouterr().err
    with pytest.raises(TrialError, match="no column for base marker.*g1, g2.*Veh:left"):
        load_trial(f, fmt="vicon-nexus", commands=d / "commands.csv")
    args = p.parse_args([str(d), "--up", "y"])
    with pytest.raises(Exception, match="--up: only for motion-capture exports"):
        trials_from_args(args, "compare")


# ---- malformed files: one line, exit 2 ----------------------------------------------------------
def _nexus_lines(trial, **kw):
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as t:
        return write_nexus(trial, Path(t) / "x.csv", **kw).read_text().splitlines()


def _set_cell(lines, i, j, value):
    cells = lines[i].split(",")
    cells[j] = value
    lines[i] = ",".join(cells)


def _malformed(name, trial, tmp_path):
    """(format, file text, expected 'line:col' or None, text in the message) of one malformed case."""
    n = len(trial.frame)
    tr0 = 2 * n + 6  # 0-based row of the Trajectories line after the Devices section
    lines = _nexus_lines(trial)
    if name == "no trajectories section":
        return "vicon-nexus", "\n".join(lines[: tr0 - 1]), None, "no 'Trajectories' section"
    if name == "label not lined up":
        cells = lines[tr0 + 2].split(",")
        cells[5], cells[6] = "", cells[5]  # Rotochute:g2 moved one column right, over the Y
        lines[tr0 + 2] = ",".join(cells)
        return "vicon-nexus", "\n".join(lines), f"{tr0 + 3}:6", "the label row does not line up with its X,Y,Z"
    if name == "rate disagrees with devices":
        lines[tr0 + 1] = "250"
        return "vicon-nexus", "\n".join(lines), f"{tr0 + 2}:1", "disagrees with the frame numbers of the Devices"
    if name == "duplicated frame":
        _set_cell(lines, tr0 + 5 + 40, 0, lines[tr0 + 5 + 39].split(",")[0])
        return "vicon-nexus", "\n".join(lines), f"{tr0 + 5 + 41}:1", "duplicated frame"
    if name == "backward frame":
        _set_cell(lines, tr0 + 5 + 40, 0, "1000")
        return "vicon-nexus", "\n".join(lines), f"{tr0 + 5 + 41}:1", "frame goes backward"
    if name == "marker absent":
        j = 2 + 3 * ORDER.index("g4")
        for i in range(tr0 + 5, tr0 + 5 + n):
            for k in range(3):
                _set_cell(lines, i, j + k, "")
        return "vicon-nexus", "\n".join(lines), f"{tr0 + 3}:{j + 1}", "absent from the whole take"
    if name == "ambiguous name":
        lines = _nexus_lines(trial, devices=False)
        lines[2] = lines[2].replace("Rotochute:antenna", "Spare:g1")
        return "vicon-nexus", "\n".join(lines), "3", "marker g1 is ambiguous: 'Rotochute:g1'"
    if name == "motive rate disagrees":
        p = write_motive(trial, tmp_path / "m.csv", rate_line=trial.frame_rate_hz / 2)
        return "motive", p.read_text(), "9:2", "disagrees with the frame numbers: frame 251 is at 0.002000 s"
    if name == "motive missing name row":
        text = write_motive(trial, tmp_path / "m.csv").read_text().splitlines()
        del text[3]
        return "motive", "\n".join(text), "6", "missing the 'Name' header row"
    if name == "motive not lined up":
        text = write_motive(trial, tmp_path / "m.csv").read_text().splitlines()
        j = text[3].split(",").index(f"{SUBJECT}:g2")
        _set_cell(text, 3, j + 1, f"{SUBJECT}:g1")
        return "motive", "\n".join(text), f"4:{j + 2}", "label row does not line up"
    if name == "tracker object absent":
        pose = np.full((n, 6), np.nan)
        text = write_tracker(trial, tmp_path / "t.csv", pose=pose).read_text()
        return "vicon-tracker", text, "3:9", "absent from the whole take"
    if name == "tracker missing section":
        text = write_tracker(trial, tmp_path / "t.csv").read_text().replace("Objects\n", "Trajectories\n", 1)
        return (
            "vicon-tracker",
            text,
            None,
            "no 'Objects' section (a line 'Objects', then the frame rate); sections found: Trajectories (line 1)",
        )
    if name == "partly empty cell":
        _set_cell(lines, tr0 + 5 + 7, 2 + 3 * ORDER.index("g1") + 1, "")
        return "vicon-nexus", "\n".join(lines), f"{tr0 + 5 + 8}:{3 + 3 * ORDER.index('g1') + 1}", "partly empty"
    if name == "not a number":
        _set_cell(lines, tr0 + 5 + 9, 2, "12.3.4")
        return "vicon-nexus", "\n".join(lines), f"{tr0 + 5 + 10}:3", "expected a number or an empty cell, got '12.3.4'"
    if name == "rate not a number":
        lines[tr0 + 1] = "abc"
        return "vicon-nexus", "\n".join(lines), f"{tr0 + 2}:1", "needs its frame rate (Hz) on the next line, got 'abc'"
    if name == "units row missing":
        del lines[tr0 + 4]
        return "vicon-nexus", "\n".join(lines), f"{tr0 + 5}:3", "is the units row missing?"
    if name == "line cut short":
        last = tr0 + 5 + n - 1
        lines[last] = ",".join(lines[last].split(",")[:7])
        return "vicon-nexus", "\n".join(lines), f"{last + 1}", "the line is cut short: 7 of the"
    if name == "values beyond the heads":
        width = len(lines[tr0 + 3].rstrip(",").split(","))
        lines[tr0 + 5 + 3] += ",1.5,2.5"
        return "vicon-nexus", "\n".join(lines), f"{tr0 + 5 + 4}:{width + 1}", "values beyond the"
    raise AssertionError(name)


CASES = [
    "no trajectories section",
    "label not lined up",
    "rate disagrees with devices",
    "duplicated frame",
    "backward frame",
    "marker absent",
    "ambiguous name",
    "motive rate disagrees",
    "motive missing name row",
    "motive not lined up",
    "tracker object absent",
    "tracker missing section",
    "partly empty cell",
    "not a number",
    "rate not a number",
    "units row missing",
    "line cut short",
    "values beyond the heads",
]


@pytest.mark.parametrize("case", CASES)
def test_malformed_export_one_line_exit_2(case, native, tmp_path, capsys):
    """Each malformed export: exit 2 and one error line naming the file, the line and column, and what is wrong."""
    trial, d = native
    fmt, text, where, what = _malformed(case, trial, tmp_path)
    f = tmp_path / "bad.csv"
    f.write_text(text + "\n")
    rc = cli_main(["import", fmt, str(f), "--commands", str(d / "commands.csv"), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    last = err[-1]
    prefix = f"rotochute import: error: {f}" + (f":{where}:" if where else ":")
    assert last.startswith(prefix), last
    assert what in last, last
    assert not (tmp_path / "out").exists()


def test_tracker_start_in_powered_flight_takes_the_commanded_rotor_speed(model, tmp_path):
    """A pose-only take that starts in flight with the rotor on: the model's rotor starts at the command, not at 0."""
    from rotochute_sim.model.vehicle import InitialCondition

    rpm = 3000.0
    init = InitialCondition.parse(f"altitude=1.0,rotor_speed={rpm:g}")
    cmd = Commands(np.array([0.0]), np.array([rpm * RPM]), np.array([math.pi]))
    d = write_trial(simulate_trial(model, cmd, init=init, noise_m=5e-4, seed=5, duration=0.4), tmp_path / "drop")
    trial = load_trial(d)
    imp = load_trial(write_tracker(trial, tmp_path / "o.csv"), fmt="vicon-tracker", commands=d / "commands.csv")
    tc, ref = compare_trial(imp, model), compare_trial(trial, model)
    assert tc.start.mode == ref.start.mode == "measured"
    assert tc.start.init.rotor_speed == pytest.approx(rpm * RPM)
    # a model whose rotor started from rest instead falls away from the measured motion by ~300 mm here
    # (measured 2026-12-15), against ~13 mm from the command
    assert tc.position_error["all"].rms < 30.0


@pytest.mark.slow
def test_diagnose_runs_on_a_pose_only_trial(native, model, tmp_path):
    """diagnose works from the pose channels alone (it rebuilds the motion from the body markers)."""
    from rotochute_sim.analysis.diagnose import diagnose

    trial, d = native
    imp = load_trial(write_tracker(trial, tmp_path / "o.csv"), fmt="vicon-tracker", commands=d / "commands.csv")
    res = diagnose([imp], model, with_params=False, quiet=True)
    ref = diagnose([body_markers_only(trial)], model, with_params=False, quiet=True)
    assert res.candidates and math.isfinite(res.before["rms_position_mm"])
    assert res.before["rms_position_mm"] == pytest.approx(ref.before["rms_position_mm"], abs=POS_TOL_MM)
    # the noise floors need the marker noise, which rigid placed markers do not show: the import estimates it
    assert imp.extra["pose_only"]["marker_noise_mm"] == pytest.approx(0.5, rel=0.2)  # the take's 0.5 mm
    assert res.before["weighted_position_mm"] == pytest.approx(ref.before["weighted_position_mm"], rel=0.2)


def test_map_none_leaves_a_marker_out(native, tmp_path):
    """--map g4=none,g5=none: rotor markers not taken (their columns ignored); the trial then lacks the rotor speed and says so."""
    trial, d = native
    f = write_nexus(trial, tmp_path / "take.csv")
    imp = load_trial(f, fmt="vicon-nexus", commands=d / "commands.csv", marker_map="g4=none,g5=none")
    assert np.isnan(_marker(imp, "g4")).all() and np.isnan(_marker(imp, "g5")).all()
    np.testing.assert_allclose(_marker(imp, "g1"), _marker(trial, "g1"), atol=1e-8, equal_nan=True)
    assert imp.extra["channels_absent"] == ["rotor_speed"] and imp.extra["imported"]["markers_absent"] == ["g4", "g5"]
    with pytest.raises(TrialError, match="--map: unknown marker 'g7'"):
        load_trial(f, fmt="vicon-nexus", commands=d / "commands.csv", marker_map="g7=x")


def test_compare_cli_reads_exports_on_the_fly(native, tmp_path, capsys):
    """`rotochute compare --format FORMAT --commands c.csv FILE`: the native trial's overall errors, to 0.1 mm."""
    import json

    trial, d = native
    assert cli_main(["compare", "--json", str(d)]) == 0
    ref = json.loads(capsys.readouterr().out)["overall"]
    files = {
        "vicon-nexus": write_nexus(trial, tmp_path / "n.csv"),
        "motive": write_motive(trial, tmp_path / "m.csv"),
        "vicon-tracker": write_tracker(trial, tmp_path / "t.csv"),
    }
    for fmt, f in files.items():
        assert cli_main(["compare", "--json", "--format", fmt, "--commands", str(d / "commands.csv"), str(f)]) == 0
        cap = capsys.readouterr()
        got = json.loads(cap.out)
        assert got["overall"]["rms_position_mm"] == pytest.approx(ref["rms_position_mm"], abs=POS_TOL_MM), fmt
        assert got["overall"]["rms_attitude_deg"] == pytest.approx(ref["rms_attitude_deg"], abs=0.01), fmt
        said = "not measured in this trial: rotor_speed" in cap.err
        assert said == (fmt == "vicon-tracker") and ("channels_absent" in got["trials"][0]) == said


def test_an_export_that_states_no_unit_is_read_as_mm_and_says_so(native, tmp_path):
    """An empty units row: the lengths are read as mm, with a warning naming --units (not silently); a commands file
    that is not there is 'file not found', without a trial folder's list of files."""
    from rotochute_sim.trials.commands import read_commands
    from rotochute_sim.trials.load import load_trial

    trial, d = native
    n = len(trial.frame)
    tr0 = 2 * n + 6
    lines = _nexus_lines(trial)
    lines[tr0 + 4] = ",".join("" for _ in lines[tr0 + 4].split(","))
    f = tmp_path / "nounits.csv"
    f.write_text("\n".join(lines) + "\n")
    with pytest.warns(UserWarning, match="states no length unit: read as mm"):
        got = load_trial(f, fmt="vicon-nexus", commands=d / "commands.csv")
    np.testing.assert_allclose(got.markers, trial.markers, atol=1e-5)  # mm, as written
    with pytest.raises(Exception, match=r"nope.csv: file not found$"):
        read_commands(tmp_path / "nope.csv")
