"""What the three motion-capture importers share: the text with line and column, cells and frame numbers,
axes and units to the trial world, the commands, the Trial built at the end (the options are in
:mod:`.options`, the marker names in :mod:`.names`).

Conventions of every importer (the README's "Measurements from motion capture"):

* **Time**: the file's first frame is at ``t0`` s (default 0) on the clock of commands.csv; later frames
  at ``t0 + (frame - first frame) / rate``, so dropped frames keep their place in time.
* **Axes**: ``up="z"`` keeps the file's axes; ``up="y"`` (Motive's default) turns them about X:
  world X = x, Y = -z, Z = y.  A rotation read from the file turns the same way (R_world = A R A^T).
* **Units**: the unit the file states (units row, ``Length Units``) is used; ``--units`` must agree with it,
  and is what a file that states none is in.
* **Names**: ``--map g1=NAME,...`` says which column is which marker (``NAME`` the full label or the part
  after the subject prefix, ``none`` for a marker not in the take); without it a label whose marker part
  is the marker's name (``g1``, ``Rotochute:G1``, ``rc_g1``) is taken.  Every choice is printed; two
  candidates for one marker is an error that lists them.
"""

from __future__ import annotations

import csv
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rotochute_sim.errors import CommandError, TrialError
from rotochute_sim.trials.format import InternalMass, Trial

if TYPE_CHECKING:  # pragma: no cover
    from rotochute_sim.trials.importers.options import ImportOptions

__all__ = [
    "say",
    "Text",
    "Label",
    "length_scale",
    "axes_matrix",
    "to_world",
    "read_take_commands",
    "number_cells",
    "parse_frames",
    "check_frames",
    "group_cells",
    "read_markers",
    "build_trial",
]

#: length unit names as the vendors write them -> metres per unit
_UNITS = {
    "mm": 1e-3,
    "millimeter": 1e-3,
    "millimeters": 1e-3,
    "millimetre": 1e-3,
    "millimetres": 1e-3,
    "cm": 1e-2,
    "centimeter": 1e-2,
    "centimeters": 1e-2,
    "centimetre": 1e-2,
    "centimetres": 1e-2,
    "m": 1.0,
    "meter": 1.0,
    "meters": 1.0,
    "metre": 1.0,
    "metres": 1.0,
}


def say(msg: str) -> None:
    """One line of what the import found (on stderr, indented under the command's own lines)."""
    print(f"  {msg}", file=sys.stderr)


# ---- text with line and column --------------------------------------------------------------
@dataclass
class Text:
    """A CSV file as rows of stripped cells; ``rows[i]`` is line ``i + 1``."""

    path: Path
    rows: list[list[str]]

    @classmethod
    def read(cls, path: Path) -> Text:
        """Read ``path`` (UTF-8, BOM allowed; comma- or, if no comma is in its head, semicolon-separated; quotes honoured) into rows of cells."""
        try:
            text = Path(path).read_text(encoding="utf-8-sig")
        except FileNotFoundError:
            raise TrialError(f"{path}: file not found") from None
        except IsADirectoryError:
            raise TrialError(f"{path}: is a directory; expected a CSV export file") from None
        except UnicodeDecodeError as exc:
            raise TrialError(f"{path}: not a UTF-8 text file ({exc.reason} at byte {exc.start})") from None
        except OSError as exc:
            raise TrialError(f"{path}: cannot be read ({exc.strerror})") from None
        lines = text.splitlines()
        head = [ln for ln in lines[:20] if ln.strip()]
        # a spreadsheet's re-save in a locale with decimal commas separates the cells by ';'
        sep = ";" if head and not any("," in ln for ln in head) and any(";" in ln for ln in head) else ","
        rows = [[c.strip() for c in r] for r in csv.reader(lines, delimiter=sep)]
        if not any(any(r) for r in rows):
            raise TrialError(f"{path}: empty file")
        return cls(Path(path), rows)

    def row(self, i: int) -> list[str]:
        """Cells of 0-based row i (empty list past the end)."""
        return self.rows[i] if 0 <= i < len(self.rows) else []

    def cell(self, i: int, j: int) -> str:
        """Cell j of row i ('' when the row is shorter)."""
        r = self.row(i)
        return r[j] if j < len(r) else ""

    def blank(self, i: int) -> bool:
        """Row i is empty (or only commas)."""
        return not any(self.row(i))

    def err(self, i: int | None, j: int | None, msg: str) -> TrialError:
        """A one-line TrialError at 0-based row i, column j (either may be None)."""
        where = str(self.path)
        if i is not None:
            where += f":{i + 1}"
            if j is not None:
                where += f":{j + 1}"
        return TrialError(f"{where}: {msg}")


