"""`rotochute simulate`: a trial as a Vicon records it, from the model (cmd_simulate.simulate_trial and the CLI)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rotochute_sim.cli.main import main as cli_main
from rotochute_sim.cli.simulate import simulate_trial
from rotochute_sim.model.simulator import Commands
from rotochute_sim.model.vehicle import InitialCondition, build_model
from rotochute_sim.trials.format import write_trial
from rotochute_sim.trials.load import load_trial

RPM = math.pi / 30.0


@pytest.fixture(scope="module")
def model():
    return build_model()


def _write_commands(path, rows):
    path.write_text("time_s,rotor_speed_cmd_rpm,servo_cmd_deg\n" + "".join(f"{t},{r},{s}\n" for t, r, s in rows))
    return path


def test_settled_trial_is_rigid_and_at_rest(model, tmp_path):
    """Noise-free markers keep the layout's rigid distances; at rest the truth sits at the model's resting altitude."""
    tr = simulate_trial(model, Commands.constant(0.0, math.pi), rate_hz=500, noise_m=0.0, duration=0.2, name="rest")
    assert tr.n_frames == 101 and np.allclose(np.diff(tr.time), 0.002)
    back = load_trial(write_trial(tr, tmp_path / "rest"))
    assert back.n_frames == 101 and back.truth is not None
    m = back.markers
    i1, i3, i6 = (back.layout.index(n) for n in ("g1", "g3", "g6"))
    # g1-g3 are 12 cm apart, g1-g6 sqrt(6^2 + 20.5^2) cm (default layout); markers.csv keeps 0.001 mm
    assert np.allclose(np.linalg.norm(m[:, i3] - m[:, i1], axis=1), 0.12, atol=2e-6)
    assert np.allclose(np.linalg.norm(m[:, i6] - m[:, i1], axis=1), math.hypot(0.06, 0.205), atol=2e-6)
    z = back.truth["z_m"]
    assert abs(z[0] - model.resting_altitude(math.pi)) < 2e-3  # cushion pressed in ~1 mm
    assert np.ptp(z) < 1e-5 and np.all(back.truth["rotor_speed_rpm"] == 0)


def test_cli_drop_init_noise_and_occlusion(tmp_path):
    """--init puts the truth where told (m, deg); --noise-mm is the per-axis std; --occlusion empties that share of markers."""
    cmd = _write_commands(tmp_path / "c.csv", [(0.0, 0, 180)])
    base = ["simulate", "--commands", str(cmd), "--init", "altitude=1.2,roll=4,pitch=-3", "--duration", "0.3"]
    assert cli_main(base + ["--noise-mm", "0", "--out", str(tmp_path / "clean")]) == 0
    assert (
        cli_main(base + ["--noise-mm", "0.5", "--occlusion", "0.1", "--seed", "3", "--out", str(tmp_path / "noisy")])
        == 0
    )
    clean, noisy = load_trial(tmp_path / "clean"), load_trial(tmp_path / "noisy")
    t0 = clean.truth
    assert t0["z_m"][0] == pytest.approx(1.2, abs=1e-9)
    assert t0["roll_deg"][0] == pytest.approx(4.0, abs=1e-6) and t0["pitch_deg"][0] == pytest.approx(-3.0, abs=1e-6)
    # free fall: 0.3 s later the mass center is about g t^2 / 2 = 0.44 m lower (drag is small at < 3 m/s)
    assert 1.2 - t0["z_m"][-1] == pytest.approx(0.5 * 9.81 * 0.3**2, rel=0.03)
    d = (noisy.markers - clean.markers).ravel()
    occluded = np.isnan(noisy.markers[..., 0])
    # 151 frames x 6 markers x 3 axes ~ 2400 visible values: the sample std is within ~3 % (1 sigma) of 0.5 mm
    assert np.nanstd(d) == pytest.approx(0.5e-3, rel=0.1)
    # 906 marker-frames at 10 %: binomial std 1 %
    assert occluded.mean() == pytest.approx(0.1, abs=0.035)


def test_bad_commands_file_is_one_line_error(tmp_path, capsys):
    """A malformed commands.csv names the file, line and column; a negative speed is refused."""
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,rotor_speed_cmd_rpm,servo_cmd_deg\n0.0,0,180\n0.2,fast,180\n")
    assert cli_main(["simulate", "--commands", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "bad.csv:3:2" in err and "rotor_speed_cmd_rpm" in err
    neg = _write_commands(tmp_path / "neg.csv", [(0.0, -5, 180)])
    assert cli_main(["simulate", "--commands", str(neg), "--out", str(tmp_path / "o")]) == 2
    assert ">= 0 rpm" in capsys.readouterr().err
    ok = _write_commands(tmp_path / "ok.csv", [(0.0, 0, 180)])
    assert cli_main(["simulate", "--commands", str(ok), "--init", "altitude=one", "--out", str(tmp_path / "o")]) == 2
    assert "--init" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_rate_not_multiple_of_dt_interpolates(model):
    """At 300 Hz (frame period not a multiple of dt) the frames still sit at k/300 s and follow the free fall."""
    tr = simulate_trial(
        model,
        Commands.constant(0.0, math.pi),
        init=InitialCondition(altitude=1.0),
        rate_hz=300,
        noise_m=0.0,
        duration=0.2,
    )
    assert np.allclose(tr.time, np.arange(61) / 300.0)
    ref = simulate_trial(
        model,
        Commands.constant(0.0, math.pi),
        init=InitialCondition(altitude=1.0),
        rate_hz=2000,
        noise_m=0.0,
        duration=0.2,
    )  # every dt: exact samples
    # frames 3j (t = j/100 s) coincide with the 2000 Hz frames 20j; between them interpolation errs < 0.1 mm
    for key in ("z_m", "roll_deg", "vz_m_s"):
        assert np.allclose(tr.truth[key][::3], ref.truth[key][::20], atol=1e-9)
    z_mid = np.interp(tr.time, ref.time, ref.truth["z_m"])
    assert np.max(np.abs(tr.truth["z_m"] - z_mid)) < 1e-4
    assert 1.0 - tr.truth["z_m"][-1] == pytest.approx(0.5 * 9.81 * 0.2**2, rel=0.03)  # free fall, light drag


def test_cli_library_effect_compiled_equals_it_from_a_users_file(tmp_path, capsys):
    """`simulate --effect climb_inflow` (compiled) writes the truth the same effect from a user's file (Python) writes."""
    eff = tmp_path / "mine.py"
    eff.write_text(
        "from rotochute_sim.effects.library import ClimbInflow\n"
        "class Mine(ClimbInflow):\n    name = 'mine'\n    def loads(self, s):\n        return super().loads(s)\n"
    )
    cmd = _write_commands(tmp_path / "c.csv", [(0.0, 3000, 180), (0.15, 0, 180)])
    base = ["simulate", "--commands", str(cmd), "--init", "altitude=1.0,vz=2,roll=5", "--duration", "0.3"]
    base += ["--noise-mm", "0", "--set", "integrator.adaptive=0"]  # the Python path takes fixed steps
    assert cli_main(base + ["--effect", "climb_inflow:k=0.2", "--out", str(tmp_path / "lib")]) == 0
    assert "x real time on one core" in capsys.readouterr().err  # the model's own step time
    assert cli_main(base + ["--effect", f"{eff}:Mine:k=0.2", "--out", str(tmp_path / "user")]) == 0
    a, b = load_trial(tmp_path / "lib").truth, load_trial(tmp_path / "user").truth
    without = tmp_path / "none"
    assert cli_main(base + ["--out", str(without)]) == 0
    c = load_trial(without).truth
    for k in ("z_m", "x_m", "roll_deg", "w_m_s"):
        np.testing.assert_allclose(a[k], b[k], rtol=0, atol=2e-8)  # same sums to rounding; truth.csv keeps 10 digits
    assert abs(a["z_m"][-1] - c["z_m"][-1]) > 1e-4  # and the effect did something


