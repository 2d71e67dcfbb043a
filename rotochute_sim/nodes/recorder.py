"""`rotochute record`: record ROS 2 topics to a rosbag2 (mcap or sqlite3) with rosbags.

    rotochute record -o DIR [--storage mcap|sqlite3] [--duration S] [--best-effort] [-a] [TOPIC ...]
    rotochute record --recover DIR

Without TOPIC arguments it records every topic of the rotochute interface
(:data:`msg_bridges.topics.DEFAULT_RECORD_TOPICS`: the vehicle's topics under the node's
namespace, ``/rotochute`` by default, with /clock, /cmd_vel, /joy and /diagnostics); ``-a``
/ ``--all`` records every topic on the graph as it appears (as ``ros2 bag record -a``).
Another topic is given as ``NAME:pkg/msg/Type``. /cmd_vel is recorded with the type its
publishers use (Twist or TwistStamped). Messages are taken as serialized CDR
(``raw=True``) and written unchanged with ``rosbags.rosbag2.Writer`` (bag format version
9, as Jazzy's rosbag2 writes; mcap by default, as rosbag2 since Iron; Jazzy typestore
for the message definitions). The log time of a message is the wall-clock time (ns) at
which the recorder received it, as ``ros2 bag record`` does; the simulation time is in
the recorded /clock (and in header stamps).

QoS: reliable, volatile, depth 1000 (``--best-effort`` to also match best-effort
publishers); latched topics (trial_info) transient-local. The QoS profiles the
publishers offer are written into the bag's metadata (``offered_qos_profiles``), as
rosbag2 does; a topic's connection is made at its first message.

/tf: every bag holds ``/tf`` (tf2_msgs/msg/TFMessage, world -> base_link), so Foxglove
and PlotJuggler show the frame tree: the live /tf where one is published, else computed
from the recorded pose (the true pose, else the estimate) at each pose message.

Writing as it goes: every ``FLUSH_PERIOD`` (0.5 s) the open mcap chunk is written and
flushed (sqlite3: the transaction committed), so a recorder killed with SIGKILL leaves a
bag without metadata.yaml from which all but the last second is recovered with
``rotochute record --recover DIR`` (:func:`rotochute_sim.trials.bags.recover_bag`).

The first message of each topic is announced on stderr ("first message on TOPIC").
SIGINT or SIGTERM (or ``--duration``) stops it: queued messages are drained and the bag
is closed, holding every message received up to the signal. DDS stays on this
machine: ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (:mod:`rotochute_sim.nodes.ros_env`).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from msg_bridges import topics as T
from msg_bridges.topics import DEFAULT_RECORD_TOPICS, GRAPH_TYPED_TOPICS, LATCHED_TOPICS, TOPIC_TYPES, msg_class
from rotochute_sim.errors import UserError

__all__ = ["RecordError", "parse_topics", "BagRecorder", "configure_parser", "run", "main"]

STORAGES = ("mcap", "sqlite3")
BAG_VERSION = 9  # rosbag2 metadata version written by Jazzy
QOS_DEPTH = 1000
FLUSH_PERIOD = 0.5  # wall s between chunk flushes / commits (a SIGKILL loses at most ~this much)
DISCOVERY_PERIOD = 0.5  # wall s between looks at the graph (-a, /cmd_vel's type)


class RecordError(UserError):
    """A recording request that cannot be carried out (bad topic, existing output, ...)."""


def parse_topics(specs: list[str]) -> dict[str, str | None]:
    """Topic name -> ``pkg/msg/Type`` (None: from the graph) for TOPIC or TOPIC:TYPE arguments.

    Without arguments: the default topics, named relative to the recorder's namespace
    ('pose' for /rotochute/pose) and global ones as they are.
    """
    if not specs:
        return {T.relative(t): (None if t in GRAPH_TYPED_TOPICS else TOPIC_TYPES[t]) for t in DEFAULT_RECORD_TOPICS}
    out: dict[str, str | None] = {}
    for spec in specs:
        name, _, typ = spec.partition(":")
        name = name if name.startswith("/") else "/" + name
        if typ:
            try:
                msg_class(typ)
            except ValueError as exc:
                raise RecordError(f"topic argument '{spec}': {exc}") from None
        elif name in GRAPH_TYPED_TOPICS:
            typ = None
        elif name in TOPIC_TYPES:
            typ = TOPIC_TYPES[name]
        else:
            raise RecordError(
                f"topic argument '{spec}': unknown topic; give its type as NAME:pkg/msg/Type "
                f"(known topics: {', '.join(TOPIC_TYPES)})"
            )
        out[name] = typ
    return out


def _bag_qos(profile: Any) -> Any:
    """rosbags Qos of an rclpy QoSProfile (what a publisher offers)."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    def dur(d: Any) -> QosTime:
        sec, nsec = divmod(int(d.nanoseconds), 1_000_000_000)
        return QosTime(sec, nsec) if sec < 2**31 - 1 else QosTime(2**31 - 1, 2**32 - 1)  # infinite, as rosbag2

    def enum(cls: Any, policy: Any) -> Any:
        return cls.__members__.get(policy.name, cls.UNKNOWN)

    return Qos(
        enum(QosHistory, profile.history),
        int(profile.depth),
        enum(QosReliability, profile.reliability),
        enum(QosDurability, profile.durability),
        dur(profile.deadline),
        dur(profile.lifespan),
        enum(QosLiveliness, profile.liveliness),
        dur(profile.liveliness_lease_duration),
        bool(profile.avoid_ros_namespace_conventions),
    )