def number_cells(txt: Text, rows: Sequence[int], cols: Sequence[int], what: str) -> np.ndarray:
    """Floats of the cells (rows x cols) of txt, NaN for an empty cell; a cell that is not a number is a TrialError."""
    out = np.full((len(rows), len(cols)), np.nan)
    for a, i in enumerate(rows):
        r = txt.rows[i]
        for b, j in enumerate(cols):
            c = r[j] if j < len(r) else ""
            if not c:
                continue
            try:
                v = float(c)
            except ValueError:
                v = math.nan
            if not math.isfinite(v) or "_" in c:
                raise txt.err(i, j, f"{what}: expected a number or an empty cell, got {c!r}")
            out[a, b] = v
    return out


def check_frames(txt: Text, rows: Sequence[int], col: int, frames: np.ndarray) -> None:
    """Frame numbers must increase: a repeated or smaller one is a TrialError at its line."""
    d = np.diff(frames)
    bad = np.flatnonzero(d <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        kind = "duplicated frame" if d[k - 1] == 0 else "frame goes backward"
        raise txt.err(rows[k], col, f"{kind}: frame {frames[k]} after frame {frames[k - 1]} on line {rows[k - 1] + 1}")


def parse_frames(txt: Text, rows: Sequence[int], col: int) -> np.ndarray:
    """Integer frame numbers of column col, increasing (TrialError naming line and column otherwise)."""
    f = number_cells(txt, rows, [col], "frame number")[:, 0]
    for k, v in enumerate(f):
        if not np.isfinite(v) or v != round(v):
            raise txt.err(rows[k], col, f"expected an integer frame number, got {txt.cell(rows[k], col)!r}")
    frames = f.astype(np.int64)
    check_frames(txt, rows, col, frames)
    return frames


# ---- options ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Label:
    """One named column group of the file: its full name, 0-based row and first column, and kind (e.g. Marker)."""

    name: str
    row: int
    col: int
    kind: str = ""

    @property
    def marker_part(self) -> str:
        """The name after the subject prefix ('Rotochute:g1' -> 'g1')."""
        return self.name.rsplit(":", 1)[-1].strip()

    def describe(self) -> str:
        """'name' (kind, line L, column C) for messages."""
        kind = f"{self.kind}, " if self.kind else ""
        return f"'{self.name}' ({kind}line {self.row + 1}, column {self.col + 1})"


def group_cells(txt: Text, rows: Sequence[int], col: int, width: int, what: str) -> np.ndarray:
    """(N, width) floats of the column group starting at col; a row with some but not all of its cells empty is a TrialError."""
    v = number_cells(txt, rows, list(range(col, col + width)), what)
    nan = np.isnan(v)
    part = np.flatnonzero(nan.any(axis=1) & ~nan.all(axis=1))
    if part.size:
        k = int(part[0])
        raise txt.err(
            rows[k], col + int(np.argmax(nan[k])), f"{what} is partly empty; a gap empties all {width} of its cells"
        )
    return v


def read_markers(
    txt: Text, rows: Sequence[int], chosen: Mapping[str, Label], up: str, scale: float
) -> dict[str, np.ndarray]:
    """World positions (N, 3) m, NaN in gaps, of each chosen marker's X, Y, Z group; one empty in every frame is a TrialError."""
    markers = {
        t: to_world(group_cells(txt, rows, lb.col, 3, f"marker {lb.name}"), up, scale) for t, lb in chosen.items()
    }
    for target, lb in chosen.items():
        if not np.isfinite(markers[target]).any():
            raise txt.err(
                lb.row,
                lb.col,
                f"marker {target} ({lb.name!r}) is empty in every frame: absent from the whole take "
                f"(--map {target}=none if it was not on the vehicle)",
            )
    return markers


# ---- axes and units ----------------------------------------------------------------------------
def length_scale(
    txt: Text, stated: str | None, where: tuple[int | None, int | None], opts: ImportOptions
) -> tuple[float, str]:
    """Metres per file unit and the unit's name: the file's statement, checked against --units; --units (mm default) if it states none."""
    if stated:
        key = stated.strip().lower()
        if key not in _UNITS:
            raise txt.err(*where, f"unknown length unit {stated!r}; expected mm, cm or m (Millimeters, Meters)")
        scale = _UNITS[key]
        if opts.units is not None and not math.isclose(_UNITS[opts.units], scale):
            raise txt.err(*where, f"the file says its lengths are in {stated}, --units says {opts.units}")
        return scale, stated
    unit = opts.units or "mm"
    if opts.units is None:  # said, not silently assumed: a file in metres read as mm is 1000x too small
        import warnings

        warnings.warn(
            f"{txt.path}: the file states no length unit: read as mm (--units m|mm if it is not)", stacklevel=2
        )
    return _UNITS[unit], unit


def axes_matrix(up: str) -> np.ndarray:
    """A: file axes -> trial world (Z up); 'y': a turn of +90 deg about X (world X = x, Y = -z, Z = y)."""
    if up == "z":
        return np.eye(3)
    return np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def to_world(xyz: np.ndarray, up: str, scale: float) -> np.ndarray:
    """Points (..., 3) in file axes and units -> trial world (Z up), m."""
    return np.asarray(xyz, dtype=float) @ axes_matrix(up).T * scale


# ---- commands, internal mass and the Trial ------------------------------------------------------
def read_take_commands(commands: str | Path | None, path: Path, fmt: str):
    """The take's commands.csv (rpm, deg as sent) as Commands (rad/s, rad); a take without one is a TrialError."""
    from rotochute_sim.trials.commands import read_commands

    if commands is None:
        raise TrialError(
            f"{path}: a {fmt} export holds no commands: give --commands commands.csv (what was sent during the take)"
        )
    try:
        return read_commands(commands)
    except CommandError as exc:
        raise TrialError(str(exc)) from None


def _default_d_im() -> float:
    from rotochute_sim.model.params import load_params

    return float(load_params().get("vehicle.internal_mass_d_ref"))


def build_trial(
    path: Path,
    fmt: str,
    opts: ImportOptions,
    commands: str | Path | None,
    frame_rate: float,
    frames: np.ndarray,
    time_file: np.ndarray | None,
    markers: Mapping[str, np.ndarray],
    metadata: Mapping[str, Any],
    chosen: Mapping[str, str],
    up: str,
    length_unit: str,
    extra: Mapping[str, Any] | None = None,
) -> Trial:
    """The Trial (SI, world Z up) of an import: markers {name: (N,3) m world, NaN = gap}, time from t0 (and the file's own time, if any)."""
    cmd = read_take_commands(commands, path, fmt)
    names = opts.layout.names
    n = len(frames)
    m = np.full((n, len(names), 3), np.nan)
    for i, name in enumerate(names):
        if name in markers:
            m[:, i, :] = markers[name]
    t_rel = (frames - frames[0]) / frame_rate if time_file is None else time_file - time_file[0]
    im = opts.internal_mass or InternalMass(_default_d_im(), float(cmd.psi[0]))
    absent_markers = [nm for nm in names if nm not in markers]
    channels_absent = []
    if all(r in absent_markers for r in opts.layout.rotor_names):
        channels_absent.append("rotor_speed")
    info: dict[str, Any] = {
        "format": fmt,
        "file": path.name,
        "path": str(path.resolve()),
        "commands_file": str(commands),
        "frame_rate_hz": float(frame_rate),
        "first_frame": int(frames[0]),
        "last_frame": int(frames[-1]),
        "dropped_frames": int(frames[-1] - frames[0] + 1 - n),
        "t0_s": float(opts.t0),
        "up": up,
        "length_unit": length_unit,
        "layout_file": opts.layout_file,
        "columns": dict(chosen),
        "markers_absent": absent_markers,
        "metadata": _plain(metadata),
    }
    meta: dict[str, Any] = {"imported": info}
    if channels_absent:
        meta["channels_absent"] = channels_absent
    if extra:
        meta.update(_plain(extra))
    if opts.internal_mass is None:
        info["internal_mass"] = "vehicle.internal_mass_d_ref and the first servo command"
    return Trial(
        name=path.stem,
        description=f"imported from {path.name} ({fmt})",
        frame_rate_hz=float(frame_rate),
        layout=opts.layout,
        internal_mass=im,
        frame=np.asarray(frames, dtype=np.int64),
        time=opts.t0 + np.asarray(t_rel, dtype=float),
        markers=m,
        marker_names=tuple(names),
        cmd_time=np.asarray(cmd.time_s, float).copy(),
        rotor_cmd=np.asarray(cmd.rotor, float).copy(),
        servo_cmd=np.asarray(cmd.psi, float).copy(),
        truth=None,
        extra=meta,
        source=str(path),
        length_unit="mm",
    )


def _plain(v: Any) -> Any:
    """v with numpy scalars and tuples made plain YAML types (for trial.yaml)."""
    if isinstance(v, Mapping):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v