def test_an_output_path_that_cannot_be_written_is_one_line_error_before_any_work(tmp_path, capsys, monkeypatch):
    """--out/--report that name a file where a folder is needed, a folder where a file is, or a missing folder stop
    the command at once (exit 2, the option and path named), before the trial is even read; a path the system
    refuses later (a trial folder's file taken by a folder) is one line too, not a traceback."""
    import rotochute_sim.cli.fit as cli_fit

    afile = tmp_path / "afile"
    afile.write_text("x")
    monkeypatch.setattr(cli_fit, "run", lambda args: pytest.fail("the fit ran"))  # nothing runs before the check
    cases = [
        (["fit", "T", "--effect", "climb_inflow", "--out", str(tmp_path / "nope" / "f.yaml")], "does not exist"),
        (["fit", "T", "--effect", "climb_inflow", "--out", str(tmp_path)], "is a folder"),
        (["fit", "T", "--effect", "climb_inflow", "--report", str(afile / "sub")], "is a file, not a folder"),
        (["simulate", "--commands", "c.csv", "--out", str(afile)], "is a file, not a folder"),
        (["hop", "--out", str(afile)], "is a file, not a folder"),
    ]
    for argv, why in cases:
        assert cli_main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and why in err[0] and ("--out" in err[0] or "--report" in err[0]), (argv, err)
    ok = _write_commands(tmp_path / "ok.csv", [(0.0, 0, 180)])
    (tmp_path / "t" / "markers.csv").mkdir(parents=True)  # where the trial's file must go
    argv = ["simulate", "--commands", str(ok), "--duration", "0.1", "--out", str(tmp_path / "t"), "--force"]
    assert cli_main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err and "markers.csv" in err[-1] and "Traceback" not in "".join(err), err


