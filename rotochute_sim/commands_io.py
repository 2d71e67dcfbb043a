"""Reading a stand-alone ``commands.csv`` (CONVENTIONS.md section 3) into simulator commands.

The file is what was sent over the radio: ``time_s, rotor_speed_cmd_rpm, servo_cmd_deg``,
piecewise constant.  The CSV parsing is the trial reader's (:func:`trials.read_csv_columns`),
so a bad cell is reported the same way (file:line:column).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from rotochute_sim.errors import CommandError
from rotochute_sim.simulator import Commands
from rotochute_sim.trials import COMMAND_COLUMNS, RPM, Trial, read_csv_columns

__all__ = ["read_commands", "commands_from_trial", "commands_to_columns"]


def read_commands(path: str | Path, psi_default: float = math.pi) -> Commands:
    """Piecewise-constant commands from a commands.csv (rpm, deg) as rad/s and rad; before the first row: motor off, servo at its first value."""
    p = Path(path)
    cols, lines = read_csv_columns(p, COMMAND_COLUMNS)
    t, rpm, deg = cols["time_s"], cols["rotor_speed_cmd_rpm"], cols["servo_cmd_deg"]
    if t[0] < 0:
        raise CommandError(f"{p}:{lines[0]}:1: column 'time_s': expected a time >= 0 s, got {t[0]:g}")
    back = np.flatnonzero(np.diff(t) < 0)
    if back.size:
        k = int(back[0]) + 1
        raise CommandError(f"{p}:{lines[k]}:1: column 'time_s' must be non-decreasing: {t[k]:g} after {t[k - 1]:g}")
    neg = np.flatnonzero(rpm < 0)
    if neg.size:
        k = int(neg[0])
        raise CommandError(f"{p}:{lines[k]}:2: column 'rotor_speed_cmd_rpm': expected a speed >= 0 rpm, got {rpm[k]:g}")
    big = np.flatnonzero(np.abs(deg) > 360.0)
    if big.size:
        k = int(big[0])
        raise CommandError(f"{p}:{lines[k]}:3: column 'servo_cmd_deg': expected an angle within +-360 deg, got {deg[k]:g}")
    return _with_start(t, rpm * RPM, np.radians(deg))


def commands_from_trial(trial: Trial) -> Commands:
    """The trial's radio commands as simulator commands (rad/s, rad), with the trial's start values before its first row."""
    if len(trial.cmd_time) == 0:
        return Commands.constant(0.0, trial.internal_mass.psi_im)
    return _with_start(np.asarray(trial.cmd_time, float), np.asarray(trial.rotor_cmd, float),
                       np.asarray(trial.servo_cmd, float), psi0=trial.internal_mass.psi_im)


def commands_to_columns(cmd: Commands) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time s, rotor rad/s, servo rad) arrays of a Commands, for a Trial's cmd_time, rotor_cmd, servo_cmd."""
    return (np.asarray(cmd.time_s, float).copy(), np.asarray(cmd.rotor, float).copy(),
            np.asarray(cmd.psi, float).copy())


def _with_start(t: np.ndarray, rotor: np.ndarray, psi: np.ndarray, psi0: float | None = None) -> Commands:
    if t[0] > 0:  # before the first row the motor is off (Trial.command_at does the same)
        p0 = psi[0] if psi0 is None else psi0
        t, rotor, psi = np.r_[0.0, t], np.r_[0.0, rotor], np.r_[p0, psi]
    return Commands(t.copy(), rotor.copy(), psi.copy())
