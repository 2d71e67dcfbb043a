"""`rotochute hop`: simulate one hop (or a drop) and write its plots and a CSV."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from rotochute_sim.errors import UserError
from rotochute_sim.model.params import RPM
from rotochute_sim.model.simulator import Commands, Simulator, Trajectory
from rotochute_sim.model.vehicle import InitialCondition, build_model


def configure_parser(p: argparse.ArgumentParser) -> None:
    """Options of `rotochute hop`."""
    p.add_argument(
        "--rpm", type=float, default=2540.0, help="commanded rotor speed, rpm (default 2540, the flight test)"
    )
    p.add_argument("--pulse", type=float, default=1.2, help="pulse width, s (default 1.2)")
    p.add_argument("--psi-im", type=float, default=180.0, help="internal-mass angle psi_IM, deg (default 180)")
    p.add_argument(
        "--init", default=None, help="start in the air instead of at rest: altitude=1.2,roll=4,... (m, deg, m/s, deg/s)"
    )
    p.add_argument("--duration", type=float, default=3.0, help="simulated time, s (default 3)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="change a parameter (file units), e.g. contact.mu=2.5",
    )
    p.add_argument("--params", action="append", default=[], metavar="overlay.yaml", help="parameter overlay")
    p.add_argument(
        "--effect", action="append", default=[], metavar="E", help="extra effect: library name or file.py:Class"
    )
    p.add_argument("--out", default="out/hop", help="folder for hop.csv and the plots (default out/hop)")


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


def run(args: argparse.Namespace) -> int:
    """Simulate, write hop.csv and hop.png, print the apex, range and peaks."""
    if not (args.rpm >= 0 and args.pulse >= 0 and args.duration > 0):
        raise UserError("--rpm and --pulse must be >= 0 and --duration > 0")
    model = build_model(args.params, args.set, args.effect)
    psi = np.radians(args.psi_im)
    if args.init:
        sim = Simulator(model, init=InitialCondition.parse(args.init))
    else:
        sim = Simulator(model, settle=False)
        sim.reset_on_ground(psi_im=psi)
    print(f"simulating {args.duration:.1f} s ({model.n_states} states, dt {model.dt * 1e3:.2f} ms)...", file=sys.stderr)
    tr = sim.run(Commands.pulse(args.rpm * RPM, args.pulse, psi=psi), args.duration, record_dt=0.005)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cols = np.column_stack(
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
    np.savetxt(
        out / "hop.csv",
        cols,
        delimiter=",",
        fmt="%.6g",
        header="time_s,x_m,y_m,z_m,roll_deg,pitch_deg,yaw_deg,u_mps,v_mps,w_mps,rotor_speed_rpm,thrust_N,power_W",
        comments="",
    )
    plots = hop_plots(tr, out, f"hop: {args.rpm:.0f} rpm for {args.pulse:.2f} s, psi_IM {args.psi_im:.0f} deg")
    i = int(np.argmax(tr.altitude))
    print(
        f"apex {tr.altitude[i] * 100:.1f} cm at {tr.t[i]:.2f} s; range {np.hypot(*tr.pos_I[-1, :2]):.2f} m; "
        f"peak thrust {tr.col('thrust').max():.3f} N; peak power {tr.col('power').max():.1f} W"
    )
    if "diverged" in tr.meta:
        print(f"warning: the integration diverged {tr.meta['diverged']}", file=sys.stderr)
    for p in [out / "hop.csv", *plots]:
        print(f"wrote {p}")
    return 0
