"""Command profiles: the paper's Fig. 20 hop sequence or a commands.csv, as arrays.

Pure numpy (no ROS). A profile is piecewise constant, like commands.csv
(docs/CONVENTIONS.md section 3): from ``time_s[i]`` on, rotor speed ``rotor_rad_s[i]`` and
internal-mass angle ``servo_rad[i]`` hold. Its numbers live in params/profiles.yaml.

``fig20`` (section V): for hop k = 1..4 (2800, 3200, 3600, 4000 rpm; psi_IM 0, -90,
180, 90 deg), the internal mass is commanded ``fig20_servo_lead`` (1.5 s) before the
pulse with the motor off, the rotor runs at the hop's speed for ``fig20_pulse_width``
(1 s), then the motor is off for ``fig20_settle_time`` (5 s) of fall, landing and
settling. Row times: 0, 1.5, 2.5 | 7.5, 9.0, 10.0 | ... and a last row (motor off) at
the end of the last settle time, 30 s, which marks the profile's end.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rotochute_sim.errors import CommandError
from rotochute_sim.model.params import Params, load_params

__all__ = ["PROFILE_NAMES", "fig20_commands", "profile_commands", "profile_end_time"]

PROFILE_NAMES = ("fig20",)


def fig20_commands(P: Params | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fig. 20 hop sequence: (row times s, rotor speed commands rad/s, internal-mass angles rad)."""
    P = P if P is not None else load_params()
    pr = P["profiles"]
    speeds = np.atleast_1d(np.asarray(pr["fig20_rotor_speed"], dtype=float))
    psis = np.atleast_1d(np.asarray(pr["fig20_psi_im"], dtype=float))
    where = P.entry("profiles.fig20_rotor_speed").file
    if speeds.shape != psis.shape:
        raise CommandError(
            f"{where}: 'fig20_rotor_speed' and 'fig20_psi_im' need the same length, got {speeds.size} and {psis.size}"
        )
    lead, width, settle = (float(pr[k]) for k in ("fig20_servo_lead", "fig20_pulse_width", "fig20_settle_time"))
    for key, v in (("fig20_servo_lead", lead), ("fig20_pulse_width", width), ("fig20_settle_time", settle)):
        if not v > 0:
            raise CommandError(f"{where}: '{key}' must be > 0 s, got {v}")
    if np.any(speeds < 0):
        raise CommandError(f"{where}: 'fig20_rotor_speed' must be >= 0 rpm")
    t, rot, srv = [], [], []
    t0 = 0.0
    for w, psi in zip(speeds, psis):
        t += [t0, t0 + lead, t0 + lead + width]
        rot += [0.0, w, 0.0]
        srv += [psi, psi, psi]
        t0 += lead + width + settle
    t.append(t0)
    rot.append(0.0)
    srv.append(srv[-1])
    return np.array(t), np.array(rot), np.array(srv)


def profile_commands(name_or_csv: str | Path, P: Params | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(row times s, rotor speed commands rad/s, internal-mass angles rad) of a named profile or a commands.csv."""
    name = str(name_or_csv)
    if name in PROFILE_NAMES:
        return fig20_commands(P)
    path = Path(name)
    if path.suffix.lower() != ".csv" and not path.exists():
        raise CommandError(
            f"unknown profile '{name}': expected one of {', '.join(PROFILE_NAMES)} "
            f"or a commands.csv file (time_s,rotor_speed_cmd_rpm,servo_cmd_deg)"
        )
    from rotochute_sim.trials.commands import read_commands

    cmd = read_commands(path)
    return (
        np.asarray(cmd.time_s, float).copy(),
        np.asarray(cmd.rotor, float).copy(),
        np.asarray(cmd.psi, float).copy(),
    )


def profile_end_time(name_or_csv: str | Path, time_s: np.ndarray, P: Params | None = None) -> float:
    """Time (s) at which publishing a profile ends: its last row for fig20, last row + csv_tail for a CSV."""
    if str(name_or_csv) in PROFILE_NAMES:
        return float(time_s[-1])
    P = P if P is not None else load_params()
    return float(time_s[-1]) + float(P.get("profiles.csv_tail"))
