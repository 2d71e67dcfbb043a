"""visualization_msgs/MarkerArray of the vehicle for RViz / Foxglove: cage, cushion, rotor disk, internal mass.

Shapes (``world`` frame, so they show without TF; positions from the pose and the
body geometry of params/hull.yaml and params/vehicle.yaml, body points given as
[SL, BL, WL] from F like Table 1):

* cage: an ellipsoid (SPHERE scaled) through F and the cushion bottom, the cage's
  maximum diameter across (hull.cage_radius), translucent;
* cushion: a flat cylinder under the cage, the width of its rounded rim
  (cushion_flat_radius + cushion_rim_radius) and as high as the rim radius / 2.4
  (the 1.66 cm cap of hull.yaml);
* rotor disk: a thin cylinder of the blade radius at the rotor hub (Table 1 R);
* internal mass: a 2.5 cm sphere where the mass is (P + d_IM (cos psi_IM, sin psi_IM, 0)).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from msg_bridges.conversions import WORLD_FRAME, stamp_from_seconds, world_pose
from rotochute_sim.model import frames
from rotochute_sim.model.massprops import internal_mass_position

__all__ = ["VehicleShape", "vehicle_marker_array"]

IM_DIAMETER = 0.025  # m, drawn size of the internal mass (a display choice)


@dataclass(frozen=True)
class VehicleShape:
    """Body geometry in m, body axes from F (WL down): what the markers draw."""

    cage_radius: float
    height: float
    cushion_radius: float
    cushion_height: float
    rotor_radius: float
    rotor_hub_F: np.ndarray
    P_F: np.ndarray
    d_im: float

    @classmethod
    def from_params(cls, P: Any) -> VehicleShape:
        """The shapes of a params set (SI)."""
        rim = float(P.get("hull.cushion_rim_radius"))
        return cls(
            cage_radius=float(P.get("hull.cage_radius")),
            height=float(P.get("hull.cushion_bottom_wl")),
            cushion_radius=float(P.get("hull.cushion_flat_radius")) + rim,
            cushion_height=rim / 2.4,
            rotor_radius=float(P.get("vehicle.rotor_radius")),
            rotor_hub_F=np.asarray(P.get("vehicle.rotor_hub_F"), dtype=float),
            P_F=np.asarray(P.get("vehicle.P_F"), dtype=float),
            d_im=float(P.get("vehicle.internal_mass_d_ref")),
        )


def vehicle_marker_array(
    t: float,
    position_paper: np.ndarray,
    euler: np.ndarray,
    cg_F: np.ndarray,
    psi_im: float,
    shape: VehicleShape,
    world: tuple[np.ndarray, np.ndarray] | None = None,
) -> Any:
    """MarkerArray (world) of the vehicle at a mass-centre pose (paper inertial m, paper Euler rad), cg from F (m)."""
    from scipy.spatial.transform import Rotation
    from visualization_msgs.msg import Marker, MarkerArray

    pos_w, q = world if world is not None else world_pose(position_paper, euler)
    R = Rotation.from_quat(q)
    cg = np.asarray(cg_F, dtype=float)
    stamp = stamp_from_seconds(t)

    def world_of(p_F: np.ndarray) -> np.ndarray:  # body point from F -> world position
        return pos_w + R.apply(frames.paper_body_to_base_link(np.asarray(p_F, dtype=float) - cg))

    h = shape.height
    parts = [  # (id, type, point from F, scale x y z, rgba)
        (0, Marker.SPHERE, [0.0, 0.0, h / 2], (2 * shape.cage_radius, 2 * shape.cage_radius, h), (0.2, 0.2, 0.2, 0.35)),
        (
            1,
            Marker.CYLINDER,
            [0.0, 0.0, h - shape.cushion_height / 2],
            (2 * shape.cushion_radius, 2 * shape.cushion_radius, shape.cushion_height),
            (0.95, 0.85, 0.3, 0.9),
        ),
        (
            2,
            Marker.CYLINDER,
            shape.rotor_hub_F,
            (2 * shape.rotor_radius, 2 * shape.rotor_radius, 0.003),
            (0.3, 0.6, 1.0, 0.5),
        ),
        (
            3,
            Marker.SPHERE,
            internal_mass_position(shape.P_F, shape.d_im, psi_im),
            (IM_DIAMETER,) * 3,
            (0.9, 0.1, 0.1, 1.0),
        ),
    ]
    names = ("cage", "cushion", "rotor_disk", "internal_mass")
    out = MarkerArray()
    for (mid, mtype, p_F, scale, rgba), ns in zip(parts, names, strict=True):
        m = Marker()
        m.header.stamp = stamp
        m.header.frame_id = WORLD_FRAME
        m.ns, m.id, m.type, m.action = ns, mid, mtype, Marker.ADD
        m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(c) for c in world_of(p_F))
        o = m.pose.orientation
        o.x, o.y, o.z, o.w = (float(c) for c in q)
        m.scale.x, m.scale.y, m.scale.z = (float(c) for c in scale)
        m.color.r, m.color.g, m.color.b, m.color.a = (float(c) for c in rgba)
        out.markers.append(m)
    return out
