"""ROS process set-up shared by the rotochute nodes: local-only DDS, own context, signals.

* :func:`ensure_localhost` - DDS discovery stays on this machine
  (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, CONVENTIONS.md section 4); call it
  before rclpy starts. Another value in the environment is overridden, with a note.
* :func:`ros_session` - a context manager giving an initialised rclpy ``Context`` of its
  own and a :class:`StopFlag` set by SIGINT/SIGTERM (rclpy's own handlers are off, so a
  node can finish its work - close a bag, send motor-off - before leaving). Signal
  handlers are only installed in the main thread.
* :func:`split_ros_args` - a command line split into the node's own options and the
  argument list for ``rclpy.init`` (``--ros-args ... [--]``, as every launch system
  appends it), with rclpy's own :func:`rclpy.utilities.remove_ros_args`.
* :data:`NAMESPACE` - the default namespace of every rotochute node (``rotochute``): the
  nodes use relative topic names, so ``--ros-args -r __ns:=/r1`` moves one vehicle's topics.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["NAMESPACE", "ensure_localhost", "split_ros_args", "StopFlag", "ros_session", "console_main"]

NAMESPACE = "rotochute"  # default node namespace; relative topic names resolve under it


def ensure_localhost() -> None:
    """Set ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (and the FastDDS RMW if none is chosen) for this process."""
    cur = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE")
    if cur not in (None, "", "LOCALHOST"):
        print(
            f"rotochute: ROS_AUTOMATIC_DISCOVERY_RANGE={cur} overridden with LOCALHOST (DDS must stay on this machine)",
            file=sys.stderr,
        )
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")


def split_ros_args(argv: list[str], prog: str = "rotochute") -> tuple[list[str], list[str] | None]:
    """(the node's own arguments, ``[prog, *argv]`` for ``rclpy.init`` or None when there are no ROS arguments)."""
    argv = list(argv)
    if "--ros-args" not in argv:
        return argv, None
    from rclpy.utilities import remove_ros_args

    return list(remove_ros_args([prog, *argv])[1:]), [prog, *argv]


class StopFlag:
    """Set by SIGINT/SIGTERM (or :meth:`set`); ``signum`` is the signal that set it (None if not set)."""

    def __init__(self) -> None:
        """Not set."""
        self.signum: int | None = None
        self._event = threading.Event()

    def set(self, signum: int = 0) -> None:
        """Request a stop."""
        self.signum = signum
        self._event.set()

    def __bool__(self) -> bool:
        return self._event.is_set()


@contextmanager
def ros_session(args: list[str] | None = None, handle_signals: bool = True) -> Iterator[tuple[Any, StopFlag]]:
    """Yield (rclpy Context, StopFlag): LOCALHOST DDS, rclpy initialised with ``args``, shut down on exit."""
    ensure_localhost()
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    stop = StopFlag()
    old: dict[int, Any] = {}
    if handle_signals and threading.current_thread() is threading.main_thread():
        for s in (signal.SIGINT, signal.SIGTERM):
            old[s] = signal.signal(s, lambda signum, _f: stop.set(signum))
    ctx = Context()
    rclpy.init(args=args, context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    try:
        yield ctx, stop
    finally:
        if ctx.ok():
            rclpy.shutdown(context=ctx)
        for s, h in old.items():
            signal.signal(s, h)


def console_main(prog: str, doc: str, configure_parser: Any, run: Any, argv: list[str] | None = None) -> int:
    """A node's console entry point: its options and ``--ros-args`` (to ``args.ros_argv``), run, UserError -> exit 2."""
    import argparse

    from rotochute_sim.errors import UserError

    parser = argparse.ArgumentParser(
        prog=prog,
        description=doc.splitlines()[0],
        epilog="ROS arguments follow --ros-args (-r, -p, --params-file, ...).",
    )
    configure_parser(parser)
    own, ros_argv = split_ros_args(sys.argv[1:] if argv is None else argv, prog.split()[-1])
    args = parser.parse_args(own)
    args.ros_argv = ros_argv
    try:
        return run(args)
    except UserError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
