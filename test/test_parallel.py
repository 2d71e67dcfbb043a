"""parallel_map: same results as a loop, in order; models with a user's effect file and closures reach the workers."""

from __future__ import annotations

import os
import pickle

import numpy as np
import pytest

from rotochute_sim.analysis import parallel
from rotochute_sim.effects import load_effect
from rotochute_sim.model.simulator import Commands, Simulator
from rotochute_sim.model.vehicle import build_model

EFFECT = (
    "import numpy as np\nfrom rotochute_sim.effects import Effect\n"
    "class Push(Effect):\n    name = 'push'\n    params = {'fz': 0.0}\n"
    "    def loads(self, s):\n        return np.array([0.0, 0.0, -self.p['fz']]), np.zeros(3)\n"
)


def _fall(model) -> tuple[float, int]:
    """Altitude (m) after 0.3 s of a drop from 2 m, and the worker's pid."""
    from rotochute_sim.model.vehicle import InitialCondition

    tr = Simulator(model, init=InitialCondition(altitude=2.0)).run(Commands.constant(0.0), 0.3, record_dt=0.1)
    return float(tr.altitude[-1]), os.getpid()


def _pid(_x) -> int:
    return os.getpid()


def _slow_pid(_x) -> int:
    import time

    time.sleep(0.2)
    return os.getpid()


def _nested(_x) -> tuple[int, int]:
    """Workers inside a worker: parallel_map must run serially there (no pool within a pool)."""
    import time

    time.sleep(0.05)
    return os.getpid(), parallel.default_workers()


@pytest.fixture(scope="module", autouse=True)
def _stop_pool():
    yield
    parallel.shutdown()


def test_file_effect_pickles_by_its_text_and_survives_a_moved_file(tmp_path):
    p = tmp_path / "mine.py"
    p.write_text(EFFECT)
    e = load_effect(f"{p}:Push:fz=0.3")
    blob = pickle.dumps(e)
    p.unlink()  # the worker may not have the file: the pickle carries the text
    e2 = pickle.loads(blob)
    assert type(e2) is type(e), "one class per file text in a process"
    assert e2.p == {"fz": 0.3} and e2.name == "push"


def test_parallel_map_matches_a_loop_with_a_file_effect_in_two_workers(tmp_path):
    p = tmp_path / "mine.py"
    p.write_text(EFFECT)
    # an upward push of 0.5 N on a 91 g body changes the 0.3 s fall: each model must reach the worker intact
    models = [build_model(effects=[load_effect(f"{p}:Push:fz={fz}")]) for fz in (0.0, 0.5, 1.0, 0.0)]
    serial = [_fall(m)[0] for m in models]
    out = parallel.parallel_map(_fall, models, workers=2)
    assert [a for a, _ in out] == serial, "bit-identical to the loop, in order"
    assert os.getpid() not in {pid for _, pid in out}, "the workers ran them"
    assert serial[1] > serial[0] and serial[2] > serial[1], "the push reached the model"


def test_closures_run_in_workers_and_nested_calls_are_serial():
    k = 3.0
    assert parallel.parallel_map(lambda x: k * x, [1, 2, 3], workers=2) == [3.0, 6.0, 9.0]
    nested = parallel.parallel_map(_nested, range(4), workers=2)
    assert all(pid != os.getpid() and w == 1 for pid, w in nested), "in a worker, parallel_map runs serially"
    pids = parallel.parallel_map(_slow_pid, range(6), workers=2)
    assert len(set(pids)) == 2 and os.getpid() not in pids, "two workers share the items"


def test_workers_fork_only_when_safe(monkeypatch):
    import threading

    monkeypatch.delenv("ROTOCHUTE_START_METHOD", raising=False)
    if parallel._python_threads() == 1:  # plain pytest (pytest-xdist's workers run a thread of their own)
        assert parallel.start_method() == "fork"
    t = threading.Thread(target=threading.Event().wait, args=(1.0,))
    t.start()
    try:
        assert parallel.start_method() == "spawn", "another thread running: a fork could copy a held lock"
    finally:
        t.join()
    monkeypatch.setenv("ROTOCHUTE_START_METHOD", "spawn")
    assert parallel.start_method() == "spawn"


def test_one_worker_runs_in_this_process(monkeypatch):
    monkeypatch.setenv("ROTOCHUTE_WORKERS", "1")
    assert parallel.parallel_map(_pid, [0, 1, 2]) == [os.getpid()] * 3
    monkeypatch.setenv("ROTOCHUTE_WORKERS", "zero")
    with pytest.raises(ValueError, match="ROTOCHUTE_WORKERS"):
        parallel.default_workers()
    assert np.isfinite(_fall(build_model())[0])


def _scaled_fall(shared, x) -> tuple[float, int, int]:
    """The shared model's fall scaled by x, the worker's pid, and how many shared objects it holds."""
    return _fall(shared)[0] * x, os.getpid(), len(parallel._SHARED)


