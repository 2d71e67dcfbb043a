"""Independent model runs spread over the machine's cores (candidates, Jacobian columns, folds, trials).

``parallel_map(fn, items)`` is ``[fn(x) for x in items]`` run on a pool of worker processes, in
order. ``fn`` and the items must pickle (a module-level function; models pickle with their
effects). One worker, or one item, runs in this process with no pool at all.

The number of workers comes from ``workers=`` or the ``ROTOCHUTE_WORKERS`` environment variable,
else the machine's core count. Workers are started once (``spawn``: no forked ROS or BLAS
threads) and reused across calls; numba's on-disk cache keeps their start-up short.
"""

from __future__ import annotations

import atexit
import multiprocessing as mp
import os
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any, TypeVar

T = TypeVar("T")
R = TypeVar("R")

_POOL: ProcessPoolExecutor | None = None
_POOL_SIZE = 0


def default_workers() -> int:
    """Worker processes to use: ROTOCHUTE_WORKERS if set (>= 1), else the core count."""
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


def _pool(n: int) -> ProcessPoolExecutor:
    global _POOL, _POOL_SIZE
    if _POOL is None or _POOL_SIZE != n:
        shutdown()
        _POOL = ProcessPoolExecutor(max_workers=n, mp_context=mp.get_context("spawn"))
        _POOL_SIZE = n
    return _POOL


def shutdown() -> None:
    """Stop the worker pool (it is started again by the next parallel_map)."""
    global _POOL, _POOL_SIZE
    if _POOL is not None:
        _POOL.shutdown(wait=True, cancel_futures=True)
    _POOL, _POOL_SIZE = None, 0


atexit.register(shutdown)


def parallel_map(fn: Callable[[T], R], items: Iterable[T], *, workers: int | None = None) -> list[R]:
    """``[fn(x) for x in items]`` over ``workers`` processes (default: default_workers()), results in order."""
    seq: Sequence[Any] = list(items)
    n = min(default_workers() if workers is None else int(workers), len(seq))
    if n <= 1:
        return [fn(x) for x in seq]
    return list(_pool(n).map(fn, seq))
