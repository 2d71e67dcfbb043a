"""FutabaLink: quantization, frame sampling, latency, failsafe, bad commands (rotochute_sim/radio.py)."""

import math

import numpy as np
import pytest

from rotochute_sim.errors import CommandError, ParamError
from rotochute_sim.model.params import params_dir
from rotochute_sim.sensing.radio import FutabaLink, load_radio_params

RPM = 2 * math.pi / 60


@pytest.fixture
def params():
    return load_radio_params()


def test_defaults_read_in_si(params):
    assert params.frame_period == pytest.approx(0.014)
    assert params.latency == pytest.approx(0.028)
    assert params.failsafe_time == pytest.approx(1.0)
    assert params.quantization_steps == 2048
    assert params.servo_min == pytest.approx(-math.pi) and params.servo_max == pytest.approx(math.pi)
    assert params.rotor_speed_max == pytest.approx(4500 * RPM)


def test_every_radio_param_has_value_unit_source():
    import yaml

    raw = yaml.safe_load((params_dir() / "radio.yaml").read_text())
    for key, entry in raw.items():
        assert set(entry) == {"value", "unit", "source"}, key
        assert entry["source"].strip(), key


def test_bad_radio_params_name_file_and_key():
    with pytest.raises(ParamError, match=r"radio\.yaml.*failsafe_time"):
        load_radio_params(failsafe_time=-1.0)
    with pytest.raises(ParamError, match="frame_rate"):
        load_radio_params(frame_rate=1.0)


def test_quantization_step_size(params):
    link = FutabaLink(params)
    span_r = params.rotor_speed_max - params.rotor_speed_min
    assert link.rotor_step == pytest.approx(span_r / 2048)
    assert link.servo_step == pytest.approx(2 * math.pi / 2048)
    # a value a third of a step above a level comes out on that level
    level = 1000 * link.rotor_step
    link.command(0.0, rotor=level + link.rotor_step / 3, servo=0.3 * link.servo_step)
    r, s, fs = link.output(1.0)
    assert not fs
    assert r == pytest.approx(level, abs=1e-12)
    assert s == pytest.approx(0.0, abs=1e-12)
    # outputs are always on the grid; ends and servo centre are representable
    for v in np.linspace(0, span_r, 37):
        link.command(2.0 + v * 1e-3, rotor=v)
    r_all, _, _ = link.outputs(np.linspace(2.1, 3.0, 50))
    k = r_all / link.rotor_step
    assert np.allclose(k, np.round(k), atol=1e-9)


def test_latency_and_frame_sampling(params):
    T, L = params.frame_period, params.latency
    link = FutabaLink(params)
    link.command(0.0, rotor=100.0, servo=0.0)
    assert link.output(L - 1e-6)[0] == 0.0  # frame 0 not yet at the receiver
    assert link.output(L)[0] == pytest.approx(100.0, abs=link.rotor_step)
    # a command between frames 10 and 11 is carried by frame 11 and seen at t_11 + latency
    t_cmd = 10 * T + 0.3 * T
    link.command(t_cmd, rotor=200.0)
    assert link.output(11 * T + L - 1e-6)[0] == pytest.approx(100.0, abs=link.rotor_step)
    assert link.output(t_cmd + L)[0] == pytest.approx(100.0, abs=link.rotor_step)
    assert link.output(11 * T + L)[0] == pytest.approx(200.0, abs=link.rotor_step)
    # a command exactly at a frame time is in that frame
    link.command(20 * T, servo=1.0)
    assert link.output(20 * T + L)[1] == pytest.approx(1.0, abs=link.servo_step)
    assert link.frame_time(20 * T + L + 0.5 * T) == pytest.approx(20 * T)


def test_failsafe_cut_after_silence_and_recovery(params):
    T, L = params.frame_period, params.latency
    link = FutabaLink(params)
    assert link.output(1.0)[2] is True  # no command yet: failsafe, motor off
    t = 0.0
    while t < 2.0:  # 50 Hz stream for 2 s
        link.command(t, rotor=300.0, servo=1.5)
        t += 0.02
    last = t - 0.02
    r, s, fs = link.output(last + 0.5)
    assert not fs and r > 299.0
    # silent: still running 1 s after the last command, off once a frame is > 1 s later
    assert link.output(last + 1.0 - T)[2] is False
    r, s, fs = link.output(last + 1.0 + T + L + 1e-6)
    assert fs is True and r == 0.0
    assert s == pytest.approx(1.5, abs=link.servo_step)  # servo holds
    # commands return: next frame after them + latency drives again
    t_back = last + 3.0
    link.command(t_back, rotor=250.0)
    r, s, fs = link.output(t_back + T + L)
    assert fs is False and r == pytest.approx(250.0, abs=link.rotor_step)


