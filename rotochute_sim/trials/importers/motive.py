"""OptiTrack Motive CSV export (File > Export Tracking Data > CSV) as a trial.

Layout (format versions 1.2x):

    Format Version,1.23,Take Name,hop,Capture Frame Rate,240.000000,Export Frame Rate,240.000000,...,
        Rotation Type,Quaternion,Length Units,Meters,Coordinate Space,Global      <- metadata, key,value pairs
    (blank)
    ,Type,Rigid Body,...,Marker,Marker,Marker,...            <- kind of each column
    ,Name,Rotochute,...,Rotochute:g1,Rotochute:g1,...        <- asset or marker name
    ,ID,1,...,...                                            <- Motive's ids
    [,Parent,...]                                            <- bones only, newer versions
    ,,Rotation,...,Position,Position,Position,...            <- quantity
    Frame,Time (Seconds),X,Y,Z,W,...,X,Y,Z,...               <- axis heads (a TimeCode column may follow Time)
    0,0.000000,...                                           <- data; empty cells where not tracked

Marker columns are ``Marker`` (the measured marker) and ``Rigid Body Marker`` (where the rigid body's
solve puts it); a name found in both is taken from ``Marker``.  Rigid body and bone poses are skipped.
Motive's world is Y up and its lengths metres by default: ``up`` defaults to ``y`` here.  Time is the
``Time (Seconds)`` column, which must agree with the frame numbers at the export frame rate.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from rotochute_sim.trials.format import Trial
from rotochute_sim.trials.importers.common import (
    Label,
    Text,
    build_trial,
    length_scale,
    number_cells,
    parse_frames,
    read_markers,
)
from rotochute_sim.trials.importers.names import map_markers
from rotochute_sim.trials.importers.options import options_from

FORMAT = "motive"
_MARKER_KINDS = ("Marker", "Rigid Body Marker", "Bone Marker")
_HEADER_ROWS = ("Type", "Name", "ID", "Parent")


def _metadata(txt: Text) -> dict[str, str]:
    r = txt.row(0)
    if not r or r[0] != "Format Version":
        raise txt.err(0, 0, f"expected Motive's metadata line 'Format Version,...', got {','.join(r[:2])!r}")
    meta = {}
    for j in range(0, len(r) - 1, 2):
        if r[j]:
            meta[r[j]] = r[j + 1]
    return meta


def _rate(txt: Text, meta: dict[str, str]) -> tuple[float, str]:
    for key in ("Export Frame Rate", "Capture Frame Rate"):
        if key in meta:
            try:
                v = float(meta[key])
            except ValueError:
                v = math.nan
            if not (math.isfinite(v) and v > 0):
                raise txt.err(
                    0, txt.row(0).index(key) + 1, f"'{key}' must be a positive number of Hz, got {meta[key]!r}"
                )
            return v, key
    raise txt.err(0, None, "the metadata line has no 'Capture Frame Rate' (or 'Export Frame Rate')")


def _header(txt: Text) -> tuple[dict[str, int], int, int]:
    """0-based rows of the Type/Name/ID/Parent rows, of the quantity row and of the axis heads row."""
    rows: dict[str, int] = {}
    qty = head = None
    for i in range(1, min(len(txt.rows), 40)):
        key = txt.cell(i, 1) if not txt.cell(i, 0) else txt.cell(i, 0)
        if txt.cell(i, 0) == "Frame":
            head = i
            break
        if key in _HEADER_ROWS:
            rows[key] = i
        elif not txt.cell(i, 0) and not txt.cell(i, 1) and any(txt.row(i)[2:]):
            qty = i
    if head is None:
        raise txt.err(None, None, "no 'Frame,Time (Seconds),...' row: the header of a Motive export is missing")
    for key in ("Type", "Name"):
        if key not in rows:
            raise txt.err(head, None, f"missing the '{key}' header row above the axis heads")
    if qty is None:
        raise txt.err(head, None, "missing the quantity row (',,Position,Position,...') above the axis heads")
    if txt.cell(head, 1) != "Time (Seconds)":
        raise txt.err(head, 1, f"expected the column 'Time (Seconds)', got {txt.cell(head, 1)!r}")
    return rows, qty, head


def _marker_labels(txt: Text, rows: dict[str, int], qty: int, head: int, first: int) -> list[Label]:
    tr, nr = rows["Type"], rows["Name"]
    last = max(len(txt.row(head)), len(txt.row(tr)))
    labels = []
    j = first
    while j < last:
        kind, name, q = txt.cell(tr, j), txt.cell(nr, j), txt.cell(qty, j)
        if kind not in _MARKER_KINDS or q != "Position":
            j += 1
            continue
        for k, axis in enumerate("XYZ"):
            c = j + k
            got = (txt.cell(tr, c), txt.cell(nr, c), txt.cell(qty, c), txt.cell(head, c))
            if got[3] != axis:
                raise txt.err(
                    head,
                    c,
                    f"the label row does not line up: {kind} {name!r} (column {j + 1}) needs the heads X,Y,Z, "
                    f"got {txt.cell(head, c)!r} for {axis}",
                )
            if got[:3] != (kind, name, "Position"):
                bad = nr if got[1] != name else (tr if got[0] != kind else qty)
                raise txt.err(
                    bad,
                    c,
                    f"the label row does not line up with its X, Y, Z columns: column {c + 1} says "
                    f"{got[0]!r} {got[1]!r} {got[2]!r}, its X column {kind!r} {name!r} 'Position'",
                )
        labels.append(Label(name, nr, j, kind))
        j += 3
    if not labels:
        raise txt.err(tr, None, "no Marker or Rigid Body Marker columns: export the take with Markers ticked")
    return labels


def import_motive(path: Path, commands: str | Path | None = None, **options: Any) -> Trial:
    """A Trial (SI, world Z up) from an OptiTrack Motive CSV export (markers, Y up and metres by default) and the take's commands.csv."""
    opts = options_from(**options)
    txt = Text.read(path)
    meta = _metadata(txt)
    rate, rate_key = _rate(txt, meta)
    rows, qty, head = _header(txt)
    first = 3 if txt.cell(head, 2) == "TimeCode" else 2
    labels = _marker_labels(txt, rows, qty, head, first)
    stated = meta.get("Length Units")
    where = (0, txt.row(0).index("Length Units") + 1) if stated else (0, None)
    scale, unit = length_scale(txt, stated, where, opts)
    up = opts.up or "y"
    data = [i for i in range(head + 1, len(txt.rows)) if not txt.blank(i)]
    if not data:
        raise txt.err(head, None, "no data rows after the axis heads")
    frames = parse_frames(txt, data, 0)
    t_file = number_cells(txt, data, [1], "Time (Seconds)")[:, 0]
    miss = np.flatnonzero(np.isnan(t_file))
    if miss.size:
        raise txt.err(data[int(miss[0])], 1, "empty 'Time (Seconds)' cell")
    expect = (frames - frames[0]) / rate
    off = np.flatnonzero(np.abs((t_file - t_file[0]) - expect) > 0.25 / rate)  # a quarter frame: Motive writes 1 us
    if off.size:
        k = int(off[0])
        raise txt.err(
            data[k],
            1,
            f"frame rate {rate:g} Hz ('{rate_key}', line 1) disagrees with the frame numbers: frame {frames[k]} is at "
            f"{t_file[k]:.6f} s, expected {t_file[0] + expect[k]:.6f} s",
        )
    chosen = map_markers(txt, labels, opts, FORMAT)
    markers = read_markers(txt, data, chosen, up, scale)
    info = {"header": meta, "labels": [f"{lb.kind}:{lb.name}" for lb in labels]}
    return build_trial(
        txt.path,
        FORMAT,
        opts,
        commands,
        rate,
        frames,
        t_file,
        markers,
        info,
        {k: f"{lb.kind} {lb.name}" for k, lb in chosen.items()},
        up,
        unit,
    )
