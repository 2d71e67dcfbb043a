"""The worlds' numbers: params/worlds/NAME.yaml (by the project's loader) and Table 1, packed for the kernel.

params/worlds/mismatch.yaml holds every number of the world's physics; any other file there is
another build of the same vehicle and lists only the numbers in which it differs from it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from rotochute_sim.errors import ParamError
from rotochute_sim.model.params import load_params, load_section, params_dir
from rotochute_sim.worlds import kernel as K
from rotochute_sim.worlds.shape import WorldShape

__all__ = ["BASE_WORLD", "world_names", "world_params_path", "load_world_params", "pack_params"]

#: the world whose file holds every number; the other worlds' files say how they differ from it
BASE_WORLD = "mismatch"


def world_names() -> list[str]:
    """The worlds shipped in params/worlds (file stems), the base world first."""
    names = sorted(f.stem for f in (params_dir() / "worlds").glob("*.yaml"))
    return sorted(names, key=lambda n: n != BASE_WORLD)


def world_params_path(name: str = BASE_WORLD) -> Path:
    """Path of a world's parameter file, params/worlds/NAME.yaml."""
    return params_dir() / "worlds" / f"{name}.yaml"


def load_world_params(path: str | Path | None = None, overrides: Mapping[str, float] | None = None) -> dict[str, Any]:
    """The world's numbers in SI by the project's loader: the base world's file, then (for another world's
    file) the numbers that file changes, then SI overrides by key."""
    p = Path(path) if path is not None else world_params_path()
    wp = load_section(p)
    base_path = world_params_path()
    if p.resolve() != base_path.resolve():
        base = load_section(base_path)
        unknown = sorted(set(wp) - set(base))
        if unknown:
            raise ParamError(f"{p}: '{unknown[0]}' is not a number of the world (the keys of {base_path})")
        wp = {**base, **wp}
    for key, val in (overrides or {}).items():
        if key not in wp:
            raise ParamError(f"{p}: world override '{key}' is not a key of the world (have: {', '.join(sorted(wp))})")
        wp[key] = np.asarray(val, dtype=float) if np.ndim(val) else float(val)
    return wp


def _pa(d: np.ndarray) -> np.ndarray:
    """Parallel-axis tensor |d|^2 1 - d d^T (m^2)."""
    return float(d @ d) * np.eye(3) - np.outer(d, d)


def pack_params(wp: Mapping[str, Any], shape: WorldShape, dt: float) -> np.ndarray:
    """The kernel's parameter vector (SI) from the world's numbers and Table 1 (params/vehicle.yaml)."""
    v = load_params()["vehicle"]
    m_t, m_im = float(v["mass"]), float(v["internal_mass"])
    cg_t = np.asarray(v["cg_F"], dtype=float)
    d = np.asarray(v["inertia_diag"], dtype=float)
    ixy, ixz, iyz = np.asarray(v["inertia_products"], dtype=float)
    i_t = np.array([[d[0], ixy, ixz], [ixy, d[1], iyz], [ixz, iyz, d[2]]])
    P = np.asarray(v["P_F"], dtype=float)
    d_im, psi_ref = float(v["internal_mass_d_ref"]), float(v["internal_mass_psi_ref"])
    r_im = P + d_im * np.array([math.cos(psi_ref), math.sin(psi_ref), 0.0])
    # Table 1 holds the vehicle WITH the internal mass: take the point mass out (parallel axis)
    m_b = m_t - m_im
    cg_b = (m_t * cg_t - m_im * r_im) / m_b
    i_b = i_t - m_b * _pa(cg_b - cg_t) - m_im * _pa(r_im - cg_t)
    cg_b = cg_b + np.asarray(wp["cg_offset_F"], dtype=float)  # the build scatter (rigid shift)
    hub = np.asarray(v["rotor_hub_F"], dtype=float)
    reach = float(np.max(np.linalg.norm(shape.vertices_F - cg_b, axis=1))) + d_im + 0.01
    values = {
        "g": wp["gravity"],
        "rho": wp["air_density"],
        "m_b": m_b,
        "cgb_x": cg_b[0],
        "cgb_y": cg_b[1],
        "cgb_z": cg_b[2],
        "ib_xx": i_b[0, 0],
        "ib_xy": i_b[0, 1],
        "ib_xz": i_b[0, 2],
        "ib_yy": i_b[1, 1],
        "ib_yz": i_b[1, 2],
        "ib_zz": i_b[2, 2],
        "m_im": m_im,
        "p_x": P[0],
        "p_y": P[1],
        "p_z": P[2],
        "d_im": d_im,
        "hub_x": hub[0],
        "hub_y": hub[1],
        "hub_z": hub[2],
        "cp_wl_pow": wp["cp_wl_powered"],
        "cp_wl_unpow": wp["cp_wl_unpowered"],
        "cd_pow": wp["cd_powered"],
        "cd_unpow": wp["cd_unpowered"],
        "blend_speed": wp["aero_blend_speed"],
        "clp": wp["damping_coeffs"][0],
        "cmq": wp["damping_coeffs"][1],
        "cnr": wp["damping_coeffs"][2],
        "d_ref_aero": v["ref_diameter"],
        "s_ref": v["ref_area"],
        "t_ref": wp["thrust_ref"],
        "om_ref": wp["thrust_ref_speed"],
        "t_exp": wp["thrust_exponent"],
        "ge_gain": wp["ge_gain"],
        "ge_len": wp["ge_length"],
        "rotor_r": wp["rotor_radius"],
        "tpp_tau": wp["tpp_tau"],
        "slew_up": wp["motor_slew_up"],
        "slew_down": wp["motor_slew_down"],
        "esc_tau": wp["esc_tau"],
        "tau_up": wp["motor_tau_up"],
        "tau_down": wp["motor_tau_down"],
        "i_ref": wp["current_ref"],
        "i_exp": wp["current_exponent"],
        "v_motor": wp["motor_voltage"],
        "servo_rate": wp["servo_rate"],
        "servo_tau": wp["servo_tau"],
        "f_ref": wp["contact_force_ref"],
        "d_ref": wp["contact_depth_ref"],
        "c_exp": wp["contact_exponent"],
        "alpha": wp["contact_alpha"],
        "c_damp": wp["contact_damping_ref"],
        "c_damp_exp": wp["contact_damping_exponent"],
        "v_damp": wp["contact_damping_speed"],
        "mu": wp["friction_mu"],
        "v_slip": wp["friction_slip"],
        "dt_stab": dt,
        "rmax": reach,
        "area_ratio": shape.pad_area / wp["hardening_ref_area"],
    }
    prm = np.zeros(K.N_PRM)
    for name, i in K.PRM.items():
        prm[i] = float(values[name])
    return prm
