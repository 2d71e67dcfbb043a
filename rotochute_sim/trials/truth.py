"""truth.csv of a simulated trial: the simulator's own states at the frame times (docs/CONVENTIONS.md section 3)."""

from __future__ import annotations

import numpy as np

from rotochute_sim.model.frames import T_IB, paper_to_world, wrap_angle
from rotochute_sim.model.params import RPM

__all__ = ["truth_columns"]


def truth_columns(t: np.ndarray, states: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """truth.csv columns: mass center in world (m), paper Euler (deg), world velocity (m/s), body rates (deg/s), rotor (rpm), psi_IM (deg), contacts."""
    pos_W = paper_to_world(states["pos_I"])
    vel_W = paper_to_world(np.einsum("nij,nj->ni", T_IB(states["euler"]), states["vel_B"]))
    eul = np.degrees(states["euler"])
    eul[:, 2] = wrap_angle(eul[:, 2], 180.0)
    w = np.degrees(states["omega_B"])
    return {
        "time_s": np.asarray(t, float),
        "x_m": pos_W[:, 0],
        "y_m": pos_W[:, 1],
        "z_m": pos_W[:, 2],
        "roll_deg": eul[:, 0],
        "pitch_deg": eul[:, 1],
        "yaw_deg": eul[:, 2],
        "rotor_speed_rpm": states["rotor_speed"] / RPM,
        "vx_m_s": vel_W[:, 0],
        "vy_m_s": vel_W[:, 1],
        "vz_m_s": vel_W[:, 2],
        "u_m_s": states["vel_B"][:, 0],
        "v_m_s": states["vel_B"][:, 1],
        "w_m_s": states["vel_B"][:, 2],
        "p_deg_s": w[:, 0],
        "q_deg_s": w[:, 1],
        "r_deg_s": w[:, 2],
        "rotor_phase_rad": states["phase"],
        "psi_im_deg": np.degrees(states["psi_im"]),
        "n_contact": states["n_contact"],
    }
