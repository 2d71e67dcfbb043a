"""A world's calibration figures (params/worlds/*.yaml cite this): `python bench/world_calibration.py [WORLD]` (default mismatch).

Prints the paper's hop apexes H1-H4 (1 s pulses, masses as Fig. 20), the horizontal
distance at the apex, the 1.2 m drop's bounce and peaks (D1-D3), the resting tilt (H0), and
a cross-check of the world's independent flight dynamics against the model: with the
model's numbers (C_D 1.0, no CG offset, air 1.2 kg/m^3) both pitch alike in powered flight.
"""

from __future__ import annotations

import math
import sys

import numpy as np

from rotochute_sim.worlds.mismatch import MismatchWorld, simulate_trial, world_params_path

PAPER_APEX = {2800: 1.07, 3200: 1.83, 3600: 2.55, 4000: 3.11}
PAPER_HORIZ = {2800: 0.82, 3200: 1.00, 3600: 1.20, 4000: 1.31}
PSI = {2800: 0.0, 3200: -90.0, 3600: 180.0, 4000: 90.0}


def main(name: str = "mismatch") -> None:
    """Print the figures of the world NAME (params/worlds/NAME.yaml)."""
    world = MismatchWorld(params_file=world_params_path(name))
    print("hop (1 s pulse)   apex m (paper)   horizontal at apex m (paper H5-H8)")
    for rpm, apex in PAPER_APEX.items():
        psi = PSI[rpm]
        tr = simulate_trial(
            [(0, 0, psi), (0.3, rpm, psi), (1.3, 0, psi)], duration=3.5, world=world, noise_mm=0, occlusion=0
        )
        T = tr.truth
        k = int(np.argmax(T["z_m"]))
        print(
            f"{rpm} rpm psi {psi:+4.0f}   {T['z_m'][k]:.2f} ({apex})      {math.hypot(T['x_m'][k], T['y_m'][k]):.2f} ({PAPER_HORIZ[rpm]})"
        )
    tr = simulate_trial(
        [(0, 0, 180)],
        init={"altitude": 1.2, "roll": math.radians(1.5)},
        duration=2.5,
        world=world,
        noise_mm=0,
        occlusion=0,
    )
    T = tr.truth
    nc = T["n_contact"]
    k1 = int(np.argmax(nc > 0))
    k2 = k1 + int(np.argmax(nc[k1:] == 0))
    k3 = k2 + int(np.argmax(nc[k2:] > 0))
    print(
        f"drop 1.2 m (roll 1.5 deg): bounce {T['z_m'][k2:k3].max() * 100:.1f} cm (paper D1 14), peak roll "
        f"{np.abs(T['roll_deg'][k1:]).max():.1f} deg (D2 7.5), pitch {np.abs(T['pitch_deg'][k1:]).max():.1f} deg (D3 17)"
    )
    for psi in (math.pi, -math.pi / 2, math.pi / 2):
        z, phi, theta = world.rest_pose(psi)
        print(
            f"at rest, psi_IM {math.degrees(psi):+4.0f} deg: tilt {math.degrees(math.hypot(phi, theta)):.2f} deg (model H0 1.32)"
        )
    # the flight dynamics against the model's, with the model's numbers
    from rotochute_sim.cli.simulate import simulate_trial as model_trial
    from rotochute_sim.model.simulator import Commands
    from rotochute_sim.model.vehicle import InitialCondition, build_model

    rpm = 2800 * math.pi / 30
    tm = model_trial(
        build_model(),
        Commands(np.array([0.0]), np.array([rpm]), np.array([0.0])),
        init=InitialCondition(altitude=3.0, rotor_speed=rpm, psi_im=0.0),
        duration=1.0,
        noise_m=0,
        radio=False,
    )
    like = MismatchWorld(
        overrides={"cd_powered": 1.0, "cg_offset_F": [0.0, 0.0, 0.0], "air_density": 1.2},
        params_file=world_params_path(name),
    )
    tw = simulate_trial(
        [(0, 2800, 0)],
        init={"altitude": 3.0, "rotor_speed": rpm, "psi_im": 0.0},
        duration=1.0,
        world=like,
        noise_mm=0,
        occlusion=0,
    )
    for k in (250, 500):
        print(
            f"free flight at 2800 rpm, t {tm.time[k]:.1f} s: pitch model {tm.truth['pitch_deg'][k]:.2f} deg, "
            f"world with the model's numbers {tw.truth['pitch_deg'][k]:.2f} deg"
        )


if __name__ == "__main__":
    main(*sys.argv[1:2])
