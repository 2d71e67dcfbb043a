"""Vicon Nexus CSV export (File > Export > CSV): the Trajectories section as a trial.

The ``Trajectories`` section (layout in :mod:`.vicon_sections`): the frame rate line, the
``Subject:Marker`` label row with each name over its X, Y, Z columns, ``Frame,Sub Frame,X,Y,Z,...``,
the units row (mm), the data; empty cells are gaps.  Other sections (Devices before it, Model
Outputs, Segments, Joints after it) are skipped, but a Devices section must run at a whole number of
sub frames per trajectory frame.  Time comes from the frame number and the rate; Z is up unless
``up="y"``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rotochute_sim.trials.format import Trial
from rotochute_sim.trials.importers.common import (
    Text,
    build_trial,
    length_scale,
    read_markers,
)
from rotochute_sim.trials.importers.names import map_markers
from rotochute_sim.trials.importers.options import options_from
from rotochute_sim.trials.importers.vicon_sections import (
    check_rate_against_devices,
    frames_of,
    grouped_labels,
    number,
    section,
)

FORMAT = "vicon-nexus"


def import_vicon_nexus(path: Path, commands: str | Path | None = None, **options: Any) -> Trial:
    """A Trial (SI, world Z up) from the Trajectories section of a Vicon Nexus CSV export and the take's commands.csv."""
    opts = options_from(**options)
    txt = Text.read(path)
    s, secs = section(txt, "Trajectories", "Vicon Nexus")
    check_rate_against_devices(txt, s, secs)
    labels = grouped_labels(txt, s, ("X", "Y", "Z"))
    stated = txt.cell(s.units_row, labels[0].col)
    if stated and number(stated) is not None:
        raise txt.err(
            s.units_row,
            labels[0].col,
            f"expected the units row (mm under each X, Y, Z) below the column heads (line {s.head_row + 1}), got the "
            f"number {stated!r}: is the units row missing?",
        )
    for lb in labels:
        for k in range(3):
            u = txt.cell(s.units_row, lb.col + k)
            if u != stated:
                raise txt.err(
                    s.units_row, lb.col + k, f"unit {u!r} differs from {stated!r} of column {labels[0].col + 1}"
                )
    scale, unit = length_scale(txt, stated, (s.units_row, labels[0].col), opts)
    up = opts.up or "z"
    chosen = map_markers(txt, labels, opts, FORMAT)
    frames = frames_of(txt, s)
    markers = read_markers(txt, s.data_rows, chosen, up, scale)
    subjects = sorted({lb.name.rsplit(":", 1)[0] for lb in labels if ":" in lb.name})
    meta = {
        "sections": {x.name: x.row + 1 for x in secs},
        "trajectories_line": s.row + 1,
        "frame_rate_hz": s.rate,
        "length_unit": unit,
        "subjects": subjects,
        "labels": [lb.name for lb in labels],
    }
    return build_trial(
        txt.path,
        FORMAT,
        opts,
        commands,
        s.rate,
        frames,
        None,
        markers,
        meta,
        {k: lb.name for k, lb in chosen.items()},
        up=up,
        length_unit=unit,
    )