def test_hop_refuses_what_cannot_be_flown_and_a_clamped_command_says_what_it_clamped(tmp_path, capsys):
    """rotochute hop: a speed above the transmitter's full throttle, psi_IM beyond a turn, a start below the ground
    are one line each (exit 2, nothing written); the model's own clamp of a command names only what it clamped, in
    the user's units too."""
    from rotochute_sim.model.simulator import Simulator

    for argv, why in [
        (["--rpm", "99999"], "--rpm: rpm 99999 is above the transmitter's full throttle, 4500 rpm"),
        (["--rpm", "-2540"], "--rpm: rpm must not be negative"),
        (["--psi-im", "720"], "--psi-im: psi_im_deg must be within +-360 deg"),
        (["--rpm", "0", "--init", "altitude=-1"], "the mass centre's height above the ground (m) must be >= 0"),
        (["--duration", "0"], "--duration must be > 0 s"),
    ]:
        assert cli_main(["hop", *argv, "--out", str(tmp_path / "h")]) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and why in err[0], (argv, err)
    assert not (tmp_path / "h").exists()
    sim = Simulator(build_model())
    with pytest.warns(UserWarning) as got:
        sim.set_commands(300.0, math.radians(400.0))
    msg = str(got[0].message)
    assert "psi_IM" in msg and "400 deg" in msg and "rotor" not in msg, msg


def test_simulate_will_not_replace_a_trial_without_force(tmp_path, capsys):
    """A folder that already holds a trial (perhaps the only copy of a measurement) is not overwritten: one line
    naming --force, the trial untouched; with --force it is replaced."""
    ok = _write_commands(tmp_path / "ok.csv", [(0.0, 0, 180)])
    base = ["simulate", "--commands", str(ok), "--duration", "0.1", "--out", str(tmp_path / "T")]
    assert cli_main([*base, "--seed", "1"]) == 0
    first = (tmp_path / "T" / "markers.csv").read_text()
    capsys.readouterr()
    assert cli_main([*base, "--seed", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "already holds a trial" in err[0] and "--force" in err[0], err
    assert (tmp_path / "T" / "markers.csv").read_text() == first
    assert cli_main([*base, "--seed", "2", "--force"]) == 0
    assert (tmp_path / "T" / "markers.csv").read_text() != first


def test_a_reader_that_goes_away_ends_the_command_quietly(tmp_path):
    """`rotochute ... | head`: the pipe closed under a command's output ends it with 141 (128 + SIGPIPE) and no
    traceback, as a pipe's tools end."""
    import subprocess
    import sys

    ok = _write_commands(tmp_path / "ok.csv", [(0.0, 0, 180)])
    py = [sys.executable, "-m", "rotochute_sim.cli"]
    subprocess.run(
        [*py, "simulate", "--commands", str(ok), "--duration", "0.5", "--out", str(tmp_path / "T")],
        check=True,
        capture_output=True,
    )
    cmd = [*py, "compare", str(tmp_path / "T"), "--json"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.read(1)
    p.stdout.close()  # the reader goes away after one byte
    err = p.stderr.read().decode()
    assert p.wait() in (0, 141) and "Traceback" not in err, err


def test_hop_flies_the_hop_reproduce_and_sweep_fly(tmp_path):
    """`rotochute hop --rpm 3200 --pulse 1 --psi-im -90` is Fig. 20's hop 2 as reproduce reads it (H2, the mass
    centre's apex) and as a sweep's run flies it: one way to fly a hop, its throttle ramp and settled start
    included. Until 2026-12-25 the hop command stepped straight to the speed from a rest of its own: apex 1.889 m
    where reproduce's H2 is 1.704 m."""
    from rotochute_sim.model.params import RPM
    from rotochute_sim.scenarios import reproduce

    argv = ["hop", "--rpm", "3200", "--pulse", "1", "--psi-im", "-90", "--duration", "4", "--out", str(tmp_path)]
    assert cli_main(argv) == 0
    z = np.loadtxt(tmp_path / "hop.csv", delimiter=",", skiprows=1)[:, 3]
    r, _ = reproduce.run_hop(build_model(), 3200 * RPM, math.radians(-90.0), 1.0, 4.0, record_dt=0.005)
    assert z.max() == pytest.approx(r["max_altitude"], rel=1e-5)  # hop.csv's 6 significant figures
