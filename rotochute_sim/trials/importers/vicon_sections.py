"""The section layout of Vicon's CSV exports (Nexus, Tracker), read with line and column.

A file holds one or more sections, separated by a blank line; each is

    Trajectories                         <- the section's name, alone on its line
    500                                  <- its frame rate, Hz
    ,,Rotochute:g1,,,Rotochute:g2,,,...  <- a name over the first column of each group
    Frame,Sub Frame,X,Y,Z,X,Y,Z,...      <- the column heads
    ,,mm,mm,mm,mm,mm,mm,...              <- units
    1,0,12.3,-60.1,210.4,...             <- data, one row a frame (Devices: a row a sub frame)

Empty cells are gaps (an occluded marker).  Devices (force plates, analog) come first in a Nexus
export, Model Outputs / Segments / Joints may follow; an importer takes the section it needs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rotochute_sim.trials.importers.common import Label, Text, number_cells, parse_frames

__all__ = ["Section", "find_sections", "section", "grouped_labels", "check_rate_against_devices"]


@dataclass
class Section:
    """One section: its name, 0-based rows of the name/rate/labels/heads/units lines, the data rows and the rate (Hz)."""

    name: str
    row: int
    rate: float
    data_rows: list[int] = field(default_factory=list)

    @property
    def rate_row(self) -> int:
        return self.row + 1

    @property
    def label_row(self) -> int:
        return self.row + 2

    @property
    def head_row(self) -> int:
        return self.row + 3

    @property
    def units_row(self) -> int:
        return self.row + 4


def number(c: str) -> float | None:
    """A cell's finite number, else None (a title, a unit, an empty cell)."""
    try:
        v = float(c)
    except ValueError:
        return None
    return v if math.isfinite(v) else None


def _is_title(txt: Text, i: int) -> bool:
    r = txt.row(i)
    return bool(r) and bool(r[0]) and not any(r[1:]) and number(r[0]) is None


def find_sections(txt: Text) -> list[Section]:
    """Every section of a Vicon CSV export: a title line followed by a frame-rate line."""
    out = []
    i = 0
    n = len(txt.rows)
    while i < n:
        if _is_title(txt, i) and i + 1 < n and txt.cell(i + 1, 0) and number(txt.cell(i + 1, 0)) is not None:
            s = Section(txt.cell(i, 0), i, float(txt.cell(i + 1, 0)))
            k = s.units_row + 1
            while k < n and not txt.blank(k) and not _is_title(txt, k):
                s.data_rows.append(k)
                k += 1
            out.append(s)
            i = k
        else:
            i += 1
    return out


def section(txt: Text, name: str, fmt: str) -> tuple[Section, list[Section]]:
    """The section called ``name`` (case-insensitive) and all sections; a missing or doubled one is a TrialError."""
    secs = find_sections(txt)
    hits = [s for s in secs if s.name.lower() == name.lower()]
    found = ", ".join(f"{s.name} (line {s.row + 1})" for s in secs) or "none"
    if not hits:
        titled = [i for i in range(len(txt.rows)) if _is_title(txt, i) and txt.cell(i, 0).lower() == name.lower()]
        if titled:  # the section is there, its frame-rate line is not a number
            i = titled[0]
            raise txt.err(
                i + 1,
                0,
                f"the '{name}' section (line {i + 1}) needs its frame rate (Hz) on the next line, got "
                f"{','.join(c for c in txt.row(i + 1) if c)!r}",
            )
        raise txt.err(
            None,
            None,
            f"no '{name}' section (a line '{name}', then the frame rate); sections found: {found}; "
            f"is this a {fmt} CSV export?",
        )
    if len(hits) > 1:
        raise txt.err(hits[1].row, 0, f"a second '{name}' section (the first is on line {hits[0].row + 1})")
    s = hits[0]
    if not s.rate > 0:
        raise txt.err(
            s.rate_row, 0, f"frame rate of the {name} section must be a positive number of Hz, got {s.rate:g}"
        )
    head = txt.row(s.head_row)
    if txt.cell(s.head_row, 0) != "Frame" or txt.cell(s.head_row, 1) != "Sub Frame":
        j = 0 if txt.cell(s.head_row, 0) != "Frame" else 1
        raise txt.err(
            s.head_row,
            j,
            f"expected the column heads 'Frame,Sub Frame,...' of the {name} section, got {','.join(head[:4])!r}",
        )
    if not s.data_rows:
        raise txt.err(s.units_row, None, f"the {name} section has no data rows")
    _check_row_lengths(txt, s)
    return s, secs


