"""Vicon Tracker object CSV export: a pose-only trial.

Tracker's CSV export (Graph Plots > Export) writes, in the section layout of :mod:`.vicon_sections`,
an ``Objects`` section: the frame rate, a row naming each object (``Global Angle NAME`` over its
rotation, optionally ``Global Position NAME`` over its translation), the heads
``Frame,Sub Frame,RX,RY,RZ,TX,TY,TZ``, the units row (deg or rad, mm) and one row a frame; empty cells
where the object was not tracked.  ``RX, RY, RZ`` are the helical (rotation-vector) angles by default,
``rotation="euler-xyz"`` reads them as Vicon's Euler XYZ (R = Rx Ry Rz).

There are no markers in the file, so the trial has no rotor-speed channel: the body-fixed markers of
the layout (g1, g2, g3, g6) are placed at the measured pose, so the one estimator runs unchanged; the
rotor markers g4, g5 are absent for the whole take and the trial says ``channels_absent: [rotor_speed]``.

The object's frame is the vehicle's ROS body frame (base_link: x forward, y left, z up) with its origin
at ``object_origin_cm`` [SL, BL, WL] from F (layout file; default F itself, the top of the vehicle on
its axis).  With ``up="y"`` the object's axes are read in the same Y-up convention as the positions.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from rotochute_sim.errors import TrialError
from rotochute_sim.model.frames import D
from rotochute_sim.trials.format import Trial
from rotochute_sim.trials.importers.common import (
    Label,
    Text,
    axes_matrix,
    build_trial,
    group_cells,
    length_scale,
    say,
)
from rotochute_sim.trials.importers.options import options_from
from rotochute_sim.trials.importers.vicon_sections import frames_of, grouped_labels, section

FORMAT = "vicon-tracker"
_HEADS = ("RX", "RY", "RZ", "TX", "TY", "TZ")
_ANGLE_UNITS = {"deg": True, "degrees": True, "rad": False, "radians": False}


def _choose_object(txt: Text, labels: list[Label], want: str | None) -> Label:
    if want is not None:
        hits = [lb for lb in labels if lb.name == want] or [lb for lb in labels if lb.marker_part == want]
        if len(hits) != 1:
            what = "no object" if not hits else "more than one object"
            raise txt.err(
                labels[0].row,
                None,
                f"--map object={want}: {what} of that name (objects: {', '.join(lb.name for lb in labels)})",
            )
        say(f"{FORMAT}: object {hits[0].describe()}: --map object={want}")
        return hits[0]
    if len(labels) == 1:
        say(f"{FORMAT}: object {labels[0].describe()}: the only object in the file")
        return labels[0]
    hits = [lb for lb in labels if "rotochute" in lb.name.lower()]
    if len(hits) != 1:
        raise txt.err(
            labels[0].row,
            None,
            f"the file tracks {len(labels)} objects ({', '.join(lb.describe() for lb in labels)}); "
            "choose the vehicle with --map object=NAME",
        )
    say(f"{FORMAT}: object {hits[0].describe()}: its name contains 'rotochute'")
    return hits[0]


def _equivalent_marker_noise(m: np.ndarray) -> float:
    """Per-axis marker noise (m) that a rigid fit of the K markers (N,K,3) would turn into their frame-to-frame scatter.

    The scatter of each placed marker is taken from its second differences (white noise of sigma s:
    var = 6 s^2; a robust MAD, so impacts do not count); a rigid fit of K points with per-axis noise
    sigma_m leaves 6 of 3K degrees of freedom in the fitted points, s^2 = sigma_m^2 * 2 / K.
    Diagnose's noise floors need it: the placed markers themselves are exactly rigid.
    """
    d2 = m[2:] - 2.0 * m[1:-1] + m[:-2]
    d2 = d2[np.isfinite(d2).all(axis=(1, 2))]
    if len(d2) < 10:
        return 0.0
    mad = np.median(np.abs(d2 - np.median(d2, axis=0)), axis=0)  # (K,3)
    s = 1.4826 * mad / np.sqrt(6.0)
    return float(np.sqrt(np.mean(s**2)) * np.sqrt(m.shape[1] / 2.0))


def import_vicon_tracker(path: Path, commands: str | Path | None = None, **options: Any) -> Trial:
    """A pose-only Trial (SI, world Z up; markers g1, g2, g3, g6 placed at the measured pose, no rotor speed) from a Vicon Tracker object CSV."""
    opts = options_from(**options)
    markers_asked = [k for k in opts.marker_map if k != "object"]
    if markers_asked:
        raise TrialError(f"--map {markers_asked[0]}=...: a {FORMAT} export has no markers; only --map object=NAME")
    txt = Text.read(path)
    s, _ = section(txt, "Objects", "Vicon Tracker")
    labels = grouped_labels(txt, s, _HEADS, strip=("Global Angle ", "Global Position "))
    obj = _choose_object(txt, labels, opts.marker_map.get("object"))
    pos_name = txt.cell(s.label_row, obj.col + 3)
    if pos_name.startswith("Global Position ") and pos_name[len("Global Position ") :].strip() != obj.name:
        raise txt.err(s.label_row, obj.col + 3, f"position label {pos_name!r} names another object than {obj.name!r}")
    au = txt.cell(s.units_row, obj.col)
    for k in range(3):
        u = txt.cell(s.units_row, obj.col + k)
        if u.lower() not in _ANGLE_UNITS or u != au:
            raise txt.err(
                s.units_row, obj.col + k, f"expected the angle unit deg or rad (as in column {obj.col + 1}), got {u!r}"
            )
        v = txt.cell(s.units_row, obj.col + 3 + k)
        if v != txt.cell(s.units_row, obj.col + 3):
            raise txt.err(s.units_row, obj.col + 3 + k, f"unit {v!r} differs from the other translation columns")
    scale, unit = length_scale(txt, txt.cell(s.units_row, obj.col + 3), (s.units_row, obj.col + 3), opts)
    up = opts.up or "z"
    frames = frames_of(txt, s)
    cells = group_cells(txt, s.data_rows, obj.col, 6, f"object {obj.name}")
    nan = np.isnan(cells)
    ok = ~nan.any(axis=1)
    if not ok.any():
        raise txt.err(obj.row, obj.col, f"object {obj.describe()} is empty in every frame: absent from the whole take")
    rotation = opts.rotation or "helical"
    ang = cells[ok, :3]
    degrees = _ANGLE_UNITS[au.lower()]
    if rotation == "helical":
        R_file = Rotation.from_rotvec(np.radians(ang) if degrees else ang).as_matrix()
    else:
        R_file = Rotation.from_euler("XYZ", ang, degrees=degrees).as_matrix()  # intrinsic X, Y, Z: R = Rx Ry Rz
    A = axes_matrix(up)
    R_w = A @ R_file @ A.T  # object (base_link) axes -> world
    p_w = cells[ok, 3:] @ A.T * scale
    layout = opts.layout
    body = list(layout.base_names)
    # body-fixed markers in base_link axes from the object origin: D maps paper body [SL, BL, WL] to FLU
    b = (np.array([layout.position_F(n) for n in body]) - opts.object_origin_F) @ D.T
    markers = {}
    for i, n in enumerate(body):
        m = np.full((len(frames), 3), np.nan)
        m[ok] = p_w + np.einsum("nij,j->ni", R_w, b[i])
        markers[n] = m
    noise = _equivalent_marker_noise(np.stack([markers[n] for n in body], axis=1))
    say(
        f"{FORMAT}: pose-only trial: markers {', '.join(body)} placed at the measured pose; "
        f"rotor markers {', '.join(layout.rotor_names)} absent, so no rotor-speed channel"
    )
    meta = {
        "objects_line": s.row + 1,
        "frame_rate_hz": s.rate,
        "objects": [lb.name for lb in labels],
        "angle_unit": au,
        "length_unit": unit,
    }
    extra = {
        "pose_only": {
            "object": obj.name,
            "rotation": rotation,
            "object_origin_cm": [round(float(c) * 100.0, 6) for c in opts.object_origin_F],
            "markers_synthesized": body,
            "frames_tracked": int(ok.sum()),
            "marker_noise_mm": round(noise * 1e3, 4),
        }
    }
    return build_trial(
        txt.path, FORMAT, opts, commands, s.rate, frames, None, markers, meta, {"object": obj.name}, up, unit, extra
    )
