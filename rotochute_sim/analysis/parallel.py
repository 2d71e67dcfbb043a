"""Independent model runs spread over the machine's cores (candidates, Jacobian columns, folds, trials).

``parallel_map(fn, items)`` is ``[fn(x) for x in items]`` run on a pool of ``workers`` processes,
results in order. This process only waits: the model's compiled kernels hold the GIL for a whole
run, so a thread handing out work beside a run here would stall the workers for that long.

The items must pickle (models do, with their effects: library effects by name, effects loaded
from a user's file by the file's text, see ``effects/loader.py``). ``fn`` may be a module-level
function (sent by name) or a closure/lambda (sent by value with cloudpickle, unpickled once per
worker). ``parallel_map(fn, items, shared=obj)`` calls ``fn(obj, x)``: the object every call
needs (trials, a model) is pickled once into a temporary file that each worker reads once,
instead of travelling with every item. One worker, or one item, runs in this process with no
pool at all; so does a call made inside a worker (no pools within pools).

The number of workers comes from ``workers=`` or the ``ROTOCHUTE_WORKERS`` environment variable,
else the machine's core count. Workers are started once and reused across calls (started anew when a
``ROTOCHUTE_*`` setting in this process's environment has changed since: a worker reads them as it started). They are forked
when that is safe — this process runs no other Python thread and has not imported rclpy (DDS
threads) — so a worker starts with this process's modules and compiled model in memory, in
milliseconds; otherwise (or with ``ROTOCHUTE_START_METHOD=spawn``) they are spawned: a fresh
interpreter, about 1 s of imports, and numba's on-disk cache (``cache=True`` on every kernel)
loads the compiled code instead of compiling it (about 0.3 s, not 10 s). A pool whose worker
died is discarded, so the next call starts a new one.
"""

from __future__ import annotations

import atexit
import hashlib
import multiprocessing as mp
import os
import pickle
import sys
import threading
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any, TypeVar

T = TypeVar("T")
R = TypeVar("R")

_POOL: ProcessPoolExecutor | None = None
_POOL_SIZE = 0
_POOL_SETTINGS: tuple[tuple[str, str], ...] = ()  # the ROTOCHUTE_* environment the pool's workers started with
_IN_WORKER = "ROTOCHUTE_PARALLEL_WORKER"  # set in the workers' environment
_NOTHING: Any = object()  # parallel_map without a shared object


def default_workers() -> int:
    """Worker processes to use: ROTOCHUTE_WORKERS if set (>= 1), else the core count; 1 inside a worker."""
    if os.environ.get(_IN_WORKER):
        return 1
    env = os.environ.get("ROTOCHUTE_WORKERS", "").strip()
    if env:
        try:
            n = int(env)
        except ValueError:
            raise ValueError(f"ROTOCHUTE_WORKERS must be a whole number >= 1, got {env!r}") from None
        if n < 1:
            raise ValueError(f"ROTOCHUTE_WORKERS must be >= 1, got {n}")
        return n
    return max(1, os.cpu_count() or 1)


def _init_worker() -> None:
    os.environ[_IN_WORKER] = "1"
    # Ctrl-C (or a notebook kernel's interrupt) is the parent's to handle: it stops the pool; a worker that took it
    # too would print its own KeyboardInterrupt traceback for every job it held
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # the model's arrays are small (3x3 rotations, a few thousand samples): BLAS threads gain nothing there and
    # their spinning takes the other workers' cores (measured: a fit on 1 worker 31.2 s, 35.8 CPU s with
    # OpenBLAS's default threads; 29.1 s, 28.9 CPU s with one)
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)


def one_blas_thread(fn: Callable[..., R]) -> Callable[..., R]:
    """Run ``fn`` with BLAS/LAPACK on one thread (threadpoolctl; the setting restored after): an analysis then gives
    the same numbers whatever the caller's BLAS threads (the `rotochute` command sets one, a notebook has the
    library's default). A trust-region fit follows the rounding of its linear algebra: with OpenBLAS on two threads
    calibrate's search ended at 50.8 mm, on one at 49.8 mm (2026-12-24), and a search built on it named other terms."""
    import functools

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> R:
        from threadpoolctl import threadpool_limits

        with threadpool_limits(1):
            return fn(*args, **kwargs)

    return wrapper


def _python_threads() -> int:
    """Threads of this interpreter, those started with ``_thread`` directly (execnet, pytest-xdist) included."""
    import _thread

    counted = getattr(_thread, "_count", None)  # CPython: threads alive started by _thread, the main one not
    return max(threading.active_count(), counted() + 1 if counted else 1)


def start_method() -> str:
    """How workers start: ROTOCHUTE_START_METHOD if set, else "fork" when this process has one Python
    thread and no rclpy, else "spawn"."""
    forced = os.environ.get("ROTOCHUTE_START_METHOD", "").strip()
    if forced:
        if forced not in mp.get_all_start_methods():
            raise ValueError(f"ROTOCHUTE_START_METHOD must be one of {mp.get_all_start_methods()}, got {forced!r}")
        return forced
    safe = _python_threads() == 1 and "rclpy" not in sys.modules
    return "fork" if safe and "fork" in mp.get_all_start_methods() else "spawn"


def _settings() -> tuple[tuple[str, str], ...]:
    """The project's settings in the environment (ROTOCHUTE_*): a worker reads them as they were when it started."""
    return tuple(sorted((k, v) for k, v in os.environ.items() if k.startswith("ROTOCHUTE_")))


def _pool(n: int) -> ProcessPoolExecutor:
    global _POOL, _POOL_SIZE, _POOL_SETTINGS
    settings = _settings()
    if _POOL is None or _POOL_SIZE != n or _POOL_SETTINGS != settings:  # a changed setting: workers that see it
        shutdown()
        ctx = mp.get_context(start_method())
        _POOL = ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=_init_worker)
        _POOL_SIZE, _POOL_SETTINGS = n, settings
    return _POOL


