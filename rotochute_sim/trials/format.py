"""Trials in the ``rotochute-trial/1`` format (docs/CONVENTIONS.md section 3).

A trial directory holds ``trial.yaml``, ``markers.csv`` (Vicon markers in the
``world`` frame, Z up, in ``length_unit``), ``commands.csv`` (radio commands, rpm and
deg, piecewise constant) and optionally ``truth.csv`` (simulated truth).  In memory
everything is SI: metres, seconds, rad, rad/s; ``truth`` keeps the file's columns and
units (the unit suffix stays in the key).  A rosbag2 recording is the other accepted
form of a trial and is read by :mod:`rotochute_sim.trials.bags`.

Every error that is the input's fault is a :class:`~rotochute_sim.errors.TrialError`
with one line naming the file, the line or column and what was expected.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import yaml

from rotochute_sim.errors import TrialError
from rotochute_sim.model.params import RPM
from rotochute_sim.sensing.markers import MarkerLayout
from rotochute_sim.trials.csvtext import format_table

__all__ = [
    "FORMAT",
    "InternalMass",
    "Trial",
    "write_trial",
    "is_bag_path",
    "read_csv_columns",
    "COMMAND_COLUMNS",
    "TRUTH_REQUIRED_COLUMNS",
]

FORMAT = "rotochute-trial/1"
LENGTH_UNITS = {"mm": 1e-3, "m": 1.0}
COMMAND_COLUMNS = ("time_s", "rotor_speed_cmd_rpm", "servo_cmd_deg")
TRUTH_REQUIRED_COLUMNS = ("time_s", "x_m", "y_m", "z_m", "roll_deg", "pitch_deg", "yaw_deg", "rotor_speed_rpm")
_REQUIRED_KEYS = ("format", "frame_rate_hz", "length_unit", "markers_cm", "rotor_markers", "internal_mass")
_KNOWN_KEYS = set(_REQUIRED_KEYS) | {"name", "description"}
_AXES = ("x", "y", "z")


class InternalMass(NamedTuple):
    """Internal-mass position at the start of a trial: radius d_im (m) and angle psi_im (rad) in body axes."""

    d_im: float
    psi_im: float


@dataclass(eq=False)
class Trial:
    """One recorded or simulated run, SI units; markers in the world frame (Z up), m, NaN where occluded."""

    name: str
    description: str
    frame_rate_hz: float
    layout: MarkerLayout
    internal_mass: InternalMass
    frame: np.ndarray  # (N,) int Vicon frame numbers (gaps = dropped frames)
    time: np.ndarray  # (N,) s
    markers: np.ndarray  # (N, M, 3) m, world frame, NaN where occluded
    marker_names: tuple[str, ...]
    cmd_time: np.ndarray  # (K,) s
    rotor_cmd: np.ndarray  # (K,) rad/s
    servo_cmd: np.ndarray  # (K,) rad
    truth: dict[str, np.ndarray] | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    source: str = ""
    length_unit: str = "mm"  # unit markers.csv is (to be) written in

    def command_at(self, t: float | np.ndarray) -> tuple[Any, Any]:
        """Commanded (rotor speed rad/s, internal-mass angle rad) in force at time t (s); before the first row: (0, psi_im at start)."""
        tt = np.asarray(t, dtype=float)
        i = np.searchsorted(self.cmd_time, tt, side="right") - 1
        before = i < 0
        ic = np.clip(i, 0, max(len(self.cmd_time) - 1, 0))
        if len(self.cmd_time) == 0:
            rot = np.zeros_like(tt)
            srv = np.full_like(tt, self.internal_mass.psi_im)
        else:
            rot = np.where(before, 0.0, self.rotor_cmd[ic])
            srv = np.where(before, self.internal_mass.psi_im, self.servo_cmd[ic])
        if tt.ndim == 0:
            return float(rot), float(srv)
        return rot, srv

    def fingerprint(self) -> str:
        """What the trial measured and commanded, hashed (16 hex digits): equal for the same recording whatever its
        name or file, different for any other (a calibration names the trials it was fitted on by it). Rounded to
        1 um and 1 us first, as write_trial writes them, so a trial in memory and its files read back agree."""
        h = hashlib.sha256()
        for a in (self.time, self.markers, self.cmd_time, self.rotor_cmd, self.servo_cmd):
            h.update(np.round(np.ascontiguousarray(a, dtype=float), 6).tobytes())
        h.update(repr(tuple(self.internal_mass)).encode())
        return h.hexdigest()[:16]

    @property
    def duration(self) -> float:
        """Span of the marker recording, s (last minus first time stamp; 0 for a single frame)."""
        return float(self.time[-1] - self.time[0]) if len(self.time) else 0.0

    @property
    def n_frames(self) -> int:
        """Number of marker rows (recorded frames)."""
        return int(len(self.time))

    def window(self, t0: float, t1: float, name: str) -> Trial:
        """The frames from t0 up to (not including) t1 (s, this trial's clock, kept) as a trial of their own: the
        command in force at t0 becomes its first row and the internal mass's start angle, the truth is cut alike."""
        keep = (self.time >= t0) & (self.time < t1)
        if not np.any(keep):
            raise TrialError(f"{self.source or self.name}: no frame between {t0:.3f} s and {t1:.3f} s")
        start = float(self.time[keep][0])
        rot0, psi0 = self.command_at(start)
        later = (self.cmd_time > start) & (self.cmd_time < t1)
        truth = None
        if self.truth is not None:
            tt = self.truth["time_s"]
            cut = (tt >= t0) & (tt < t1)
            truth = {k: np.asarray(v)[cut] for k, v in self.truth.items()}
        extra = dict(self.extra)
        extra["window_s"] = [start, float(self.time[keep][-1])]
        return Trial(
            name=name,
            description=f"{self.name} from {start:.3f} s to {float(self.time[keep][-1]):.3f} s",
            frame_rate_hz=self.frame_rate_hz,
            layout=self.layout,
            internal_mass=InternalMass(self.internal_mass.d_im, float(psi0)),
            frame=self.frame[keep],
            time=self.time[keep],
            markers=self.markers[keep],
            marker_names=self.marker_names,
            cmd_time=np.r_[start, self.cmd_time[later]],
            rotor_cmd=np.r_[rot0, self.rotor_cmd[later]],
            servo_cmd=np.r_[psi0, self.servo_cmd[later]],
            truth=truth,
            extra=extra,
            source=self.source,
            length_unit=self.length_unit,
        )


# --------------------------------------------------------------------------------------
# CSV
# --------------------------------------------------------------------------------------
def _not_found(path: Path) -> str:
    """'file not found', with what a trial folder holds where the file is one of a trial's."""
    if path.name in ("trial.yaml", "markers.csv") or (path.parent / "trial.yaml").is_file():
        return f"{path}: file not found (a trial needs trial.yaml, markers.csv and commands.csv)"
    return f"{path}: file not found"


def read_csv_columns(
    path: Path,
    required: tuple[str, ...] | list[str],
    may_be_empty: tuple[str, ...] | set[str] = (),
    keep_extra: bool = False,
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Numeric columns of a CSV file with a header (name -> float array, NaN for allowed empty cells) and each row's file line number."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise TrialError(_not_found(path)) from None
    except UnicodeDecodeError as exc:
        raise TrialError(f"{path}: not a UTF-8 text file ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise TrialError(f"{path}: cannot be read ({exc.strerror})") from None
    lines = text.splitlines()
    h = next((i for i, ln in enumerate(lines) if ln.strip()), None)
    if h is None:
        raise TrialError(f"{path}: empty file; expected a header with columns {', '.join(required)}")
    header = [c.strip() for c in lines[h].split(",")]
    seen: set[str] = set()
    for j, c in enumerate(header):
        if c in seen:
            raise TrialError(f"{path}:{h + 1}: column '{c}' appears twice (column {j + 1})")
        seen.add(c)
    missing = [c for c in required if c not in seen]
    if missing:
        raise TrialError(
            f"{path}:{h + 1}: missing column(s) {', '.join(missing)}; expected columns {', '.join(required)}"
        )
    ncol = len(header)
    body = [(i + 1, ln) for i, ln in enumerate(lines[h + 1 :], start=h + 1) if ln.strip()]
    if not body:
        raise TrialError(f"{path}: no data rows after the header (line {h + 1})")
    linenos = np.fromiter((b[0] for b in body), dtype=np.int64, count=len(body))
    rows = [b[1] for b in body]
    for k, ln in enumerate(rows):
        if ln.count(",") != ncol - 1:
            raise TrialError(
                f"{path}:{linenos[k]}: expected {ncol} comma-separated cells as in the header, got {ln.count(',') + 1}"
            )
    joined = ",".join(rows)
    cells = joined.split(",")
    nrow = len(rows)

    def _bad(flat: int, what: str) -> TrialError:
        r, c = divmod(flat, ncol)
        return TrialError(
            f"{path}:{linenos[r]}:{c + 1}: column '{header[c]}': expected {what}, got {cells[flat].strip()!r}"
        )

    try:
        flat = np.fromiter(map(_to_float, cells), dtype=float, count=len(cells))
    except ValueError:
        for k, c in enumerate(cells):
            try:
                _to_float(c)
            except ValueError:
                raise _bad(k, "a number") from None
        raise  # pragma: no cover
    if "_" in joined:  # float() accepts '1_000'; a CSV number does not
        for k, c in enumerate(cells):
            if "_" in c:
                raise _bad(k, "a number")
    vals = flat.reshape(nrow, ncol)
    wanted = list(required) + ([c for c in header if c not in required] if keep_extra else [])
    out: dict[str, np.ndarray] = {}
    empty_ok = set(may_be_empty)
    for cname in wanted:
        j = header.index(cname)
        col = vals[:, j]
        bad = np.flatnonzero(~np.isfinite(col))
        for r in bad:
            cell = cells[r * ncol + j]
            if cell.strip():
                raise _bad(int(r * ncol + j), "a finite number" + (" or an empty cell" if cname in empty_ok else ""))
            if cname not in empty_ok:
                raise _bad(int(r * ncol + j), "a number (empty cells are not allowed here)")
        out[cname] = col.copy()
    return out, linenos


def _to_float(c: str) -> float:
    return float(c) if c and not c.isspace() else math.nan


def _check_increasing(path: Path, col: str, v: np.ndarray, linenos: np.ndarray, strict: bool = True) -> None:
    d = np.diff(v)
    bad = np.flatnonzero(d <= 0 if strict else d < 0)
    if bad.size:
        k = int(bad[0]) + 1
        word = "increasing" if strict else "non-decreasing"
        raise TrialError(
            f"{path}:{linenos[k]}: column '{col}' must be {word} (rows in time order): "
            f"{v[k]:g} after {v[k - 1]:g} on line {linenos[k - 1]}"
        )


# --------------------------------------------------------------------------------------
# trial.yaml
# --------------------------------------------------------------------------------------
def _read_yaml(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise TrialError(_not_found(path)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise TrialError(f"{path}: cannot be read ({exc})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{path}:{mark.line + 1}:{mark.column + 1}" if mark is not None else str(path)
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise TrialError(f"{where}: not valid YAML ({problem})") from None
    if not isinstance(data, dict):
        raise TrialError(f"{path}: expected a YAML mapping with keys {', '.join(_REQUIRED_KEYS)}")
    return data


def _number(d: Mapping[str, Any], key: str, where: str, positive: bool = False) -> float:
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise TrialError(f"{where}: '{key}' must be a finite number, got {v!r}")
    if positive and v <= 0:
        raise TrialError(f"{where}: '{key}' must be positive, got {v!r}")
    return float(v)


def is_bag_path(path: str | Path) -> bool:
    """True if ``path`` is a rosbag2 recording (a directory with metadata.yaml, or a .mcap/.db3 file)."""
    p = Path(path)
    return (p.is_dir() and (p / "metadata.yaml").is_file()) or p.suffix in (".mcap", ".db3")


def read_trial_dir(path: str | Path) -> Trial:
    """Read a rotochute-trial/1 directory (trial.yaml, markers.csv, commands.csv [, truth.csv]) into SI units."""
    p = Path(path)
    if p.is_file() and p.name == "trial.yaml":
        p = p.parent
    if not p.exists():
        raise TrialError(f"{p}: no such trial directory")
    if not p.is_dir():
        raise TrialError(
            f"{p}: expected a trial directory (trial.yaml, markers.csv, commands.csv) or a rosbag2 recording"
        )
    ypath = p / "trial.yaml"
    meta = _read_yaml(ypath)
    where = str(ypath)
    for key in _REQUIRED_KEYS:
        if key not in meta:
            raise TrialError(f"{where}: missing required key '{key}'")
    if meta["format"] != FORMAT:
        raise TrialError(f"{where}: unsupported format {meta['format']!r}; expected '{FORMAT}'")
    unit = meta["length_unit"]
    if unit not in LENGTH_UNITS:
        raise TrialError(f"{where}: 'length_unit' must be mm or m, got {unit!r}")
    rate = _number(meta, "frame_rate_hz", where, positive=True)
    im = meta["internal_mass"]
    if not isinstance(im, Mapping):
        raise TrialError(f"{where}: 'internal_mass' must be a mapping {{d_im_cm: ..., psi_im_deg: ...}}")
    for key in ("d_im_cm", "psi_im_deg"):
        if key not in im:
            raise TrialError(f"{where}: missing required key 'internal_mass.{key}'")
    d_im = _number(im, "d_im_cm", where) * 1e-2
    if d_im < 0:
        raise TrialError(f"{where}: 'internal_mass.d_im_cm' must not be negative, got {im['d_im_cm']!r}")
    psi_im = math.radians(_number(im, "psi_im_deg", where))
    layout = MarkerLayout.from_trial_dict(meta, where)
    name = str(meta.get("name", p.name))
    description = str(meta.get("description", "") or "")
    extra = {k: v for k, v in meta.items() if k not in _KNOWN_KEYS}

    # markers.csv
    mpath = p / "markers.csv"
    names = layout.names
    mcols = ["frame", "time_s"] + [f"{n}_{a}" for n in names for a in _AXES]
    cols, lines = read_csv_columns(mpath, mcols, may_be_empty=set(mcols[2:]))
    frame_f = cols["frame"]
    frame = np.rint(frame_f).astype(np.int64)
    nonint = np.flatnonzero(np.abs(frame_f - frame) > 0)
    if nonint.size:
        k = int(nonint[0])
        raise TrialError(f"{mpath}:{lines[k]}:1: column 'frame': expected an integer frame number, got {frame_f[k]:g}")
    _check_increasing(mpath, "frame", frame_f, lines)
    time = cols["time_s"]
    _check_increasing(mpath, "time_s", time, lines)
    scale = LENGTH_UNITS[unit]
    markers = np.empty((len(time), len(names), 3))
    for i, n in enumerate(names):
        block = np.column_stack([cols[f"{n}_{a}"] for a in _AXES])
        nan = np.isnan(block)
        partial = np.flatnonzero(nan.any(axis=1) & ~nan.all(axis=1))
        if partial.size:
            k = int(partial[0])
            empty = [f"{n}_{a}" for a, e in zip(_AXES, nan[k]) if e]
            raise TrialError(
                f"{mpath}:{lines[k]}: marker {n} is partly empty ({', '.join(empty)} empty); "
                f"an occluded marker has all three cells {n}_x, {n}_y, {n}_z empty"
            )
        markers[:, i, :] = block * scale

    # commands.csv
    cpath = p / "commands.csv"
    ccols, clines = read_csv_columns(cpath, COMMAND_COLUMNS)
    cmd_time = ccols["time_s"]
    _check_increasing(cpath, "time_s", cmd_time, clines, strict=False)
    rpm = ccols["rotor_speed_cmd_rpm"]
    neg = np.flatnonzero(rpm < 0)
    if neg.size:
        k = int(neg[0])
        raise TrialError(
            f"{cpath}:{clines[k]}:2: column 'rotor_speed_cmd_rpm': expected a speed >= 0 rpm, got {rpm[k]:g}"
        )

    # truth.csv (optional)
    truth = None
    tpath = p / "truth.csv"
    if tpath.exists():
        # the rotor speed may be unknown before its first sample (a bag's truth: /rotor_speed held from its first
        # message on, NaN before, written empty); the pose must be there on every row
        truth, tlines = read_csv_columns(
            tpath, TRUTH_REQUIRED_COLUMNS, may_be_empty=("rotor_speed_rpm",), keep_extra=True
        )
        _check_increasing(tpath, "time_s", truth["time_s"], tlines)

    return Trial(
        name=name,
        description=description,
        frame_rate_hz=rate,
        layout=layout,
        internal_mass=InternalMass(d_im, psi_im),
        frame=frame,
        time=time,
        markers=markers,
        marker_names=tuple(names),
        cmd_time=cmd_time,
        rotor_cmd=rpm * RPM,
        servo_cmd=np.radians(ccols["servo_cmd_deg"]),
        truth=truth,
        extra=extra,
        source=str(p),
        length_unit=unit,
    )


# --------------------------------------------------------------------------------------
# writing
# --------------------------------------------------------------------------------------
def _format_rows(fmt: str, data: np.ndarray) -> str:
    """Rows of ``data`` formatted with ``fmt`` (comma-separated cell formats) per row; NaN cells become empty cells."""
    return format_table(data, fmt.split(",")) if len(data) else "\n"


def write_trial(trial: Trial, path: str | Path, length_unit: str | None = None) -> Path:
    """Write ``trial`` as a rotochute-trial/1 directory (markers.csv in length_unit, default the trial's, mm if unset); returns the directory."""
    unit = length_unit or trial.length_unit or "mm"
    if unit not in LENGTH_UNITS:
        raise ValueError(f"length_unit must be 'mm' or 'm', got {unit!r}")
    out = Path(path)
    out.mkdir(parents=True, exist_ok=True)
    names = tuple(trial.marker_names)
    m = np.asarray(trial.markers, dtype=float)
    if m.shape != (len(trial.time), len(names), 3):
        raise ValueError(f"markers must have shape (N, {len(names)}, 3), got {m.shape}")
    if np.isinf(m).any():
        raise ValueError("markers contain inf; use NaN for an occluded marker")

    meta: dict[str, Any] = {
        "format": FORMAT,
        "name": trial.name,
        "description": trial.description,
        "frame_rate_hz": float(trial.frame_rate_hz),
        "length_unit": unit,
        **trial.layout.to_trial_dict(),
        "internal_mass": {
            "d_im_cm": round(trial.internal_mass.d_im * 100.0, 9),
            "psi_im_deg": round(math.degrees(trial.internal_mass.psi_im), 9),
        },
    }
    for k, v in trial.extra.items():
        meta.setdefault(k, v)
    (out / "trial.yaml").write_text(yaml.safe_dump(meta, sort_keys=False, default_flow_style=None))

    # markers: 0.001 mm resolution in either unit
    cfmt = "%.3f" if unit == "mm" else "%.6f"
    header = "frame,time_s," + ",".join(f"{n}_{a}" for n in names for a in _AXES)
    frames = np.asarray(trial.frame, dtype=np.int64)
    if len(frames) != len(m):
        raise ValueError(f"frame must have one number per marker row ({len(m)}), got {len(frames)}")
    if len(frames) and int(np.abs(frames).max()) >= 2**53:  # written through float64 below
        raise ValueError(f"frame numbers must be below 2^53, got {int(np.abs(frames).max())}")
    data = np.column_stack(
        [frames.astype(float), np.asarray(trial.time, dtype=float), m.reshape(len(m), -1) / LENGTH_UNITS[unit]]
    )
    fmt = "%d,%.6f" + ("," + cfmt) * (3 * len(names))
    text = header + "\n" + (_format_rows(fmt, data) if len(data) else "")
    (out / "markers.csv").write_text(text)

    cmd = np.column_stack(
        [
            np.asarray(trial.cmd_time, dtype=float),
            np.asarray(trial.rotor_cmd, dtype=float) / RPM,
            np.degrees(np.asarray(trial.servo_cmd, dtype=float)),
        ]
    )
    (out / "commands.csv").write_text(",".join(COMMAND_COLUMNS) + "\n" + _format_rows("%.6f,%.9g,%.9g", cmd))

    tp = out / "truth.csv"
    if trial.truth is not None:
        keys = list(trial.truth)
        tdata = np.column_stack([np.asarray(trial.truth[k], dtype=float) for k in keys])
        tfmt = ",".join(["%.6f" if k == "time_s" else "%.10g" for k in keys])
        tp.write_text(",".join(keys) + "\n" + _format_rows(tfmt, tdata))
    elif tp.exists():
        tp.unlink()
    return out
