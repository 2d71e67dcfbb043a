"""Shared pytest set-up: DDS kept on this machine, one ROS domain per test process.

At import (before any test module can import rclpy) this sets
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a ``ROS_DOMAIN_ID`` in 1..101 that no
other test process on the machine holds: the id starts from the pid and the xdist
worker number and is reserved with an ``flock`` on ``/tmp/rotochute_ros_domain_<id>.lock``
for the life of the process (ids above ~120 break FastDDS port arithmetic).
Subprocesses started by a test inherit both variables, so they share the test's domain.

Fixtures (rclpy is imported only inside them):

* ``ros_context``  - an rclpy ``Context`` of its own, initialised and shut down per test.
* ``ros_executor`` - a ``SingleThreadedExecutor`` on that context, shut down after the test.
* ``spin_until``   - ``spin_until(executor, predicate, timeout_s=5.0) -> bool``: spins in
  short ``spin_once`` steps until ``predicate()`` is true or the timeout passes.

Marker: ``slow`` (deselect with ``-m "not slow"``).

Order: the modules with the most ``slow`` tests run first, each module's tests kept together and in
their order (module fixtures are set up once per worker). ``make test`` runs pytest-xdist with
``--dist worksteal``: each worker starts on a contiguous half of this order (the first holding the
minutes-long searches) and one that runs out takes half of the other's queue, so the two end together
on short tests instead of one idling while the other works through a queue of searches.
"""

from __future__ import annotations

import atexit
import fcntl
import os
import time
from collections import Counter
from collections.abc import Callable

import pytest

_DOMAIN_MIN, _DOMAIN_MAX = 1, 101
_domain_lock_file = None  # kept open (and locked) for the life of the process


def _reserve_domain_id() -> int:
    """Reserve a ROS domain id in 1..101 unused by other test processes on this machine."""
    global _domain_lock_file
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    try:
        wnum = int(worker.lstrip("gw") or 0)
    except ValueError:
        wnum = 0
    span = _DOMAIN_MAX - _DOMAIN_MIN + 1
    start = (os.getpid() * 7 + wnum * 13) % span
    for k in range(span):
        dom = _DOMAIN_MIN + (start + k) % span
        f = open(f"/tmp/rotochute_ros_domain_{dom}.lock", "a")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        _domain_lock_file = f
        atexit.register(f.close)
        return dom
    # Every id is held: fall back to the pid-derived one (a collision is then possible).
    return _DOMAIN_MIN + start


os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
os.environ["ROS_DOMAIN_ID"] = str(_reserve_domain_id())


#: where the two workers of one xdist run share results (shared_runs.once_per_run); set by the controller
SHARED_DIR_ENV = "ROTOCHUTE_TEST_SHARED_DIR"


def pytest_configure(config: pytest.Config) -> None:
    """Register the project's markers; under xdist (the controller), give the workers a directory of this run to
    share results in; what a killed run left there goes after a day."""
    config.addinivalue_line("markers", "slow: a test taking more than a few seconds")
    if hasattr(config, "workerinput") or not getattr(config.option, "numprocesses", None):
        return
    import shutil
    import tempfile
    import uuid
    from pathlib import Path

    here = Path(tempfile.gettempdir()) / "rotochute-test-discovery" / f"run-{uuid.uuid4().hex}"  # ~100 MB a search
    for old in here.parent.glob("run-*"):
        if time.time() - old.stat().st_mtime > 86400:
            shutil.rmtree(old, ignore_errors=True)
    os.environ[SHARED_DIR_ENV] = str(here)  # the workers, started after this, inherit it


def pytest_unconfigure(config: pytest.Config) -> None:
    """The results the workers shared this run go with it."""
    if not hasattr(config, "workerinput") and os.environ.get(SHARED_DIR_ENV):
        import shutil

        shutil.rmtree(os.environ.pop(SHARED_DIR_ENV), ignore_errors=True)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Modules with more slow tests first (a stable sort: each module's tests together, in their order)."""
    module = lambda it: it.nodeid.split("::")[0]  # noqa: E731
    slow = Counter(module(it) for it in items if it.get_closest_marker("slow") is not None)
    items.sort(key=lambda it: -slow[module(it)])


@pytest.fixture
def ros_context():
    """An initialised rclpy Context private to the test; shut down afterwards."""
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx)
    try:
        yield ctx
    finally:
        if ctx.ok():
            rclpy.shutdown(context=ctx)


@pytest.fixture
def ros_executor(ros_context):
    """A SingleThreadedExecutor on ``ros_context``; nodes added to it are destroyed by their owners."""
    from rclpy.executors import SingleThreadedExecutor

    ex = SingleThreadedExecutor(context=ros_context)
    try:
        yield ex
    finally:
        ex.shutdown(timeout_sec=1.0)


#: wall s a test waits for DDS discovery (a subscription matched): the wait returns as soon as they match, and a
#: suite sharing two cores with the discovery tests' worker pools took longer than 15 s to match one (fresh-clone
#: run 2026-12-21)
DISCOVERY_S = 60.0


def _spin_until(executor, predicate: Callable[[], bool], timeout_s: float = 5.0, step_s: float = 0.02) -> bool:
    """Spin ``executor`` in ``step_s`` slices until ``predicate()`` holds or ``timeout_s`` (wall s) passes."""
    deadline = time.monotonic() + timeout_s
    while True:
        if predicate():
            return True
        remaining = deadline - time.monotonic()
        if remaining <= 0.0:
            return bool(predicate())
        executor.spin_once(timeout_sec=min(step_s, remaining))


@pytest.fixture
def spin_until():
    """The bounded spin helper: ``spin_until(executor, predicate, timeout_s=5.0) -> bool``."""
    return _spin_until
