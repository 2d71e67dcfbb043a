"""Reading a stand-alone ``commands.csv`` (CONVENTIONS.md section 3) into simulator commands.

The file is what was sent over the radio: ``time_s, rotor_speed_cmd_rpm, servo_cmd_deg``,
piecewise constant.  The CSV parsing is the trial reader's (:func:`trials.read_csv_columns`),
so a bad cell is reported the same way (file:line:column).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from rotochute_sim.errors import CommandError
from rotochute_sim.model.simulator import Commands
from rotochute_sim.trials.format import COMMAND_COLUMNS, RPM, Trial, read_csv_columns

__all__ = ["read_commands", "commands_from_columns", "commands_from_trial", "commands_to_columns", "through_radio"]


def read_commands(path: str | Path, psi_default: float = math.pi) -> Commands:
    """Piecewise-constant commands from a commands.csv (rpm, deg) as rad/s and rad; before the first row: motor off, servo at its first value."""
    p = Path(path)
    cols, lines = read_csv_columns(p, COMMAND_COLUMNS)
    return commands_from_columns(
        cols["time_s"],
        cols["rotor_speed_cmd_rpm"],
        cols["servo_cmd_deg"],
        lambda k, c: f"{p}:{lines[k]}:{c}: column '{COMMAND_COLUMNS[c - 1]}'",
    )


def commands_from_columns(
    t: np.ndarray, rpm: np.ndarray, deg: np.ndarray, where: Callable[[int, int], str] | None = None
) -> Commands:
    """Commands (rad/s, rad) from columns as sent: time s (non-decreasing, >= 0), rotor rpm (>= 0), servo deg (within +-360).

    ``where(row, column)`` names a bad cell in the error (default ``commands row R, column C``).
    """
    where = where or (lambda k, c: f"commands row {k}, column {c} ({COMMAND_COLUMNS[c - 1]})")
    t, rpm, deg = (np.asarray(v, dtype=float) for v in (t, rpm, deg))
    if t[0] < 0:
        raise CommandError(f"{where(0, 1)}: expected a time >= 0 s, got {t[0]:g}")
    back = np.flatnonzero(np.diff(t) < 0)
    if back.size:
        k = int(back[0]) + 1
        raise CommandError(f"{where(k, 1)} must be non-decreasing: {t[k]:g} after {t[k - 1]:g}")
    neg = np.flatnonzero(rpm < 0)
    if neg.size:
        k = int(neg[0])
        raise CommandError(f"{where(k, 2)}: expected a speed >= 0 rpm, got {rpm[k]:g}")
    big = np.flatnonzero(np.abs(deg) > 360.0)
    if big.size:
        k = int(big[0])
        raise CommandError(f"{where(k, 3)}: expected an angle within +-360 deg, got {deg[k]:g}")
    return _with_start(t, rpm * RPM, np.radians(deg))


def commands_from_trial(trial: Trial, radio: bool = True) -> Commands:
    """What the vehicle acts on (rad/s, rad): the trial's radio commands, through the Futaba link unless radio=False."""
    if len(trial.cmd_time) == 0:
        return Commands.constant(0.0, trial.internal_mass.psi_im)
    cmd = _with_start(
        np.asarray(trial.cmd_time, float),
        np.asarray(trial.rotor_cmd, float),
        np.asarray(trial.servo_cmd, float),
        psi0=trial.internal_mass.psi_im,
    )
    return through_radio(cmd, float(max(trial.time[-1], cmd.time_s[-1])) + 0.1) if radio else cmd


@functools.lru_cache(maxsize=1)
def _radio_params():
    """The shipped radio link parameters (params/radio.yaml), read once."""
    from rotochute_sim.sensing.radio import load_radio_params

    return load_radio_params()


def through_radio(cmd: Commands, t_end: float) -> Commands:
    """The receiver's outputs (rad/s, rad) for commands sent as ``cmd`` (CONVENTIONS.md: commands are as sent), to t_end s.

    The Futaba link (rotochute_sim.sensing.radio, params/radio.yaml) samples the channels each
    frame, quantizes them and delivers them a latency later; a command table is held by
    the transmitter (sent every frame), as the sim node sees a command source that repeats.
    The result is piecewise constant, changing at frame arrivals only.
    """
    from rotochute_sim.sensing.radio import FutabaLink

    p = _radio_params()
    link = FutabaLink.from_commands(
        cmd.time_s, cmd.rotor, cmd.psi, params=p, hold=True, servo_initial=float(cmd.psi[0])
    )
    arrivals = np.arange(p.frame_phase + p.latency, t_end + p.frame_period, p.frame_period)
    rotor, servo, _ = link.outputs(arrivals + 1e-9)
    t = np.r_[0.0, arrivals]
    rotor = np.r_[0.0, rotor]
    servo = np.r_[link.output(0.0)[1], servo]
    keep = np.r_[True, (np.diff(rotor) != 0) | (np.diff(servo) != 0)]
    return Commands(t[keep], rotor[keep], servo[keep])


def commands_to_columns(cmd: Commands) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time s, rotor rad/s, servo rad) arrays of a Commands, for a Trial's cmd_time, rotor_cmd, servo_cmd."""
    return (
        np.asarray(cmd.time_s, float).copy(),
        np.asarray(cmd.rotor, float).copy(),
        np.asarray(cmd.psi, float).copy(),
    )


def _with_start(t: np.ndarray, rotor: np.ndarray, psi: np.ndarray, psi0: float | None = None) -> Commands:
    if t[0] > 0:  # before the first row the motor is off (Trial.command_at does the same)
        p0 = psi[0] if psi0 is None else psi0
        t, rotor, psi = np.r_[0.0, t], np.r_[0.0, rotor], np.r_[p0, psi]
    return Commands(t.copy(), rotor.copy(), psi.copy())
