"""Vertices of the hull for the soft contact model (positions from F, body axes, m).

The paper uses 223 cushion vertices at 6.9 mm spacing and does not give their places.
The cushion is a spherical cap of radius ``cushion_radius`` whose lowest point is the
cushion bottom (WL 25.4 cm); its 223 vertices lie on a Fibonacci lattice of equal area
per vertex (spacing^2 sqrt(3)/2, a hexagonal lattice). The carbon cage is an ellipsoid
of revolution from F (WL 0) to the cushion bottom with the 24.8 cm maximum diameter;
its vertices are rings from just above the cushion edge to the top, plus F itself, so
the vehicle cannot fall through the floor at any attitude.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rotochute_sim.params import Params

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


def cushion_vertices(n: int, spacing: float, bottom_wl: float, radius: float) -> np.ndarray:
    """n vertices (m) on the cushion cap: equal area spacing^2*sqrt(3)/2 each, lowest point at bottom_wl."""
    area = n * spacing**2 * np.sqrt(3.0) / 2.0
    one_minus_cos = area / (2.0 * np.pi * radius**2)
    if one_minus_cos >= 1.0:
        raise ValueError(f"cushion radius {radius} m is too small to hold {n} vertices at {spacing} m spacing")
    i = np.arange(n)
    cos_a = 1.0 - (i + 0.5) / n * one_minus_cos
    sin_a = np.sqrt(1.0 - cos_a**2)
    az = i * GOLDEN_ANGLE
    center_wl = bottom_wl - radius
    return np.column_stack([radius * sin_a * np.cos(az), radius * sin_a * np.sin(az), center_wl + radius * cos_a])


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
    cushion = cushion_vertices(n, h["vertex_spacing"], h["cushion_bottom_wl"], h["cushion_radius"])
    parts = [cushion]
    if int(round(h["use_cage"])):
        edge = float(np.hypot(cushion[:, 0], cushion[:, 1]).max())
        parts.append(cage_vertices(h["cage_radius"], h["cushion_bottom_wl"], edge,
                                   int(round(h["cage_rings"])), int(round(h["cage_vertices_per_ring"]))))
    verts = np.vstack(parts)
    is_cushion = np.zeros(len(verts), dtype=bool)
    is_cushion[:n] = True
    return Hull(verts, is_cushion)
