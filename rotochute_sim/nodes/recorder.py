"""`rotochute record`: record ROS 2 topics to a rosbag2 (sqlite3 or mcap) with rosbags.

    rotochute record -o DIR [--storage sqlite3|mcap] [--duration S] [--best-effort] [TOPIC ...]

Without TOPIC arguments it records every /rotochute topic of CONVENTIONS.md section 4
(plus /rotochute/trial_info) and /clock, with their known types
(:data:`msg_bridges.topics.TOPIC_TYPES`). Another topic is given as
``NAME:pkg/msg/Type``. Messages are taken as serialized CDR (``raw=True``) and written
unchanged with ``rosbags.rosbag2.Writer`` (bag format version 9, as Jazzy's rosbag2
writes; Jazzy typestore for the message definitions). The bag's log time of a message
is the wall-clock time (ns) at which the recorder received it, as ``ros2 bag record``
does; the simulation time is in the recorded /clock (and in header stamps).

QoS: reliable, volatile, depth 1000 (the project's publishers are reliable; use
``--best-effort`` to also match best-effort publishers); latched topics
(/rotochute/trial_info) are subscribed transient-local.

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

from msg_bridges.topics import DEFAULT_RECORD_TOPICS, LATCHED_TOPICS, TOPIC_TYPES, msg_class
from rotochute_sim.errors import UserError

__all__ = ["RecordError", "parse_topics", "BagRecorder", "configure_parser", "run", "main"]

STORAGES = ("sqlite3", "mcap")
BAG_VERSION = 9  # rosbag2 metadata version written by Jazzy
QOS_DEPTH = 1000


class RecordError(UserError):
    """A recording request that cannot be carried out (bad topic, existing output, ...)."""


def parse_topics(specs: list[str]) -> dict[str, str]:
    """Topic name -> ``pkg/msg/Type`` for TOPIC or TOPIC:TYPE arguments (default: every /rotochute topic + /clock)."""
    if not specs:
        return {t: TOPIC_TYPES[t] for t in DEFAULT_RECORD_TOPICS}
    out: dict[str, str] = {}
    for spec in specs:
        name, _, typ = spec.partition(":")
        name = name if name.startswith("/") else "/" + name
        if typ:
            try:
                msg_class(typ)
            except ValueError as exc:
                raise RecordError(f"topic argument '{spec}': {exc}") from None
        elif name in TOPIC_TYPES:
            typ = TOPIC_TYPES[name]
        else:
            raise RecordError(
                f"topic argument '{spec}': unknown topic; give its type as NAME:pkg/msg/Type "
                f"(known topics: {', '.join(TOPIC_TYPES)})"
            )
        out[name] = typ
    return out


class BagRecorder:
    """A node on ``context`` subscribing raw to ``topics`` and writing each message to a new rosbag2 at ``out``."""

    def __init__(
        self,
        context: Any,
        out: str | Path,
        topics: dict[str, str],
        storage: str = "sqlite3",
        best_effort: bool = False,
        node_name: str = "rotochute_recorder",
        verbose: bool = True,
    ) -> None:
        """Open the bag (``out`` must not exist) and create one subscription per topic."""
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        if storage not in STORAGES:
            raise RecordError(f"--storage must be one of {', '.join(STORAGES)}, got {storage!r}")
        out = Path(out)
        if out.exists():
            raise RecordError(f"{out}: already exists; the bag must go to a new directory")
        if not out.parent.is_dir():
            raise RecordError(f"{out.parent}: parent directory of the bag does not exist")
        self.out = out
        self.verbose = verbose
        self.counts: dict[str, int] = {t: 0 for t in topics}
        self.node = Node(node_name, context=context)
        typestore = get_typestore(Stores.ROS2_JAZZY)
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        self.writer = Writer(out, version=BAG_VERSION, storage_plugin=plugin)
        self.writer.open()
        self._closed = False
        self._subs = []
        rel = ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE
        for topic, typ in topics.items():
            cls = msg_class(typ)
            conn = self.writer.add_connection(topic, typ, typestore=typestore)
            qos = QoSProfile(
                depth=QOS_DEPTH,
                reliability=rel,
                durability=(DurabilityPolicy.TRANSIENT_LOCAL if topic in LATCHED_TOPICS else DurabilityPolicy.VOLATILE),
            )
            self._subs.append(self.node.create_subscription(cls, topic, self._make_cb(topic, conn), qos, raw=True))

    def _make_cb(self, topic: str, conn: Any):
        def cb(data: bytes) -> None:
            if self._closed:
                return
            self.writer.write(conn, time.time_ns(), data)
            self.counts[topic] += 1
            if self.counts[topic] == 1 and self.verbose:
                print(f"rotochute record: first message on {topic}", file=sys.stderr, flush=True)

        return cb

    @property
    def total(self) -> int:
        """Messages written so far."""
        return sum(self.counts.values())

    def close(self) -> None:
        """Close the bag (metadata written) and destroy the node; idempotent."""
        if self._closed:
            return
        self._closed = True
        self.writer.close()
        self.node.destroy_node()


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Options of `rotochute record`."""
    parser.add_argument("-o", "--output", required=True, metavar="DIR", help="new bag directory to create")
    parser.add_argument(
        "--storage", choices=STORAGES, default="sqlite3", help="rosbag2 storage plugin (default sqlite3)"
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
        help="topics to record (NAME or NAME:pkg/msg/Type); default every /rotochute topic and /clock",
    )


def run(args: argparse.Namespace) -> int:
    """Record until SIGINT/SIGTERM or --duration; returns 0 when the bag was closed cleanly."""
    if args.duration is not None and not args.duration > 0:
        raise RecordError(f"--duration must be > 0 s, got {args.duration}")
    topics = parse_topics(list(args.topics))
    from rclpy.executors import SingleThreadedExecutor

    from rotochute_sim.nodes.ros_env import ros_session

    with ros_session() as (ctx, stop):
        rec = BagRecorder(ctx, args.output, topics, storage=args.storage, best_effort=args.best_effort)
        try:
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(rec.node)
            print(
                f"rotochute record: recording {len(topics)} topic(s) to {args.output} ({args.storage}); Ctrl-C to stop",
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
