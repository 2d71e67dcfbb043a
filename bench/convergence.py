"""Step-size convergence study: a hop's apex and a drop test's first bounce at dt, dt/2, dt/4,
and the step control in flight against fixed 0.25 ms steps (a 3200 rpm hop's apex and touchdown point).

Run: python bench/convergence.py  (prints two tables and the distances beside their 1 mm target; the README quotes them).

A ground start rests on the cushion first; its rest pose is found at the model's step
(integrator.dt) for every run, so the runs below differ in their integration only.
"""

from __future__ import annotations

import sys

import numpy as np

from rotochute_sim.model.frames import T_IB
from rotochute_sim.model.simulator import Commands, Simulator, Trajectory
from rotochute_sim.model.vehicle import InitialCondition, Model, build_model

FIXED = ["integrator.adaptive=0"]


def hop_apex(dt: float) -> float:
    """Apex (m) of a 1 s, 2800 rpm hop from rest, fixed steps."""
    sim = Simulator(build_model(sets=FIXED), dt=dt)
    tr = sim.run(Commands.pulse(2800 * np.pi / 30, 1.0), 2.2, record_dt=dt)
    return float(tr.altitude.max())


def drop_bounce(dt: float) -> float:
    """First bounce apex (m) of a 1.2 m drop, rotor off, slightly tilted, fixed steps."""
    sim = Simulator(
        build_model(sets=FIXED), dt=dt, init=InitialCondition(altitude=1.2, roll=np.radians(3), pitch=np.radians(5))
    )
    tr = sim.run(None, 1.4, record_dt=dt)
    alt = tr.altitude
    i_low = int(np.argmin(alt[: int(0.8 / dt)]))  # impact: lowest point of the first contact
    return float(alt[i_low:].max())


def clearance(model: Model, tr: Trajectory) -> np.ndarray:
    """Height (m) of the lowest hull vertex above the ground at every record."""
    cg = tr.cg_F()
    T = T_IB(tr.euler)
    depth = tr.x[:, 2:3] + np.einsum("nj,nij->ni", T[:, 2, :], model.verts[None, :, :] - cg[:, None, :])
    return -depth.max(axis=1)


def apex_and_touchdown(model: Model, tr: Trajectory) -> tuple[float, np.ndarray, float]:
    """Apex altitude (m, parabola through the highest three records), touchdown point (x, y of the mass center, m) and time (s).

    Touchdown: the lowest vertex reaches the ground after the apex (linear between the records).
    """
    alt = tr.altitude
    i = int(np.argmax(alt))
    y0, y1, y2 = alt[i - 1 : i + 2]
    apex = y1 + 0.125 * (y2 - y0) ** 2 / (2 * y1 - y0 - y2)
    c = clearance(model, tr)
    j = i + int(np.argmax(c[i:] <= 0.0))
    f = c[j - 1] / (c[j - 1] - c[j])
    point = tr.pos_I[j - 1, :2] + f * (tr.pos_I[j, :2] - tr.pos_I[j - 1, :2])
    return float(apex), point, float(tr.t[j - 1] + f * (tr.t[j] - tr.t[j - 1]))


def hop_3200(adaptive: bool, dt: float, rest_dt: float | None = None) -> tuple[float, np.ndarray, float, int]:
    """A 3200 rpm, 1 s hop from rest, tilted by the internal mass at 90 deg: apex, touchdown point, time, big steps.

    The rest pose is found at the model's step (integrator.dt: 0.5 ms, or rest_dt in s), whatever dt.
    """
    sets = [] if adaptive else list(FIXED)
    if rest_dt is not None:
        sets.append(f"integrator.dt={rest_dt * 1e3:g}")
    model = build_model(sets=sets)
    sim = Simulator(model, dt=dt)
    sim.steplog = np.zeros((100000, 2))
    tr = sim.run(Commands.pulse(3200 * np.pi / 30, 1.0, psi=np.pi / 2), 3.0, record_dt=0.0005)
    apex, point, t_td = apex_and_touchdown(model, tr)
    return apex, point, t_td, int(np.count_nonzero(sim.steplog[:, 1]))


