"""What several test modules share within one test run (imported by them; not a test module itself)."""

from __future__ import annotations

import os
from pathlib import Path

#: ROTOCHUTE_TEST_OPEN=1 (``make test-open``): run what the suite leaves out for its time (the open issues' searches)
RUN_OPEN = os.environ.get("ROTOCHUTE_TEST_OPEN", "") not in ("", "0")


def once_per_run(key: str, make):
    """make(), computed once per test run across pytest-xdist's workers: the first to ask computes and pickles it,
    another that asks meanwhile waits for it (a search takes both cores through its own pool, so waiting costs
    nothing a second copy would not). Kept in the run's own directory (conftest: made per run, removed at its end)."""
    shared = os.environ.get("ROTOCHUTE_TEST_SHARED_DIR")  # conftest.SHARED_DIR_ENV
    if not shared:
        return make()
    import fcntl
    import hashlib
    import pickle

    d = Path(shared)
    d.mkdir(parents=True, exist_ok=True)
    path = d / f"{hashlib.sha1(key.encode()).hexdigest()[:16]}.pickle"
    with open(path.with_suffix(".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        if path.exists():
            return pickle.loads(path.read_bytes())
        value = make()
        tmp = path.with_suffix(".tmp")
        tmp.write_bytes(pickle.dumps(value))
        tmp.replace(path)
        return value
