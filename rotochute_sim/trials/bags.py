"""Read a rosbag2 recording (sqlite3 or mcap) of the rotochute topics into a :class:`Trial`.

Uses ``rosbags`` only (no rclpy); the message decoding is that of :mod:`msg_bridges`.

What goes where (CONVENTIONS.md sections 3 and 4):

* **markers** - /rotochute/markers (PointCloud2, world frame, m; NaN = occluded):
  ``time`` from the header stamps, markers ordered by their ``id`` (1-based position in
  the layout's marker order, g1..g6); an id missing from a cloud is occluded.
* **commands** - /rotochute/rotor_cmd (rad/s) and /rotochute/servo_cmd (rad), std_msgs
  Float64 with no stamp: the time of a command is the simulation time at which the
  recorder received it, i.e. the newest /clock value received at or before it (what a
  node on sim time sees; a command received before the first /clock gets the first
  /clock value, warned and counted in ``extra["bag_commands_before_clock"]``). The two channels are merged into piecewise-constant rows as in
  commands.csv (before the first rotor command: 0 rad/s; before the first servo
  command: psi_IM of ``internal_mass``). Non-finite commands are left out, with a
  warning, and counted in ``trial.extra["bag_rejected_commands"]``.
* **time base** - with /clock in the bag: simulation time, as recorded. Without it:
  wall time (log time in the bag, header stamps alike), shifted so that the first
  marker frame is at 0 (the shift is ``trial.extra["bag_time_offset_s"]``); a bag whose
  stamps are far from its log times but holds no /clock is refused (record /clock).
* **metadata** - /rotochute/trial_info (std_msgs/String, YAML with the keys of
  trial.yaml: name, description, frame_rate_hz, markers_cm, rotor_markers,
  internal_mass), if recorded; otherwise the default marker layout
  (params/vicon.yaml), the internal mass of Table 1 (params/vehicle.yaml
  internal_mass_d_ref, internal_mass_psi_ref), frame_rate_hz from the median spacing
  of the marker stamps, name = the bag's directory name.
* **truth** - if /rotochute/pose is recorded: columns time_s, x_m, y_m, z_m (mass
  centre, world), roll_deg, pitch_deg, yaw_deg (paper Euler angles) and
  rotor_speed_rpm (/rotochute/rotor_speed at the pose times, NaN before the first).
* ``frame`` = round((t - t_0) * frame_rate_hz).
* **namespace** - a bag of a vehicle started under another namespace (``__ns:=/r1``) is
  read from its topics (/r1/markers, /r1/pose, ...) when it holds one vehicle's markers.
* **unfinished bags** - a bag directory without metadata.yaml (its recorder was killed)
  is refused by name, with the command that recovers it: :func:`recover_bag`
  (``rotochute record --recover DIR``) rewrites every message still readable (the
  recorder flushes every 0.5 s) into a complete bag and keeps the damaged file as
  ``*.partial``.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from struct import error as struct_error
from typing import Any

import numpy as np
import yaml

from msg_bridges import topics as T
from msg_bridges.conversions import MessageError, pose_from_msg, seconds_from_stamp
from msg_bridges.pointcloud import markers_by_id, markers_from_msg
from rotochute_sim.errors import TrialError
from rotochute_sim.sensing.markers import MarkerLayout
from rotochute_sim.trials.format import InternalMass, Trial

__all__ = [
    "read_bag_messages",
    "load_bag_trial",
    "trial_info_yaml",
    "unfinished_bag_files",
    "unfinished_bag_error",
    "recover_bag",
]

_WALL_MISMATCH_S = 60.0  # s, |header stamp - log time| beyond which a bag without /clock is refused


def trial_info_yaml(
    name: str, description: str, frame_rate_hz: float, layout: MarkerLayout, internal_mass: InternalMass
) -> str:
    """YAML text for /rotochute/trial_info: trial.yaml keys (frame rate Hz, layout cm, internal mass cm and deg)."""
    meta = {
        "name": name,
        "description": description,
        "frame_rate_hz": float(frame_rate_hz),
        **layout.to_trial_dict(),
        "internal_mass": {
            "d_im_cm": float(internal_mass.d_im) * 100.0,
            "psi_im_deg": math.degrees(float(internal_mass.psi_im)),
        },
    }
    return yaml.safe_dump(meta, sort_keys=False, default_flow_style=None)


def unfinished_bag_files(path: str | Path) -> list[Path]:
    """Storage files (.mcap, .db3) of a bag directory that has no metadata.yaml (recorder killed); [] otherwise."""
    p = Path(path)
    if not p.is_dir() or (p / "metadata.yaml").is_file():
        return []
    return sorted(p.glob("*.mcap")) + sorted(p.glob("*.db3"))


def unfinished_bag_error(path: str | Path) -> TrialError | None:
    """The error naming an unfinished bag (no metadata.yaml) and the command that recovers it, or None."""
    files = unfinished_bag_files(path)
    if not files:
        return None
    return TrialError(
        f"{path}: a rosbag2 bag without metadata.yaml (its recorder did not close it: killed?), holding "
        f"{', '.join(f.name for f in files)}; recover it with: rotochute record --recover {path}"
    )


def read_bag_messages(path: str | Path, topics: list[str] | None = None) -> dict[str, list[tuple[int, Any]]]:
    """Deserialized messages by topic, each as (log time ns, message), from a rosbag2 directory or .mcap file."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    p = Path(path)
    if not p.exists():
        raise TrialError(f"{p}: no such bag")
    err = unfinished_bag_error(p)
    if err is not None:
        raise err
    out: dict[str, list[tuple[int, Any]]] = {}
    try:
        with AnyReader([p], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            conns = [c for c in reader.connections if topics is None or c.topic in topics]
            for conn, t_ns, raw in reader.messages(connections=conns):
                out.setdefault(conn.topic, []).append((int(t_ns), reader.deserialize(raw, conn.msgtype)))
    except TrialError:
        raise
    except Exception as exc:  # rosbags raises several reader error types
        raise TrialError(f"{p}: cannot read the bag ({type(exc).__name__}: {exc})") from None
    return out


def _in_namespace(topic: str, ns: str, back: bool = False) -> str:
    """A default /rotochute/... name moved to namespace ``ns`` (``back``: the reverse); global names unchanged."""
    src, dst = (ns, f"/{T.NAMESPACE}") if back else (f"/{T.NAMESPACE}", ns)
    return dst + topic[len(src) :] if topic.startswith(src + "/") else topic


def _vehicle_namespace(p: Path) -> str:
    """The namespace of the vehicle recorded in a bag: /rotochute, or the one prefix holding a markers cloud."""
    from rosbags.highlevel import AnyReader

    err = unfinished_bag_error(p)
    if err is not None:
        raise err
    try:
        with AnyReader([p]) as reader:
            found = {
                c.topic[: -len("/markers")]
                for c in reader.connections
                if c.topic.endswith("/markers") and c.msgtype == T.TOPIC_TYPES[T.MARKERS]
            }
    except Exception:  # unreadable: read_bag_messages reports it
        return f"/{T.NAMESPACE}"
    if f"/{T.NAMESPACE}" in found or len(found) != 1:
        return f"/{T.NAMESPACE}"
    return found.pop()


def recover_bag(path: str | Path) -> dict[str, int]:
    """Rewrite the readable messages of a bag without metadata.yaml into a complete bag in place; messages per topic.

    mcap: records are read in order with the ``mcap`` stream reader up to the first
    damaged one (the chunk being written when the recorder died); sqlite3: the
    committed rows (sqlite rolls an open journal back). The damaged file is kept
    beside the new one as ``NAME.partial``.
    """
    import shutil

    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.metadata import parse_qos
    from rosbags.typesys import Stores, get_typestore

    p = Path(path)
    if not p.is_dir():
        raise TrialError(f"{p}: not a bag directory")
    if (p / "metadata.yaml").is_file():
        raise TrialError(f"{p}: has metadata.yaml already; nothing to recover")
    files = unfinished_bag_files(p)
    if not files:
        raise TrialError(f"{p}: no .mcap or .db3 file to recover")
    f = files[0]
    topics: dict[int, tuple[str, str, str]] = {}  # id -> (topic, type, offered QoS text)
    rows: list[tuple[int, int, bytes]] = []  # (id, log time ns, CDR)
    if f.suffix == ".mcap":
        from mcap.exceptions import McapError
        from mcap.records import Channel, Message, Schema
        from mcap.stream_reader import StreamReader

        schemas: dict[int, str] = {}
        with f.open("rb") as fh:
            try:
                for rec in StreamReader(fh, skip_magic=False, emit_chunks=False).records:
                    if isinstance(rec, Schema):
                        schemas[rec.id] = rec.name
                    elif isinstance(rec, Channel):
                        qos = rec.metadata.get("offered_qos_profiles", "")
                        topics[rec.id] = (rec.topic, schemas.get(rec.schema_id, ""), qos)
                    elif isinstance(rec, Message) and rec.channel_id in topics:
                        rows.append((rec.channel_id, rec.log_time, bytes(rec.data)))
            except (McapError, EOFError, ValueError, OSError, struct_error):
                pass  # the damaged tail: everything before it is kept
        plugin = StoragePlugin.MCAP
    else:
        import sqlite3

        try:
            db = sqlite3.connect(f"file:{f}", uri=True)
            for tid, name, typ, qos in db.execute("SELECT id, name, type, offered_qos_profiles FROM topics"):
                topics[int(tid)] = (name, typ, qos or "")
            rows = [
                (int(a), int(b), bytes(c)) for a, b, c in db.execute("SELECT topic_id, timestamp, data FROM messages")
            ]
            db.close()
        except sqlite3.DatabaseError as exc:
            raise TrialError(f"{f}: cannot read the sqlite3 bag ({exc})") from None
        plugin = StoragePlugin.SQLITE3
    ts = get_typestore(Stores.ROS2_JAZZY)
    tmp_root = p.with_name(f".{p.name}.recovering")
    if tmp_root.exists():
        shutil.rmtree(tmp_root)
    tmp_root.mkdir()
    tmp = tmp_root / p.name  # the new storage file gets the bag's own name, as metadata.yaml lists it
    counts: dict[str, int] = {}
    with Writer(tmp, version=9, storage_plugin=plugin) as w:
        conns = {}
        for tid, (name, typ, qos) in topics.items():
            if typ not in ts.types:
                warnings.warn(
                    f"{f}: topic {name} of type {typ!r} left out (type unknown to the typestore)", stacklevel=2
                )
                continue
            try:
                offered = parse_qos(qos) if qos else []
            except Exception:  # noqa: BLE001 - a damaged QoS text is not worth the messages
                offered = []
            conns[tid] = w.add_connection(name, typ, typestore=ts, offered_qos_profiles=offered)
            counts[name] = 0
        for tid, t_ns, data in sorted(rows, key=lambda r: r[1]):
            if tid in conns:
                w.write(conns[tid], t_ns, data)
                counts[topics[tid][0]] += 1
    f.rename(f.with_name(f.name + ".partial"))
    for new in tmp.iterdir():
        new.rename(p / new.name)
    shutil.rmtree(tmp_root)
    return counts


def _meta(info: list[tuple[int, Any]], where: str) -> dict[str, Any]:
    if not info:
        return {}
    text = info[-1][1].data
    try:
        meta = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise TrialError(f"{where}: {T.TRIAL_INFO} is not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(meta, dict):
        raise TrialError(f"{where}: {T.TRIAL_INFO} must hold a YAML mapping with trial.yaml keys")
    return meta


def _default_internal_mass() -> InternalMass:
    from rotochute_sim.model.params import load_params

    P = load_params()
    return InternalMass(float(P.get("vehicle.internal_mass_d_ref")), float(P.get("vehicle.internal_mass_psi_ref")))


def load_bag_trial(path: str | Path) -> Trial:
    """A Trial (SI: s, m world, rad/s, rad) from a rosbag2 recording of /rotochute/markers and the commands."""
    p = Path(path)
    where = str(p)
    ns = _vehicle_namespace(p)
    wanted = [T.MARKERS, T.ROTOR_CMD, T.SERVO_CMD, T.CLOCK, T.TRIAL_INFO, T.POSE, T.ROTOR_SPEED]
    msgs = read_bag_messages(p, [_in_namespace(t, ns) for t in wanted])
    if ns != f"/{T.NAMESPACE}":  # read under the default names below
        msgs = {_in_namespace(t, ns, back=True): v for t, v in msgs.items()}
    extra: dict[str, Any] = {"bag_topics": {k: len(v) for k, v in msgs.items()}}
    meta = _meta(msgs.get(T.TRIAL_INFO, []), where)
    mwhere = f"{where} ({T.TRIAL_INFO})"
    if "markers_cm" in meta:
        layout = MarkerLayout.from_trial_dict(meta, mwhere)
    else:
        layout = MarkerLayout.default()
    names = tuple(layout.names)
    if "internal_mass" in meta:
        im = meta["internal_mass"]
        try:
            internal_mass = InternalMass(float(im["d_im_cm"]) * 1e-2, math.radians(float(im["psi_im_deg"])))
        except (TypeError, KeyError, ValueError):
            raise TrialError(
                f"{mwhere}: 'internal_mass' must be {{d_im_cm: ..., psi_im_deg: ...}}, got {im!r}"
            ) from None
    else:
        internal_mass = _default_internal_mass()

    # markers
    mk = msgs.get(T.MARKERS, [])
    if not mk:
        raise TrialError(f"{where}: no {T.MARKERS} messages; a bag trial needs the markers topic")
    stamps, logs, frames_xyz = [], [], []
    for k, (t_ns, msg) in enumerate(mk):
        try:
            t, xyz, ids = markers_from_msg(msg, f"{where}: {T.MARKERS} message {k}")
            frames_xyz.append(markers_by_id(xyz, ids, len(names), f"{where}: {T.MARKERS} message {k}"))
        except MessageError as exc:
            raise TrialError(str(exc)) from None
        stamps.append(t)
        logs.append(t_ns * 1e-9)
    time = np.asarray(stamps)
    markers = np.stack(frames_xyz)
    order = np.argsort(time, kind="stable")
    time, markers = time[order], markers[order]
    dup = np.flatnonzero(np.diff(time) <= 0) + 1
    if dup.size:
        warnings.warn(
            f"{where}: {dup.size} {T.MARKERS} message(s) repeat an earlier header stamp; keeping the first of each",
            stacklevel=2,
        )
        keep = np.ones(len(time), bool)
        keep[dup] = False
        time, markers = time[keep], markers[keep]
        extra["bag_duplicate_marker_stamps"] = int(dup.size)

    # time base
    clock = msgs.get(T.CLOCK, [])
    if clock:
        clk_log = np.array([t_ns for t_ns, _ in clock], dtype=np.int64)
        clk_val = np.array([seconds_from_stamp(m.clock) for _, m in clock])
        srt = np.argsort(clk_log, kind="stable")
        clk_log, clk_val = clk_log[srt], clk_val[srt]

        def to_time(t_ns: np.ndarray) -> np.ndarray:
            i = np.searchsorted(clk_log, t_ns, side="right") - 1
            return clk_val[np.clip(i, 0, None)]

        offset = 0.0
        extra["bag_time_base"] = "sim (/clock)"
    else:
        gap = float(np.median(np.abs(np.asarray(stamps) - np.asarray(logs))))
        if gap > _WALL_MISMATCH_S:
            raise TrialError(
                f"{where}: no {T.CLOCK} recorded and the marker stamps differ from the receive times "
                f"by {gap:.0f} s (simulation time?): record {T.CLOCK} too to align the commands"
            )
        offset = float(time[0])

        def to_time(t_ns: np.ndarray) -> np.ndarray:
            return np.asarray(t_ns, dtype=np.int64) * 1e-9 - offset

        time = time - offset
        extra["bag_time_base"] = "wall"
        extra["bag_time_offset_s"] = offset

    # commands
    rejected = 0

    def channel(topic: str) -> tuple[np.ndarray, np.ndarray]:
        nonlocal rejected
        rows = msgs.get(topic, [])
        t = to_time(np.array([t_ns for t_ns, _ in rows], dtype=np.int64)) if rows else np.zeros(0)
        v = np.array([float(m.data) for _, m in rows])
        ok = np.isfinite(v)
        if not ok.all():
            rejected += int((~ok).sum())
            warnings.warn(f"{where}: {int((~ok).sum())} non-finite {topic} command(s) left out", stacklevel=3)
        return t[ok], v[ok]

    rt, rv = channel(T.ROTOR_CMD)
    st, sv = channel(T.SERVO_CMD)
    if clock:
        early = sum(
            int(np.sum(np.array([t_ns for t_ns, _ in msgs.get(tp, [])], dtype=np.int64) < clk_log[0]))
            for tp in (T.ROTOR_CMD, T.SERVO_CMD)
        )
        if early:
            warnings.warn(
                f"{where}: {early} command(s) received before the first {T.CLOCK}; their simulation time "
                f"is unknown and taken as the first /clock value {clk_val[0]:.3f} s (only the last of "
                f"them per channel stays in force)",
                stacklevel=2,
            )
            extra["bag_commands_before_clock"] = early
    if rejected:
        extra["bag_rejected_commands"] = rejected
    cmd_time = np.unique(np.concatenate([rt, st]))

    def hold(t_src: np.ndarray, v_src: np.ndarray, t: np.ndarray, before: float) -> np.ndarray:
        i = np.searchsorted(t_src, t, side="right") - 1
        return np.where(i >= 0, v_src[np.clip(i, 0, None)] if len(v_src) else before, before)

    rotor_cmd = hold(rt, rv, cmd_time, 0.0)
    servo_cmd = hold(st, sv, cmd_time, internal_mass.psi_im)

    # truth (optional)
    truth = None
    poses = msgs.get(T.POSE, [])
    if poses:
        rows = []
        for k, (_, msg) in enumerate(poses):
            try:
                t, pos_paper, euler = pose_from_msg(msg, f"{where}: {T.POSE} message {k}")
            except MessageError as exc:
                raise TrialError(str(exc)) from None
            rows.append([t - offset, pos_paper[0], -pos_paper[1], -pos_paper[2], *np.degrees(euler)])
        arr = np.array(rows)
        arr = arr[np.argsort(arr[:, 0], kind="stable")]
        truth = {
            k: arr[:, i] for i, k in enumerate(("time_s", "x_m", "y_m", "z_m", "roll_deg", "pitch_deg", "yaw_deg"))
        }
        spd = msgs.get(T.ROTOR_SPEED, [])
        if spd:
            ts = to_time(np.array([t_ns for t_ns, _ in spd], dtype=np.int64))
            vs = np.array([float(m.data) for _, m in spd]) * 60.0 / (2.0 * math.pi)
            truth["rotor_speed_rpm"] = hold(ts, vs, truth["time_s"], math.nan)
        else:
            truth["rotor_speed_rpm"] = np.full(len(arr), math.nan)

    if "frame_rate_hz" in meta:
        try:
            rate = float(meta["frame_rate_hz"])
        except (TypeError, ValueError):
            rate = math.nan
        if not (math.isfinite(rate) and rate > 0):
            raise TrialError(f"{mwhere}: 'frame_rate_hz' must be a positive number, got {meta['frame_rate_hz']!r}")
    elif len(time) > 1:
        rate = float(1.0 / np.median(np.diff(time)))
    else:
        from rotochute_sim.sensing.markers import load_vicon_defaults

        rate = float(load_vicon_defaults()["frame_rate"])
    frame = np.rint((time - time[0]) * rate).astype(np.int64)
    for k, v in meta.items():
        if k not in (
            "name",
            "description",
            "frame_rate_hz",
            "markers_cm",
            "rotor_markers",
            "internal_mass",
            "format",
            "length_unit",
        ):
            extra.setdefault(k, v)
    return Trial(
        name=str(meta.get("name", p.stem if p.is_file() else p.name)),
        description=str(meta.get("description", f"rosbag2 recording {p.name}") or ""),
        frame_rate_hz=rate,
        layout=layout,
        internal_mass=internal_mass,
        frame=frame,
        time=time,
        markers=markers,
        marker_names=names,
        cmd_time=cmd_time,
        rotor_cmd=rotor_cmd,
        servo_cmd=servo_cmd,
        truth=truth,
        extra=extra,
        source=str(p),
        length_unit="mm",
    )