def rest_pitch(rest_dt: float) -> float:
    """Pitch (rad) of the rest pose on the cushion found at steps of rest_dt (s), internal mass at its reference."""
    return float(Simulator(build_model(sets=[*FIXED, f"integrator.dt={rest_dt * 1e3:g}"])).x[4])


def rows() -> list[tuple[str, str, str]]:
    """(benchmark, measured, target) for bench/run_bench.py: the 3200 rpm hop, step control against fixed 0.25 ms steps."""
    ref, user = hop_3200(False, 2.5e-4), hop_3200(True, 5e-4)
    d_apex, d_point = abs(user[0] - ref[0]) * 1e3, float(np.linalg.norm(user[1] - ref[1])) * 1e3
    return [
        (
            "3200 rpm hop from rest, step control (0.5 ms contact steps) against fixed 0.25 ms steps",
            f"apex {d_apex:.4f} mm, touchdown point {d_point:.4f} mm apart",
            "< 1 mm each",
        )
    ]


def main() -> int:
    """Print apex and bounce for three step sizes, then the step control against fixed 0.25 ms steps."""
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
    runs = {(c, dt): hop_3200(c, dt) for dt in (2.5e-4, 5e-4) for c in (False, True)}
    runs[(False, 6.25e-5)] = hop_3200(False, 6.25e-5)
    ref = runs[(False, 2.5e-4)]
    print()
    print(
        "| 3200 rpm hop, 1 s pulse, from rest | apex (mm) | touchdown x, y (mm) | touchdown (s)"
        " | vs fixed 0.25 ms: apex, point (mm) | step control's own: apex, point (mm) |"
    )
    print("|---|---|---|---|---|---|")
    worst = 0.0
    for (c, dt), r in runs.items():
        same = runs[(False, dt)]
        own_apex, own_pt = abs(r[0] - same[0]) * 1e3, float(np.linalg.norm(r[1] - same[1])) * 1e3
        if c:
            worst = max(worst, own_apex, own_pt)
        name = f"step control ({r[3]} big steps), {dt * 1e3:g} ms contact steps" if c else f"fixed {dt * 1e3:g} ms"
        print(
            f"| {name} | {r[0] * 1e3:.3f} | {r[1][0] * 1e3:.2f}, {r[1][1] * 1e3:.2f} | {r[2]:.5f}"
            f" | {abs(r[0] - ref[0]) * 1e3:.4f}, {float(np.linalg.norm(r[1] - ref[1])) * 1e3:.4f}"
            f" | {own_apex:.4f}, {own_pt:.4f} |"
        )
    user = runs[(True, 5e-4)]  # as a user runs it: step control in flight, 0.5 ms steps near the ground
    d_apex, d_point = abs(user[0] - ref[0]) * 1e3, float(np.linalg.norm(user[1] - ref[1])) * 1e3
    ok = d_apex < 1.0 and d_point < 1.0
    print(
        f"\nstep control, 0.5 ms contact steps (the default) vs fixed 0.25 ms steps throughout: apex {d_apex:.4f} mm,"
        f" touchdown point {d_point:.4f} mm (target < 1 mm each): {'yes' if ok else 'NO'};"
        f" the step control's own change at most {worst:.4f} mm"
    )
    # the rest pose: with stick friction the cushion's balance is not unique, and which one the
    # settling finds depends on its step; the simulator finds it at integrator.dt for every run
    alt = hop_3200(False, 2.5e-4, rest_dt=2.5e-4)
    print(
        f"rest pose found at 0.25 ms steps instead of 0.5 ms (as before 2026-12-15 a 0.25 ms run did):"
        f" pitch {(rest_pitch(2.5e-4) - rest_pitch(5e-4)) * 1e3:+.3f} mrad, touchdown point"
        f" {float(np.linalg.norm(alt[1] - ref[1])) * 1e3:.3f} mm away, apex {abs(alt[0] - ref[0]) * 1e3:.3f} mm"
        " (the start's spread, not the integrator's)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
