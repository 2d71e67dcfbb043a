"""Commands as the vehicle gets them: through the emulated Futaba link (frames, quantization, latency)."""

import numpy as np
import pytest

from rotochute_sim.model.simulator import Commands
from rotochute_sim.sensing.radio import load_radio_params
from rotochute_sim.trials.commands import through_radio


def test_through_radio_delays_to_the_next_frame_plus_latency_and_quantizes():
    p = load_radio_params()
    cmd = Commands(np.array([0.0, 0.5, 1.5]), np.array([0.0, 300.0, 0.0]), np.array([np.pi, np.pi, -1.0]))
    out = through_radio(cmd, 2.0)
    first_frame = np.ceil((0.5 - p.frame_phase) / p.frame_period - 1e-9) * p.frame_period + p.frame_phase
    i_on = int(np.argmax(out.rotor > 0))
    assert out.time_s[i_on] == pytest.approx(first_frame + p.latency, abs=1e-9)
    step = (p.rotor_speed_max - p.rotor_speed_min) / p.quantization_steps
    assert abs(out.rotor[i_on] - 300.0) <= step / 2 + 1e-12
    i_off = int(np.argmax((out.time_s > out.time_s[i_on]) & (out.rotor == 0)))
    assert out.time_s[i_off] > 1.5 + p.latency - 1e-9
    assert out.psi[-1] == pytest.approx(-1.0, abs=np.pi / p.quantization_steps + 1e-12)
    assert np.all(np.diff(out.time_s) > 0)
