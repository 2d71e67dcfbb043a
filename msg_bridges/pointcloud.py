"""Vicon markers <-> sensor_msgs/PointCloud2 on /rotochute/markers (docs/CONVENTIONS.md section 4).

Layout (little endian, ``height = 1``, ``width = N`` markers, one point per marker,
occluded markers included as NaN points):

=======  ======  ========  =====
field    offset  datatype  count
=======  ======  ========  =====
x        0       FLOAT32   1
y        4       FLOAT32   1
z        8       FLOAT32   1
id       12      UINT8     1
=======  ======  ========  =====

``point_step = 16`` (3 padding bytes), ``row_step = 16 N``, ``is_dense`` is True only if
no coordinate is NaN. Positions are in ``world`` (Z up) in m. ``id`` is the 1-based
position of the marker in the trial's marker-name order (default layout g1..g6 ->
1..6, i.e. the number in the name). An occluded marker has x = y = z = NaN; an
incoming marker with only some coordinates NaN is treated as occluded (all three NaN).

:func:`markers_from_msg` only reads attributes (rclpy or rosbags messages alike);
sensor_msgs is imported inside :func:`markers_msg` only, so bag readers stay ROS-free.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from msg_bridges.conversions import WORLD_FRAME, MessageError, seconds_from_stamp, stamp_from_seconds
from rotochute_sim.model import frames

if TYPE_CHECKING:
    from sensor_msgs.msg import PointCloud2

FLOAT32, UINT8 = 7, 2  # sensor_msgs/PointField datatype constants

__all__ = ["POINT_DTYPE", "POINT_STEP", "markers_msg", "markers_from_msg", "markers_by_id"]

POINT_STEP = 16
#: numpy layout of one point (what an independent decoder reads).
POINT_DTYPE = np.dtype(
    {
        "names": ["x", "y", "z", "id"],
        "formats": ["<f4", "<f4", "<f4", "u1"],
        "offsets": [0, 4, 8, 12],
        "itemsize": POINT_STEP,
    }
)
_FIELDS = (("x", 0, FLOAT32), ("y", 4, FLOAT32), ("z", 8, FLOAT32), ("id", 12, UINT8))


def markers_msg(
    t: float, markers: np.ndarray, *, input_frame: str, ids: np.ndarray | None = None, frame_id: str = WORLD_FRAME
) -> PointCloud2:
    """PointCloud2 (world, m) of N marker positions (N,3) in m given in ``input_frame`` 'paper' or 'world'; NaN rows = occluded."""
    from sensor_msgs.msg import PointCloud2, PointField

    m = np.asarray(markers, dtype=float)
    if m.ndim != 2 or m.shape[1] != 3:
        raise ValueError(f"markers must have shape (N, 3), got {m.shape}")
    if np.any(np.isinf(m)):
        raise ValueError("markers contain inf (use NaN for an occluded marker)")
    if input_frame == "paper":
        m = frames.paper_to_world(m)
    elif input_frame != "world":
        raise ValueError(f"input_frame must be 'paper' or 'world', got {input_frame!r}")
    n = m.shape[0]
    if ids is None:
        ids_arr = np.arange(1, n + 1)
    else:
        ids_arr = np.asarray(ids)
        if ids_arr.shape != (n,):
            raise ValueError(f"ids must have shape ({n},), got {ids_arr.shape}")
    if np.any(ids_arr < 0) or np.any(ids_arr > 255):
        raise ValueError(f"marker ids must fit uint8 (0..255), got {ids_arr}")
    m = m.copy()
    m[np.isnan(m).any(axis=1)] = np.nan
    pts = np.zeros(n, dtype=POINT_DTYPE)
    pts["x"], pts["y"], pts["z"] = m[:, 0], m[:, 1], m[:, 2]
    pts["id"] = ids_arr.astype(np.uint8)
    msg = PointCloud2()
    msg.header.stamp = stamp_from_seconds(t)
    msg.header.frame_id = frame_id
    msg.height, msg.width = 1, n
    msg.fields = [PointField(name=nm, offset=off, datatype=dt, count=1) for nm, off, dt in _FIELDS]
    msg.is_bigendian = False
    msg.point_step = POINT_STEP
    msg.row_step = POINT_STEP * n
    msg.data = pts.tobytes()
    msg.is_dense = bool(np.all(np.isfinite(m)))
    return msg


def markers_from_msg(msg: Any, what: str = "/rotochute/markers") -> tuple[float, np.ndarray, np.ndarray]:
    """(t s, positions (N,3) world m with NaN rows for occluded markers, ids (N,) uint8) from a markers PointCloud2."""
    fields = {f.name: (f.offset, f.datatype, f.count) for f in msg.fields}
    for nm, off, dt in _FIELDS:
        if fields.get(nm) != (off, dt, 1):
            raise MessageError(
                f"{what}: field '{nm}' must be offset {off}, datatype {dt}, count 1; got {fields.get(nm)}"
            )
    if msg.is_bigendian:
        raise MessageError(f"{what}: big-endian point clouds are not supported")
    if msg.point_step != POINT_STEP:
        raise MessageError(f"{what}: point_step is {msg.point_step}, expected {POINT_STEP}")
    n = msg.height * msg.width
    data = msg.data.tobytes() if isinstance(msg.data, np.ndarray) else bytes(msg.data)
    if msg.height > 1 and msg.row_step != POINT_STEP * msg.width:
        raise MessageError(f"{what}: row_step {msg.row_step} != point_step * width")
    if len(data) != n * POINT_STEP:
        raise MessageError(
            f"{what}: data has {len(data)} bytes, expected {n * POINT_STEP} ({n} points of {POINT_STEP})"
        )
    if msg.header.frame_id not in ("", WORLD_FRAME):
        raise MessageError(f"{what}: header.frame_id is '{msg.header.frame_id}', expected '{WORLD_FRAME}'")
    pts = np.frombuffer(data, dtype=POINT_DTYPE, count=n)
    xyz = np.stack([pts["x"], pts["y"], pts["z"]], axis=1).astype(float)
    if np.any(np.isinf(xyz)):
        raise MessageError(f"{what}: marker coordinates contain inf")
    xyz[np.isnan(xyz).any(axis=1)] = np.nan
    return seconds_from_stamp(msg.header.stamp), xyz, pts["id"].copy()


def markers_by_id(xyz: np.ndarray, ids: np.ndarray, n_markers: int = 6, what: str = "/rotochute/markers") -> np.ndarray:
    """(n_markers, 3) positions in m ordered by id 1..n_markers; markers absent from the cloud are NaN."""
    out = np.full((n_markers, 3), np.nan)
    ids = np.asarray(ids, dtype=int)
    if len(set(ids.tolist())) != len(ids):
        raise MessageError(f"{what}: duplicate marker ids {ids.tolist()}")
    bad = ids[(ids < 1) | (ids > n_markers)]
    if bad.size:
        raise MessageError(f"{what}: marker id(s) {bad.tolist()} outside 1..{n_markers}")
    out[ids - 1] = xyz
    return out
