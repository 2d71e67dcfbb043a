"""Vertices of the hull for the soft contact model (positions from F, body axes, m).

The paper uses 223 cushion vertices at 6.9 mm spacing and does not give their places.
The cushion is a surface of revolution whose lowest point is the cushion bottom (WL
25.4 cm): a sphere of ``cushion_radius`` at the centre out to ``cushion_flat_radius``,
then a rounded rim of ``cushion_rim_radius`` (tangent-continuous); its 223 vertices lie
on a Fibonacci lattice of equal area per vertex (spacing^2 sqrt(3)/2, a hexagonal lattice). The carbon cage is an ellipsoid
of revolution from F (WL 0) to the cushion bottom with the 24.8 cm maximum diameter;
its vertices are rings from just above the cushion edge to the top, plus F itself, so
the vehicle cannot fall through the floor at any attitude.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rotochute_sim.model.params import Params

GOLDEN_ANGLE = np.pi * (3.0 - np.sqrt(5.0))


@dataclass(frozen=True)
class Hull:
    """Hull vertices from F (m, body axes) and which of them belong to the cushion."""

    vertices_F: np.ndarray  # (n, 3)
    is_cushion: np.ndarray  # (n,) bool

    @property
    def n_cushion(self) -> int:
        """Number of cushion vertices."""
        return int(self.is_cushion.sum())


def cushion_profile(
    radius: float, flat_radius: float, rim_radius: float, n: int = 4000
) -> tuple[np.ndarray, np.ndarray]:
    """Meridian of the cushion (m): horizontal radius r and height h above its lowest point, along the arc.

    A sphere of ``radius`` out to the horizontal radius ``flat_radius`` (0: the sphere
    alone), then, tangent to it, a rounded rim of ``rim_radius`` whose normal turns on to
    90 deg (a vertical wall).
    """
    if flat_radius <= 0.0:
        a = np.linspace(0.0, np.pi / 2, n)
        return radius * np.sin(a), radius * (1.0 - np.cos(a))
    if flat_radius >= radius:
        raise ValueError(f"cushion flat radius {flat_radius} m must be below the centre's radius {radius} m")
    a1 = np.arcsin(flat_radius / radius)
    a = np.linspace(0.0, a1, n // 2)
    r, h = radius * np.sin(a), radius * (1.0 - np.cos(a))
    c_r, c_h = r[-1] - rim_radius * np.sin(a1), h[-1] + rim_radius * np.cos(a1)  # rim centre
    b = np.linspace(a1, np.pi / 2, n // 2)[1:]
    return np.concatenate([r, c_r + rim_radius * np.sin(b)]), np.concatenate([h, c_h - rim_radius * np.cos(b)])


def cushion_vertices(
    n: int, spacing: float, bottom_wl: float, radius: float, flat_radius: float = 0.0, rim_radius: float = 0.0
) -> np.ndarray:
    """n vertices (m) on the cushion: equal area spacing^2*sqrt(3)/2 each, lowest point at bottom_wl, Fibonacci order."""
    area = n * spacing**2 * np.sqrt(3.0) / 2.0
    r, h = cushion_profile(radius, flat_radius, rim_radius)
    ds = np.hypot(np.diff(r), np.diff(h))
    cum = np.concatenate([[0.0], np.cumsum(2.0 * np.pi * 0.5 * (r[1:] + r[:-1]) * ds)])  # area up the meridian
    if cum[-1] < area:
        raise ValueError(
            f"the cushion profile (radius {radius} m, flat {flat_radius} m, rim {rim_radius} m) holds "
            f"{cum[-1] * 1e4:.1f} cm^2, less than {n} vertices at {spacing} m spacing need "
            f"({area * 1e4:.1f} cm^2)"
        )
    i = np.arange(n)
    a_i = (i + 0.5) / n * area
    r_i = np.interp(a_i, cum, r)
    h_i = np.interp(a_i, cum, h)
    az = i * GOLDEN_ANGLE
    return np.column_stack([r_i * np.cos(az), r_i * np.sin(az), bottom_wl - h_i])


def cage_vertices(radius: float, height: float, edge_radius: float, rings: int, per_ring: int) -> np.ndarray:
    """Ring vertices (m) of the cage ellipsoid (horizontal semi-axis radius, vertical height/2) above the cushion edge, plus F."""
    c = height / 2.0
    beta0 = np.arcsin(min(edge_radius / radius, 1.0))  # polar angle from the bottom where the cushion ends
    betas = np.linspace(beta0, np.pi, rings + 2)[1:-1]
    pts = []
    for k, b in enumerate(betas):
        az = (np.arange(per_ring) + 0.5 * (k % 2)) * 2.0 * np.pi / per_ring
        r = radius * np.sin(b)
        pts.append(np.column_stack([r * np.cos(az), r * np.sin(az), np.full(per_ring, c + c * np.cos(b))]))
    pts.append(np.zeros((1, 3)))  # F, the top of the cage
    return np.vstack(pts)


def build_hull(params: Params) -> Hull:
    """The hull of the parameters: the cushion cap and (when hull.use_cage) the cage."""
    h = params["hull"]
    n = int(round(h["cushion_vertices"]))
    cushion = cushion_vertices(
        n,
        h["vertex_spacing"],
        h["cushion_bottom_wl"],
        h["cushion_radius"],
        h["cushion_flat_radius"],
        h["cushion_rim_radius"],
    )
    parts = [cushion]
    if int(round(h["use_cage"])):
        edge = float(np.hypot(cushion[:, 0], cushion[:, 1]).max())
        parts.append(
            cage_vertices(
                h["cage_radius"],
                h["cushion_bottom_wl"],
                edge,
                int(round(h["cage_rings"])),
                int(round(h["cage_vertices_per_ring"])),
            )
        )
    verts = np.vstack(parts)
    is_cushion = np.zeros(len(verts), dtype=bool)
    is_cushion[:n] = True
    return Hull(verts, is_cushion)