def shutdown() -> None:
    """Stop the worker pool (it is started again by the next parallel_map)."""
    global _POOL, _POOL_SIZE, _POOL_SETTINGS
    if _POOL is not None:
        _POOL.shutdown(wait=True, cancel_futures=True)
    _POOL, _POOL_SIZE, _POOL_SETTINGS = None, 0, ()


atexit.register(shutdown)

#: in a worker: digest of a function sent by value -> the function (the last few only)
_BY_VALUE: dict[str, Callable[[Any], Any]] = {}


def _call_by_value(payload: tuple[str, bytes], item: Any) -> Any:
    """Run a function sent as cloudpickle bytes on one item (unpickled once per worker)."""
    digest, blob = payload
    fn = _BY_VALUE.get(digest)
    if fn is None:
        import cloudpickle

        if len(_BY_VALUE) > 8:
            _BY_VALUE.clear()
        fn = _BY_VALUE[digest] = cloudpickle.loads(blob)
    return fn(item)


def _by_reference(fn: Callable[..., Any]) -> bool:
    """Whether the standard pickle sends ``fn`` by name (a module-level function, importable)."""
    try:
        pickle.dumps(fn)
        return True
    except (pickle.PicklingError, AttributeError, TypeError):
        return False


#: in a worker: token of a shared object -> the object (the last few only)
_SHARED: dict[str, Any] = {}


def _call_shared(fn: Callable[[Any, Any], Any], where: tuple[str, str], item: Any) -> Any:
    """fn(shared, item), the shared object read from its file once per worker and map."""
    path, token = where
    obj = _SHARED.get(token, _SHARED)
    if obj is _SHARED:
        if len(_SHARED) > 4:
            _SHARED.clear()
        with open(path, "rb") as f:
            obj = _SHARED[token] = pickle.load(f)
    return fn(obj, item)


#: in this process: digest of a shared object's pickle -> its file (the last few; removed at exit)
_SHARED_FILES: dict[str, str] = {}


def _shared_file(obj: Any) -> tuple[str, str]:
    """(file, token) of a shared object for the workers: the same content sent again (a fit's every step) reuses
    its file and token, so each worker reads it once per content, not once per call."""
    import tempfile

    blob = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    token = hashlib.sha256(blob).hexdigest()
    path = _SHARED_FILES.get(token)
    if path is None or not os.path.exists(path):
        while len(_SHARED_FILES) >= 4:
            _remove(_SHARED_FILES.pop(next(iter(_SHARED_FILES))))
        fd, path = tempfile.mkstemp(prefix="rotochute-shared-", suffix=".pickle")
        with os.fdopen(fd, "wb") as f:
            f.write(blob)
        _SHARED_FILES[token] = path
    return path, token


def _remove(path: str) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


@atexit.register
def _remove_shared_files() -> None:
    while _SHARED_FILES:
        _remove(_SHARED_FILES.popitem()[1])


def travels(obj: Any, parts: Iterable[Any] = ()) -> bool:
    """Whether ``obj`` can go to worker processes: it pickles, and (workers not forked) none of ``parts`` (e.g. a
    model's effects) is of a class defined in ``__main__`` (a notebook, a script), which a spawned worker cannot import."""
    try:
        pickle.dumps(obj)
    except (pickle.PicklingError, AttributeError, TypeError):  # e.g. an effect holding a lambda
        return False
    return start_method() == "fork" or all(type(p).__module__ != "__main__" for p in parts)


def parallel_map(
    fn: Callable[..., R],
    items: Iterable[T],
    *,
    workers: int | None = None,
    shared: Any = _NOTHING,
    cost: Callable[[T], float] | None = None,
) -> list[R]:
    """``[fn(x) for x in items]`` over ``workers`` processes (default: default_workers()), results in order.

    With ``shared``: ``[fn(shared, x) for x in items]``, the shared object (trials, a model: what
    every call needs) pickled once into a file each worker reads once, not sent with every item.
    With ``cost`` (an item's expected run time, any unit): the costliest items are handed out first, so
    that no long one is left running alone at the end (longest-processing-time-first); results still in order.
    """
    seq: Sequence[Any] = list(items)
    n = min(default_workers() if workers is None else int(workers), len(seq))
    if cost is not None and n > 1:
        order = sorted(range(len(seq)), key=lambda i: -cost(seq[i]))
        done = parallel_map(fn, [seq[i] for i in order], workers=n, shared=shared)
        out: list[Any] = [None] * len(seq)
        for i, r in zip(order, done):
            out[i] = r
        return out
    if shared is not _NOTHING:
        if n <= 1:
            return [fn(shared, x) for x in seq]
        import functools

        return _map(n, functools.partial(_call_shared, fn, _shared_file(shared)), seq)
    if n <= 1:
        return [fn(x) for x in seq]
    return _map(n, fn, seq)


def _map(n: int, fn: Callable[[Any], Any], seq: Sequence[Any]) -> list[Any]:
    """list(map(fn, seq)) on the pool of n workers (fn sent by name, or by value with cloudpickle)."""
    remote: Callable[[Any], Any] = fn
    if not _by_reference(fn):
        import functools

        import cloudpickle

        blob = cloudpickle.dumps(fn)
        remote = functools.partial(_call_by_value, (hashlib.sha256(blob).hexdigest(), blob))
    try:
        return list(_pool(n).map(remote, seq))
    except BrokenProcessPool:
        shutdown()  # a worker died (killed, out of memory): the next call starts a new pool
        raise