def test_servo_only_stream_cannot_keep_motor_running(params):
    link = FutabaLink(params)
    link.command(0.0, rotor=300.0, servo=0.0)
    for k in range(1, 200):
        link.command(0.02 * k, servo=0.01 * k)
    r, s, fs = link.output(4.5)
    assert fs and r == 0.0 and s == pytest.approx(1.99, abs=link.servo_step)


def test_hold_mode_for_command_tables(params):
    link = FutabaLink.from_commands(
        np.array([0.0, 0.2, 1.2]), np.array([0.0, 266.0, 0.0]), np.array([math.pi, math.pi, np.nan]), params
    )
    r, _, fs = link.outputs(np.array([0.1, 1.1, 1.5]))
    assert list(fs) == [False, False, False]
    assert r[1] == pytest.approx(266.0, abs=link.rotor_step) and r[2] == 0.0


def test_nan_and_inf_refused_previous_kept(params):
    warnings = []
    link = FutabaLink(params, on_warning=lambda key, msg: warnings.append((key, msg)))
    link.command(0.0, rotor=100.0, servo=0.5)
    link.command(0.1, rotor=float("nan"), servo=float("inf"))
    r, s, fs = link.output(0.5)
    assert r == pytest.approx(100.0, abs=link.rotor_step)
    assert s == pytest.approx(0.5, abs=link.servo_step)
    assert link.n_rejected == 2
    assert [k for k, _ in warnings] == ["rejected_rotor", "rejected_servo"]
    assert "nan" in warnings[0][1] and "t=0.100000" in warnings[0][1]
    # a NaN stream does not count as commands: failsafe follows
    for k in range(1, 100):
        link.command(0.1 + 0.02 * k, rotor=float("nan"))
    assert link.output(2.5)[2] is True


def test_out_of_range_clamped_with_warning(params):
    warnings, texts = [], []
    link = FutabaLink(params, on_warning=lambda key, msg: (warnings.append(key), texts.append(msg)))
    link.command(0.0, rotor=1e4, servo=-4.0)
    # said in the units commands are written in too (commands.csv: rpm, deg)
    assert "(95493 rpm)" in texts[0] and "clamped to 471.239 (4500 rpm)" in texts[0], texts[0]
    assert "(-229.183 deg)" in texts[1] and "(-180 deg)" in texts[1], texts[1]
    r, s, _ = link.output(0.5)
    assert r == pytest.approx(params.rotor_speed_max)
    assert s == pytest.approx(-math.pi)
    link.command(0.1, rotor=-5.0)
    assert link.output(0.5)[0] == 0.0
    assert warnings == ["clamped_rotor", "clamped_servo", "clamped_rotor"]
    assert link.n_clamped == 3


def test_bad_command_types_and_times_raise(params):
    link = FutabaLink(params)
    with pytest.raises(CommandError, match="not a number"):
        link.command(0.0, rotor="fast")
    link.command(1.0, rotor=1.0)
    with pytest.raises(CommandError, match="backwards"):
        link.command(0.5, rotor=1.0)
    with pytest.raises(CommandError, match="not finite"):
        link.command(float("nan"), rotor=1.0)


def test_deterministic_and_forget_before(params):
    def run():
        link = FutabaLink(params)
        for k in range(500):
            link.command(0.013 * k, rotor=(k % 40) * 10.0, servo=math.sin(k / 30))
        return link

    a, b = run(), run()
    ts = np.linspace(0, 7, 300)
    ra = a.outputs(ts)
    assert all(np.array_equal(x, y) for x, y in zip(ra, b.outputs(ts)))
    b.forget_before(4.0)
    assert len(b._rotor_t) < 500
    late = ts[ts >= 4.0]
    assert all(np.array_equal(x, y) for x, y in zip(a.outputs(late), b.outputs(late)))
