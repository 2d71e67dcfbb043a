"""Step-size convergence study: a hop's apex and a drop test's first bounce at dt, dt/2, dt/4.

Run: python bench/convergence.py  (prints a table; the README quotes it).
"""

from __future__ import annotations

import sys

import numpy as np

from rotochute_sim.model.simulator import Commands, Simulator
from rotochute_sim.model.vehicle import InitialCondition, build_model


def hop_apex(dt: float) -> float:
    """Apex (m) of a 1 s, 2800 rpm hop from rest."""
    sim = Simulator(build_model(), dt=dt)
    tr = sim.run(Commands.pulse(2800 * np.pi / 30, 1.0), 2.2, record_dt=dt)
    return float(tr.altitude.max())


def drop_bounce(dt: float) -> float:
    """First bounce apex (m) of a 1.2 m drop, rotor off, slightly tilted."""
    sim = Simulator(build_model(), dt=dt, init=InitialCondition(altitude=1.2, roll=np.radians(3), pitch=np.radians(5)))
    tr = sim.run(None, 1.4, record_dt=dt)
    alt = tr.altitude
    i_low = int(np.argmin(alt[: int(0.8 / dt)]))  # impact: lowest point of the first contact
    return float(alt[i_low:].max())


def main() -> int:
    """Print apex and bounce for three step sizes and the change from halving."""
    rows = []
    for dt in (1e-3, 5e-4, 2.5e-4):
        rows.append((dt, hop_apex(dt), drop_bounce(dt)))
        print(
            f"dt = {dt * 1e3:.3f} ms: hop apex {rows[-1][1] * 1e3:9.3f} mm, drop bounce {rows[-1][2] * 1e3:9.3f} mm",
            file=sys.stderr,
        )
    print("| dt (ms) | hop apex (mm) | change on halving (mm) | drop bounce (mm) | change on halving (mm) |")
    print("|---|---|---|---|---|")
    for i, (dt, apex, bounce) in enumerate(rows):
        da = "" if i == 0 else f"{(apex - rows[i - 1][1]) * 1e3:+.3f}"
        db = "" if i == 0 else f"{(bounce - rows[i - 1][2]) * 1e3:+.3f}"
        print(f"| {dt * 1e3:.3f} | {apex * 1e3:.3f} | {da} | {bounce * 1e3:.3f} | {db} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
