"""One hop (or a drop) of the model: ``rotochute hop``'s run, its CSV, its figure and its one-line summary.

    tr = run_hop(model, rpm=2800, pulse_s=1.0, psi_im_deg=180, duration_s=3.0)
    write_hop_csv(tr, "out/hop/hop.csv"); hop_plots(tr, Path("out/hop"), "hop"); print(hop_text(tr))

The run is the paper's hop as ``rotochute reproduce`` and ``rotochute sweep`` fly it (reproduce.run_hop: the
plain Simulator, commands applied directly, no radio link; the rotor speed command ramped up to the hop's speed
as params/scenarios.yaml hop_ramp_* give it), from rest on the cushion (settled with the internal mass at psi_IM)
or from an initial condition, recorded every 5 ms.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rotochute_sim.model.params import RPM
from rotochute_sim.model.simulator import Trajectory
from rotochute_sim.model.vehicle import InitialCondition, Model
from rotochute_sim.scenarios.reproduce import run_hop as paper_hop

__all__ = ["HOP_COLUMNS", "run_hop", "hop_columns", "write_hop_csv", "hop_plots", "hop_text"]

#: hop.csv's columns (world frame: y = -paper y, z = altitude)
HOP_COLUMNS = "time_s,x_m,y_m,z_m,roll_deg,pitch_deg,yaw_deg,u_mps,v_mps,w_mps,rotor_speed_rpm,thrust_N,power_W"


#: |psi_IM| a hop may be commanded, deg (as a trial's commands.csv, trials.commands)
PSI_LIMIT_DEG = 360.0


def hop_setting_problem(model: Model, name: str, value: float) -> str | None:
    """Why a hop's command setting cannot be flown, or None: a rotor speed above the transmitter's full throttle
    (radio.rotor_speed_max, rpm) or below 0, a negative pulse width (s) or drop altitude (m), psi_IM beyond
    +-PSI_LIMIT_DEG (deg)."""
    if not np.isfinite(value):
        return f"{name} must be a finite number, got {value}"
    if name in ("rpm", "pulse_s", "drop_altitude_m") and value < 0:
        return f"{name} must not be negative, got {value:g}"
    top = float(model.params.get("radio.rotor_speed_max")) / RPM
    if name == "rpm" and value > top + 1e-6:
        return (
            f"rpm {value:g} is above the transmitter's full throttle, {top:.0f} rpm (radio.rotor_speed_max in "
            f"params/radio.yaml; --set radio.rotor_speed_max=... for another radio)"
        )
    if name == "psi_im_deg" and abs(value) > PSI_LIMIT_DEG:
        return f"psi_im_deg must be within +-{PSI_LIMIT_DEG:.0f} deg, got {value:g}"
    return None


def run_hop(
    model: Model,
    rpm: float,
    pulse_s: float,
    psi_im_deg: float,
    duration_s: float,
    init: InitialCondition | None = None,
    record_dt: float = 0.005,
) -> Trajectory:
    """The model's hop as the paper flies one (reproduce.run_hop, as sweep's runs): from rest (settled) or from
    ``init``, the rotor speed command ramped up to ``rpm`` (scenarios.hop_ramp_*) for ``pulse_s`` s with the internal
    mass at psi_im_deg, for duration_s s; recorded every record_dt s."""
    return paper_hop(model, rpm * RPM, np.radians(psi_im_deg), pulse_s, duration_s, record_dt, init)[1]


def hop_columns(tr: Trajectory) -> np.ndarray:
    """The run as hop.csv's columns (HOP_COLUMNS: s, m, deg, m/s, rpm, N, W), one row per sample."""
    return np.column_stack(
        [
            tr.t,
            tr.pos_I[:, 0],
            -tr.pos_I[:, 1],
            tr.altitude,
            np.degrees(tr.euler),
            tr.vel_B,
            tr.rotor_speed / RPM,
            tr.col("thrust"),
            tr.col("power"),
        ]
    )


def write_hop_csv(tr: Trajectory, path: str | Path) -> Path:
    """Write hop.csv (HOP_COLUMNS, 6 significant figures) at path."""
    np.savetxt(path, hop_columns(tr), delimiter=",", fmt="%.6g", header=HOP_COLUMNS, comments="")
    return Path(path)


def hop_plots(tr: Trajectory, out: Path, title: str) -> list[Path]:
    """Altitude, range, attitude, velocities, rotor speed, thrust and power against time (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [
        ("altitude (cm)", [(tr.altitude * 100, "altitude")]),
        ("position (m)", [(tr.pos_I[:, 0], "range x"), (tr.pos_I[:, 1], "cross range y")]),
        ("attitude (deg)", [(np.degrees(tr.euler[:, 0]), "roll"), (np.degrees(tr.euler[:, 1]), "pitch")]),
        ("body velocity (m/s)", [(tr.vel_B[:, 0], "u"), (tr.vel_B[:, 2], "w")]),
        ("rotor speed (rpm)", [(tr.rotor_speed / RPM, "rotor"), (tr.rotor_cmd / RPM, "command")]),
        ("thrust (N) / power (W/10)", [(tr.col("thrust"), "thrust"), (tr.col("power") / 10, "power/10")]),
    ]
    fig, axes = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    for ax, (label, series) in zip(axes.ravel(), panels):
        for y, name in series:
            ax.plot(tr.t, y, label=name)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.suptitle(title)
    fig.tight_layout()
    path = out / "hop.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return [path]


def hop_text(tr: Trajectory) -> str:
    """'apex 93.6 cm at 1.52 s; range 0.91 m; peak thrust 1.207 N; peak power 21.6 W'."""
    i = int(np.argmax(tr.altitude))
    return (
        f"apex {tr.altitude[i] * 100:.1f} cm at {tr.t[i]:.2f} s; range {np.hypot(*tr.pos_I[-1, :2]):.2f} m; "
        f"peak thrust {tr.col('thrust').max():.3f} N; peak power {tr.col('power').max():.1f} W"
    )