def _check_row_lengths(txt: Text, s: Section) -> None:
    """Every data row as long as the column heads: a shorter one is a line cut short (a file cut while written), a
    longer one holds values no column is named for (empty trailing cells, a trailing comma, are fine)."""
    head = txt.row(s.head_row)
    width = max((j + 1 for j, c in enumerate(head) if c), default=0)
    for i in s.data_rows:
        r = txt.row(i)
        filled = max((j + 1 for j, c in enumerate(r) if c), default=0)
        if len(r) < width:
            raise txt.err(
                i,
                None,
                f"the line is cut short: {len(r)} of the {width} cells the column heads (line "
                f"{s.head_row + 1}) name; a file cut while written? Remove the line, or export again",
            )
        if filled > width:
            raise txt.err(
                i, width, f"the line has values beyond the {width} columns the heads (line {s.head_row + 1}) name"
            )


def grouped_labels(txt: Text, s: Section, heads: tuple[str, ...], strip: tuple[str, ...] = ()) -> list[Label]:
    """Names of the column groups (heads e.g. X,Y,Z): each name over the first head of its group, nothing over the others, no group unnamed."""
    head = txt.row(s.head_row)
    width = len(heads)
    last = max((j for j, c in enumerate(head) if c), default=1)
    labels = []
    j = 2
    while j <= last:
        name = txt.cell(s.label_row, j)
        got = [txt.cell(s.head_row, j + k) for k in range(width)]
        if got != list(heads):
            if name:
                raise txt.err(
                    s.label_row,
                    j,
                    f"label {name!r} does not line up with its {','.join(heads)} columns: the heads below it "
                    f"(line {s.head_row + 1}, columns {j + 1}-{j + width}) are {','.join(got)!r}",
                )
            raise txt.err(
                s.head_row,
                j,
                f"expected the heads {','.join(heads)} of a named column group here, got {','.join(got)!r}",
            )
        if not name:
            raise txt.err(
                s.label_row,
                j,
                f"no name over the {heads[0]} column (line {s.head_row + 1}, column {j + 1}): the label row does not "
                f"line up with its {','.join(heads)} columns",
            )
        for k in range(1, width):
            stray = txt.cell(s.label_row, j + k)
            if stray and not any(stray.startswith(p) for p in strip):
                raise txt.err(
                    s.label_row,
                    j + k,
                    f"label {stray!r} sits over the {heads[k]} column; each name must sit over the {heads[0]} "
                    f"column of its {','.join(heads)} group",
                )
        for p in strip:
            if name.startswith(p):
                name = name[len(p) :].strip()
        labels.append(Label(name, s.label_row, j))
        j += width
    if not labels:
        raise txt.err(s.label_row, None, f"the {s.name} section names no column groups")
    return labels


def frames_of(txt: Text, s: Section) -> np.ndarray:
    """Frame numbers of a section's data rows (integers, increasing) after checking Sub Frame is 0."""
    frames = parse_frames(txt, s.data_rows, 0)
    sub = number_cells(txt, s.data_rows, [1], "Sub Frame")[:, 0]
    bad = np.flatnonzero(np.nan_to_num(sub, nan=0.0) != 0)
    if bad.size:
        k = int(bad[0])
        raise txt.err(
            s.data_rows[k], 1, f"Sub Frame must be 0 in the {s.name} section, got {txt.cell(s.data_rows[k], 1)!r}"
        )
    return frames


def check_rate_against_devices(txt: Text, s: Section, secs: list[Section]) -> None:
    """A Devices section runs at an integer number of sub frames per frame: its rate / sub frames must be this section's rate."""
    for d in secs:
        if d.name.lower() != "devices" or not d.data_rows:
            continue
        sub = number_cells(txt, d.data_rows, [1], "Sub Frame")[:, 0]
        n_sub = int(np.nanmax(sub)) + 1 if np.isfinite(sub).any() else 1
        implied = d.rate / n_sub
        if not math.isclose(implied, s.rate, rel_tol=1e-6):
            raise txt.err(
                s.rate_row,
                0,
                f"frame rate {s.rate:g} Hz disagrees with the frame numbers of the Devices section (line {d.row + 1}: "
                f"{d.rate:g} Hz, {n_sub} sub frames per frame -> {implied:g} Hz)",
            )
