"""Mass properties with the movable internal mass (docs/CONVENTIONS.md section 1).

Table 1 holds the vehicle *with* the 6 g internal mass at d_IM = 6 cm, psi_IM = 180 deg.
The bare body is Table 1 minus that point mass; moving the mass recomputes the mass
center and [I] by the parallel-axis theorem. Positions are from F in body axes (m).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rotochute_sim.model.params import Params


@dataclass(frozen=True)
class MassProps:
    """Mass (kg), mass center from F in body axes (m) and inertia matrix about it (kg m^2)."""

    mass: float
    cg_F: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True)
class BareBody:
    """The vehicle without its internal mass, and the mass's carrier geometry."""

    mass: float
    cg_F: np.ndarray
    inertia: np.ndarray  # about the bare body's own mass center
    im_mass: float
    P_F: np.ndarray


def point_inertia(m: float, r: np.ndarray) -> np.ndarray:
    """Inertia matrix (kg m^2) of a point mass m (kg) at r (m) about the origin: m(|r|^2 E - r r^T)."""
    r = np.asarray(r, dtype=float)
    return m * (np.dot(r, r) * np.eye(3) - np.outer(r, r))


def internal_mass_position(P_F: np.ndarray, d_im: float, psi_im: float) -> np.ndarray:
    """Position (m, from F, body axes) of the internal mass: P + d_IM (cos psi_IM, sin psi_IM, 0)."""
    return np.asarray(P_F, dtype=float) + d_im * np.array([np.cos(psi_im), np.sin(psi_im), 0.0])


def table1(params: Params) -> MassProps:
    """The mass properties exactly as Table 1 prints them (with the internal mass at its reference place)."""
    v = params["vehicle"]
    d = v["inertia_diag"]
    ixy, ixz, iyz = v["inertia_products"]
    inertia = np.array([[d[0], ixy, ixz], [ixy, d[1], iyz], [ixz, iyz, d[2]]])
    return MassProps(float(v["mass"]), np.asarray(v["cg_F"], dtype=float), inertia)


def bare_body(params: Params) -> BareBody:
    """Table 1 minus the internal mass at its reference place (parallel-axis theorem)."""
    v = params["vehicle"]
    tot = table1(params)
    m_im = float(v["internal_mass"])
    r_ref = internal_mass_position(v["P_F"], v["internal_mass_d_ref"], v["internal_mass_psi_ref"])
    m_b = tot.mass - m_im
    cg_b = (tot.mass * tot.cg_F - m_im * r_ref) / m_b
    inertia_b = tot.inertia - point_inertia(m_im, r_ref - tot.cg_F) - point_inertia(m_b, cg_b - tot.cg_F)
    return BareBody(m_b, cg_b, inertia_b, m_im, np.asarray(v["P_F"], dtype=float))


def compose(bare: BareBody, d_im: float, psi_im: float) -> MassProps:
    """Mass properties of the bare body plus the internal mass at (d_IM m, psi_IM rad)."""
    r_im = internal_mass_position(bare.P_F, d_im, psi_im)
    m = bare.mass + bare.im_mass
    cg = (bare.mass * bare.cg_F + bare.im_mass * r_im) / m
    inertia = bare.inertia + point_inertia(bare.mass, bare.cg_F - cg) + point_inertia(bare.im_mass, r_im - cg)
    return MassProps(m, cg, inertia)


def mass_properties(params: Params, psi_im: float, d_im: float | None = None) -> MassProps:
    """Mass properties with the internal mass at psi_IM (rad) and d_IM (m; default: Table 1's 6 cm)."""
    if d_im is None:
        d_im = float(params.get("vehicle.internal_mass_d_ref"))
    return compose(bare_body(params), d_im, psi_im)
