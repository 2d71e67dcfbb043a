"""ROS process set-up shared by the rotochute nodes: local-only DDS, own context, signals.

* :func:`ensure_localhost` - DDS discovery stays on this machine
  (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, CONVENTIONS.md section 4); call it
  before rclpy starts. Another value in the environment is overridden, with a note.
* :func:`ros_session` - a context manager giving an initialised rclpy ``Context`` of its
  own and a :class:`StopFlag` set by SIGINT/SIGTERM (rclpy's own handlers are off, so a
  node can finish its work - close a bag, send motor-off - before leaving). Signal
  handlers are only installed in the main thread.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["ensure_localhost", "StopFlag", "ros_session", "console_main"]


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
    """A node's console entry point: parse its options, run it, a UserError as one line with exit code 2."""
    import argparse

    from rotochute_sim.errors import UserError

    parser = argparse.ArgumentParser(prog=prog, description=doc.splitlines()[0])
    configure_parser(parser)
    args = parser.parse_args(argv)
    try:
        return run(args)
    except UserError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
