"""The mismatch world's outer shape: a paraboloid cushion pad and a superellipse cage (vertices from F, body axes, m).

Its own shape, not the model's (rotochute_sim.model.hull: a sphere with a torus rim, an
ellipsoid cage): the pad is WL = bottom - r^2 / (2 R_c) out to the pad radius, with its
vertices on a sunflower (Vogel) lattice, equal projected area each; the cage is the
surface of revolution |r/a|^p + |(WL - WL_c)/b|^p = 1 through the top (F) and the bottom.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

GOLDEN_ANGLE = np.pi * (3.0 - np.sqrt(5.0))


@dataclass(frozen=True)
class WorldShape:
    """Contact vertices from F (m, body axes); the first ``n_pad`` are the cushion pad; ``pad_area`` per pad vertex (m^2)."""

    vertices_F: np.ndarray
    n_pad: int
    pad_area: float

    @property
    def pad(self) -> np.ndarray:
        """The cushion pad's vertices (n_pad, 3), m."""
        return self.vertices_F[: self.n_pad]


def cage_radius(wl: np.ndarray, half_width: float, bottom_wl: float, p: float) -> np.ndarray:
    """Cage radius (m) at waterline wl (m): superellipse of revolution centred at half the height."""
    b = 0.5 * bottom_wl
    z = np.clip(np.abs((np.asarray(wl, dtype=float) - b) / b), 0.0, 1.0)
    return half_width * (1.0 - z**p) ** (1.0 / p)


def build_shape(wp: Mapping[str, float]) -> WorldShape:
    """Vertices of the pad (sunflower lattice on the paraboloid) and the cage (rings, plus the top point F)."""
    n = int(round(wp["pad_vertices"]))
    r_pad, rc, bottom = wp["pad_radius"], wp["pad_curvature_radius"], wp["bottom_wl"]
    i = np.arange(n) + 0.5
    r = r_pad * np.sqrt(i / n)
    a = np.arange(n) * GOLDEN_ANGLE
    pad = np.column_stack([r * np.cos(a), r * np.sin(a), bottom - r**2 / (2.0 * rc)])
    # area per pad vertex: the paraboloid's surface area / n (projected pi r^2, slope correction)
    k = r_pad / rc
    area = 2.0 * np.pi * rc**2 * ((1.0 + k * k) ** 1.5 - 1.0) / 3.0 / n
    wl_edge = bottom - r_pad**2 / (2.0 * rc)
    rings = int(round(wp["cage_rings"]))
    per = int(round(wp["cage_vertices_per_ring"]))
    wls = np.linspace(wl_edge - wp["cage_ring_gap"], wp["cage_top_ring_wl"], rings)
    cage = []
    for j, wl in enumerate(wls):
        rr = float(cage_radius(wl, wp["cage_half_width"], bottom, wp["cage_exponent"]))
        ang = (np.arange(per) + 0.5 * (j % 2)) * 2.0 * np.pi / per
        cage.append(np.column_stack([rr * np.cos(ang), rr * np.sin(ang), np.full(per, wl)]))
    cage.append(np.array([[0.0, 0.0, 0.0]]))  # the top of the cage, F
    verts = np.ascontiguousarray(np.vstack([pad, *cage]), dtype=float)
    return WorldShape(verts, n, float(area))