class BagRecorder:
    """A node on ``context`` subscribing raw to ``topics`` and writing each message to a new rosbag2 at ``out``."""

    def __init__(
        self,
        context: Any,
        out: str | Path,
        topics: dict[str, str | None],
        storage: str = "mcap",
        best_effort: bool = False,
        node_name: str = "rotochute_recorder",
        verbose: bool = True,
        all_topics: bool = False,
        namespace: str | None = None,
    ) -> None:
        """Open the bag (``out`` must not exist) and subscribe to ``topics`` (and, with ``all_topics``, every topic)."""
        from rclpy.clock import Clock, ClockType
        from rclpy.node import Node
        from rclpy.qos import ReliabilityPolicy
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        from rotochute_sim.nodes.ros_env import NAMESPACE

        if storage not in STORAGES:
            raise RecordError(f"--storage must be one of {', '.join(STORAGES)}, got {storage!r}")
        out = Path(out)
        if out.exists():
            raise RecordError(f"{out}: already exists; the bag must go to a new directory")
        if not out.parent.is_dir():
            raise RecordError(f"{out.parent}: parent directory of the bag does not exist")
        self.out = out
        self.storage = storage
        self.verbose = verbose
        self.all_topics = all_topics
        self.node = Node(node_name, context=context, namespace=NAMESPACE if namespace is None else namespace)
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        self.writer = Writer(out, version=BAG_VERSION, storage_plugin=plugin)
        self.writer.open()
        self._closed = False
        self._rel = ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE
        self._subs: dict[str, Any] = {}  # resolved topic -> subscription
        self._types: dict[str, str] = {}  # resolved topic -> message type
        self._conns: dict[str, Any] = {}  # resolved topic -> bag connection (made at the first message)
        self.counts: dict[str, int] = {}
        self._pending: dict[str, str | None] = {}  # resolved topic -> type (None: from the graph), not subscribed yet
        for name, typ in topics.items():
            resolved = self.node.resolve_topic_name(name)
            if typ is None:
                self._pending[resolved] = None
            else:
                self._subscribe(resolved, typ)
        self.pose_topic = self._pose_topic()
        self.tf_live = False
        if T.TF not in self._subs:
            try:
                msg_class(T.TOPIC_TYPES[T.TF])
                self._subscribe(T.TF, T.TOPIC_TYPES[T.TF])  # live /tf where tf2_msgs is installed
            except ValueError:
                pass
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.node.create_timer(FLUSH_PERIOD, self.flush, clock=steady)
        if self._pending or all_topics:
            self.node.create_timer(DISCOVERY_PERIOD, self.discover, clock=steady)
            self.discover()

    def _pose_topic(self) -> str | None:
        """The recorded pose /tf is computed from: the true pose, else the estimate."""
        for t in (T.POSE, T.EST_POSE):
            resolved = self.node.resolve_topic_name(T.relative(t))
            if resolved in self._subs:
                return resolved
        return None

    def _subscribe(self, topic: str, typ: str) -> None:
        from rclpy.qos import DurabilityPolicy, QoSProfile

        latched = any(topic.endswith(T.relative(x)) for x in LATCHED_TOPICS)
        qos = QoSProfile(
            depth=QOS_DEPTH,
            reliability=self._rel,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )
        self._types[topic] = typ
        self.counts.setdefault(topic, 0)
        self._subs[topic] = self.node.create_subscription(msg_class(typ), topic, self._make_cb(topic), qos, raw=True)

    def discover(self) -> None:
        """Subscribe to topics that appeared on the graph: -a, and those typed by their publishers (/cmd_vel)."""
        graph = dict(self.node.get_topic_names_and_types())
        for topic, types in graph.items():
            if topic in self._subs or not types:
                continue
            if topic in self._pending or self.all_topics:
                typ = types[0]
                want = self._pending.get(topic)
                if want is not None and want not in types:
                    continue
                if typ not in self.typestore.types:
                    if self.verbose:
                        print(
                            f"rotochute record: {topic} ({typ}) left out: type unknown to the typestore",
                            file=sys.stderr,
                        )
                    self._subs[topic] = None
                    continue
                try:
                    self._subscribe(topic, typ)
                except ValueError as exc:  # message package not installed here
                    if self.verbose:
                        print(f"rotochute record: {topic} left out: {exc}", file=sys.stderr)
                    self._subs[topic] = None
                    continue
                self._pending.pop(topic, None)
                if self.pose_topic is None:
                    self.pose_topic = self._pose_topic()

    def _connection(self, topic: str) -> Any:
        conn = self._conns.get(topic)
        if conn is None:
            qos = [_bag_qos(i.qos_profile) for i in self.node.get_publishers_info_by_topic(topic)]
            conn = self._conns[topic] = self.writer.add_connection(
                topic, self._types[topic], typestore=self.typestore, offered_qos_profiles=qos
            )
        return conn

    def _make_cb(self, topic: str):
        def cb(data: bytes) -> None:
            if self._closed:
                return
            t_ns = time.time_ns()
            self.writer.write(self._connection(topic), t_ns, data)
            self.counts[topic] += 1
            if self.counts[topic] == 1 and self.verbose:
                print(f"rotochute record: first message on {topic}", file=sys.stderr, flush=True)
            if topic == T.TF:
                self.tf_live = True
            elif topic == self.pose_topic and not self.tf_live:
                self._write_tf_from_pose(t_ns, data)

        return cb

    def _write_tf_from_pose(self, t_ns: int, data: bytes) -> None:
        """/tf (world -> base_link) computed from a recorded PoseStamped (rosbags typestore, no tf2_msgs needed)."""
        ts = self.typestore
        pose = ts.deserialize_cdr(data, "geometry_msgs/msg/PoseStamped")
        Tr = ts.types["geometry_msgs/msg/Transform"]
        V3 = ts.types["geometry_msgs/msg/Vector3"]
        TrS = ts.types["geometry_msgs/msg/TransformStamped"]
        TFMessage = ts.types["tf2_msgs/msg/TFMessage"]
        p = pose.pose.position
        tf = TFMessage(
            transforms=[
                TrS(
                    header=pose.header,
                    child_frame_id="base_link",
                    transform=Tr(translation=V3(x=p.x, y=p.y, z=p.z), rotation=pose.pose.orientation),
                )
            ]
        )
        if T.TF not in self._conns:
            self._types.setdefault(T.TF, T.TOPIC_TYPES[T.TF])
            self.counts.setdefault(T.TF, 0)
            self._conns[T.TF] = self.writer.add_connection(T.TF, T.TOPIC_TYPES[T.TF], typestore=ts)
        self.writer.write(self._conns[T.TF], t_ns, bytes(ts.serialize_cdr(tf, "tf2_msgs/msg/TFMessage")))
        self.counts[T.TF] += 1

    def flush(self) -> None:
        """Put what was received on disk: close the open mcap chunk and flush the file / commit sqlite3.

        rosbags' Writer has no flush of its own (it writes a chunk per MiB and commits at
        close), so its storage object is driven directly (rosbags pinned in constraints.txt).
        """
        st = getattr(self.writer, "storage", None)
        if self._closed or st is None:
            return
        if hasattr(st, "close_chunk"):  # mcap
            if st.chunk.msgs:
                st.close_chunk()
            st.bio.flush()
        elif hasattr(st, "conn"):  # sqlite3
            st.conn.commit()

    @property
    def total(self) -> int:
        """Messages written so far."""
        return sum(self.counts.values())

    def close(self) -> None:
        """Close the bag (metadata written; subscribed topics without messages listed with count 0); idempotent."""
        if self._closed:
            return
        self._closed = True
        for topic, sub in self._subs.items():
            if sub is not None and topic not in self._conns and topic != T.TF:
                self._connection(topic)
        self.writer.close()
        self.node.destroy_node()


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Options of `rotochute record`."""
    parser.add_argument("-o", "--output", metavar="DIR", help="new bag directory to create")
    parser.add_argument(
        "--storage", choices=STORAGES, default="mcap", help="rosbag2 storage plugin (default mcap, as rosbag2)"
    )
    parser.add_argument("-a", "--all", action="store_true", help="record every topic on the graph as it appears")
    parser.add_argument(
        "--recover",
        metavar="DIR",
        help="recover a bag left without metadata.yaml (recorder killed): rewrite what is readable, then exit",
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="stop after S seconds of wall time (default: until SIGINT/SIGTERM)",
    )
    parser.add_argument("--best-effort", action="store_true", help="subscribe best-effort (matches any publisher)")
    parser.add_argument(
        "topics",
        nargs="*",
        metavar="TOPIC",
        help="topics to record (NAME or NAME:pkg/msg/Type); default the rotochute topics, /clock, /cmd_vel, /joy",
    )


def run(args: argparse.Namespace) -> int:
    """Record until SIGINT/SIGTERM or --duration (0 when the bag was closed cleanly); or --recover a bag."""
    if args.recover:
        from rotochute_sim.trials.bags import recover_bag

        counts = recover_bag(args.recover)
        summary = ", ".join(f"{t}: {n}" for t, n in counts.items()) or "no messages"
        print(f"rotochute record: recovered {args.recover} ({summary})", file=sys.stderr, flush=True)
        return 0
    if not args.output:
        raise RecordError("-o/--output DIR is required (or --recover DIR)")
    if args.duration is not None and not args.duration > 0:
        raise RecordError(f"--duration must be > 0 s, got {args.duration}")
    topics = parse_topics(list(args.topics))
    from rclpy.executors import SingleThreadedExecutor

    from rotochute_sim.nodes.ros_env import ros_session

    with ros_session(getattr(args, "ros_argv", None)) as (ctx, stop):
        rec = BagRecorder(
            ctx, args.output, topics, storage=args.storage, best_effort=args.best_effort, all_topics=args.all
        )
        try:
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(rec.node)
            print(
                f"rotochute record: recording {'all topics' if args.all else f'{len(topics)} topic(s)'} to "
                f"{args.output} ({args.storage}); Ctrl-C to stop",
                file=sys.stderr,
                flush=True,
            )
            t_end = None if args.duration is None else time.monotonic() + args.duration
            while not stop and (t_end is None or time.monotonic() < t_end):
                ex.spin_once(timeout_sec=0.05)
            # drain what already arrived: spin until nothing new for a few rounds (bounded)
            deadline, quiet, last = time.monotonic() + 2.0, 0, rec.total
            while quiet < 5 and time.monotonic() < deadline:
                ex.spin_once(timeout_sec=0.01)
                quiet = quiet + 1 if rec.total == last else 0
                last = rec.total
            ex.remove_node(rec.node)
        finally:
            rec.close()
    summary = ", ".join(f"{t}: {n}" for t, n in rec.counts.items() if n) or "no messages"
    print(f"rotochute record: closed {args.output} ({summary})", file=sys.stderr, flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Console entry point: ``python -m rotochute_sim.nodes.recorder -o DIR [TOPIC ...]``."""
    from rotochute_sim.nodes.ros_env import console_main

    return console_main("rotochute record", __doc__, configure_parser, run, argv)


if __name__ == "__main__":
    sys.exit(main())