def test_shared_object_reaches_every_worker_once_per_content_and_the_files_go():
    parallel.shutdown()  # new workers: nothing shared in them yet
    parallel._remove_shared_files()  # nor in this process (other tests of this process sent theirs)
    model = build_model()
    xs = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    serial = [(_fall(model)[0] * x) for x in xs]
    out = parallel.parallel_map(_scaled_fall, xs, workers=2, shared=model)
    assert [o[0] for o in out] == serial  # fn(shared, x), in order, the same numbers
    assert len({o[1] for o in out} - {os.getpid()}) >= 1  # ran in the workers
    assert all(o[2] == 1 for o in out)  # one shared object in each worker, read once, kept
    files = set(parallel._SHARED_FILES.values())
    assert len(files) == 1 and all(os.path.exists(f) for f in files)
    # the same content again (a fit's next step): the same file, nothing new read in the workers
    again = parallel.parallel_map(_scaled_fall, xs, workers=2, shared=build_model())
    assert [o[0] for o in again] == serial and all(o[2] == 1 for o in again)
    assert set(parallel._SHARED_FILES.values()) == files
    # other content: read anew (a second object in the workers that met both)
    other = build_model(sets=["environment.gravity=9.0"])
    assert parallel.parallel_map(_scaled_fall, xs, workers=2, shared=other)[0][0] != serial[0]
    assert len(parallel._SHARED_FILES) == 2
    kept = set(parallel._SHARED_FILES.values())
    parallel._remove_shared_files()  # what runs at exit
    assert not any(os.path.exists(f) for f in kept)
    assert parallel.parallel_map(_scaled_fall, [2.0], workers=1, shared=model)[0][0] == serial[1]


def _blas_threads(_x: int) -> tuple[int, int]:
    """The largest thread count of this process's BLAS/OpenMP pools, and the pid."""
    from threadpoolctl import threadpool_info

    return max((p["num_threads"] for p in threadpool_info()), default=1), os.getpid()


def test_workers_run_blas_on_one_thread(monkeypatch):
    """A worker's BLAS threads would only spin beside the other workers (the model's arrays are small)."""
    monkeypatch.setenv("ROTOCHUTE_WORKERS", "2")
    out = parallel.parallel_map(_blas_threads, range(6))
    parallel.shutdown()
    assert len({pid for _, pid in out}) >= 1 and all(pid != os.getpid() for _, pid in out)  # ran in workers
    assert all(n == 1 for n, _ in out), out


def test_an_analysis_runs_blas_on_one_thread_and_gives_the_setting_back():
    """fit, calibrate and diagnose run their linear algebra on one BLAS thread whoever calls them (the command sets
    one, a notebook has BLAS's default): the same trials then give the same numbers from either."""
    from threadpoolctl import threadpool_info, threadpool_limits

    from rotochute_sim.analysis.calibrate import calibrate
    from rotochute_sim.analysis.diagnose import diagnose
    from rotochute_sim.analysis.fit import fit

    blas = [i for i in threadpool_info() if i["user_api"] == "blas"]
    if not blas:
        pytest.skip("numpy reports no BLAS library to threadpoolctl")

    def threads() -> int:
        return max(i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas")

    with threadpool_limits(2, user_api="blas"):
        if threads() < 2:
            pytest.skip("this BLAS cannot run two threads here")
        assert parallel.one_blas_thread(threads)() == 1
        assert threads() == 2  # given back
    wrapper_code = parallel.one_blas_thread(threads).__code__
    for f in (fit, calibrate, diagnose):  # the entry points are wrapped by it
        assert f.__code__ is wrapper_code, f


def _double(x: int) -> tuple[int, int]:
    return x, 2 * x


def test_costliest_items_are_handed_out_first_and_results_stay_in_order(monkeypatch):
    # what reaches the pool, in the order it is handed out (a start-time check flaked: a worker still starting
    # under load begins the item it took later than the other worker begins the next one)
    handed: list[list[int]] = []
    real = parallel._map
    monkeypatch.setattr(parallel, "_map", lambda n, fn, seq: handed.append(list(seq)) or real(n, fn, seq))
    out = parallel.parallel_map(_double, [0, 3, 1, 2], workers=2, cost=lambda x: x)
    assert handed == [[3, 2, 1, 0]]  # the costliest first
    assert out == [(0, 0), (3, 6), (1, 2), (2, 4)]  # results in the items' order
    handed.clear()
    assert parallel.parallel_map(_double, [0, 1], workers=1, cost=lambda x: x) == [(0, 0), (1, 2)]  # one worker:
    assert handed == []  # run here, as given


def _judge_setting(_):
    return os.getpid(), os.environ.get("ROTOCHUTE_JUDGE_ROTOR_SPEED")


def test_workers_see_a_project_setting_changed_after_they_started(monkeypatch):
    """A ROTOCHUTE_* setting changed between calls reaches the workers (the pool starts anew), others keep it."""
    monkeypatch.setenv("ROTOCHUTE_JUDGE_ROTOR_SPEED", "1")
    first = parallel.parallel_map(_judge_setting, range(4), workers=2)
    assert {v for _, v in first} == {"1"}
    monkeypatch.setenv("UNRELATED_SETTING", "x")  # not the project's: the same workers go on
    again = parallel.parallel_map(_judge_setting, range(4), workers=2)
    assert {p for p, _ in again} <= {p for p, _ in first}
    monkeypatch.setenv("ROTOCHUTE_JUDGE_ROTOR_SPEED", "0")
    after = parallel.parallel_map(_judge_setting, range(4), workers=2)
    assert {v for _, v in after} == {"0"} and not {p for p, _ in after} & {p for p, _ in first}
