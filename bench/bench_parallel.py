"""Benchmark: a discovery workload on 1 and on 2 worker processes (parallel_map), target >= 1.7x.

The workload is what a fit spends its time on: finite-difference Jacobians with respect to 8
parameters over three "trials", as a least-squares fit of three trials evaluates them in two
iterations — the drop test (Figs. 6-9), the flight test (Figs. 10-19) and hop 2 of Fig. 20, each
settled at rest first where it starts on the ground — each column one independent job of three
model runs, 16 columns in all, one parallel_map per iteration as a fit calls it.

    PYTHONPATH=. python bench/bench_parallel.py            # both, in this process: times and speed-up
    ROTOCHUTE_WORKERS=2 PYTHONPATH=. python bench/bench_parallel.py --once   # the workload once

``--once`` is for timing whole processes from outside (e.g. ``/usr/bin/time``), with
ROTOCHUTE_WORKERS=1 against 2: start-up, imports and the pool's start counted; it prints the CPU
seconds of the serial part, of this process's share and of the workers on stderr.
``--fit-command``, ``--calibrate-command``, ``--diagnose-command`` print the discovery commands that ``rows()``
times whole on 1 and 2 workers (the mismatch world's four trials). ``--ceiling`` runs the fit on one worker alone
and then two such fits at once: 2 x alone / together is what the machine's two cores give on this work at all, the
most any split over two workers can reach. ``rows()`` gives the Jacobian workload's figures and the three commands'
to bench/run_bench.py (`make bench`), each from new processes.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from rotochute_sim.analysis import parallel  # noqa: E402
from rotochute_sim.model.vehicle import Model, build_model  # noqa: E402
from rotochute_sim.scenarios.reproduce import run_drop_test, run_flight_test, run_hop, scen  # noqa: E402

#: the Jacobian's parameters (a 3 % step each)
PARAMS = (
    "rotor.thrust_lin",
    "rotor.thrust_quad",
    "rotor.motor_tau_up",
    "rotor.motor_tau_down",
    "vehicle.cd_powered",
    "vehicle.cd_unpowered",
    "rotor.ge_strength",
    "contact.mu",
)
STEP = 0.03
ITERATIONS = 2  #: Jacobians, as a fit's iterations (the second about a point one step further)
TARGET = 1.7


def columns(iteration: int = 0) -> list[Model]:
    """One model per Jacobian column: the shipped model with one parameter stepped by STEP (x iteration + 1)."""
    base = build_model()
    out = []
    for key in PARAMS:
        P = base.params.copy()
        P.set(key, P.display(key) * (1 + STEP * (iteration + 1)), where="bench")
        out.append(Model(P))
    return out


def column(model: Model) -> tuple[float, ...]:
    """One column's outputs: drop bounce (m), flight-test apex and range (m), hop 2 apex and range (m)."""
    d, _ = run_drop_test(model, record_dt=0.01)
    f, _ = run_flight_test(model, record_dt=0.01)
    speed, psi = scen(model, "hop_rotor_speeds")[1], scen(model, "hop_psi_im")[1]
    h, _ = run_hop(model, speed, psi, scen(model, "hop_pulse_width"), scen(model, "hop_t_end"), record_dt=0.01)
    return d["bounce_height"], f["max_altitude"], f["dist_touchdown"], h["max_altitude"], h["dist_touchdown"]


def jacobian(workers: int | None = None) -> list[tuple[float, ...]]:
    """Every column's outputs of every iteration over ``workers`` processes (default: ROTOCHUTE_WORKERS or the cores)."""
    out: list[tuple[float, ...]] = []
    for it in range(ITERATIONS):
        out += parallel.parallel_map(column, columns(it), workers=workers)
    return out


def measure() -> dict[str, float]:
    """Wall time of the Jacobian on 1 worker and on 2 (a new pool: its start counted), and the speed-up."""
    column(build_model())  # numba's cached code loaded here once, as any command has it
    parallel.shutdown()
    t0 = time.perf_counter()
    one = jacobian(1)
    t1 = time.perf_counter() - t0
    t0 = time.perf_counter()
    two = jacobian(2)
    t2 = time.perf_counter() - t0
    if one != two:
        raise AssertionError("2 workers gave other numbers than 1")
    t0 = time.perf_counter()
    jacobian(2)
    t2_warm = time.perf_counter() - t0
    parallel.shutdown()
    return {"one_s": t1, "two_s": t2, "two_warm_s": t2_warm, "speedup": t1 / t2, "speedup_warm": t1 / t2_warm}


def once() -> None:
    """The workload once on ROTOCHUTE_WORKERS workers; on stderr the CPU seconds of its parts.

    With free cores the wall time would be about serial + the workers' CPU / their number (the pool
    hands items out one by one, so they split evenly): on a machine busy with other jobs that says
    what the wall time cannot.
    """
    import resource

    serial = time.process_time()  # imports
    mine = 0.0
    for it in range(ITERATIONS):
        t0 = time.process_time()
        cols = columns(it)
        t1 = time.process_time()
        parallel.parallel_map(column, cols)
        serial += t1 - t0
        mine += time.process_time() - t1
    parallel.shutdown()  # reaps the workers, so their CPU time is counted below
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    workers = ch.ru_utime + ch.ru_stime
    n = parallel.default_workers()
    print(
        f"cpu s: serial {serial:.2f}, this process in the maps {mine:.2f}, the {n if n > 1 else 0} workers "
        f"together {workers:.2f}; on {n} free cores about {serial + max(mine, workers / n):.2f} s (an even split)",
        file=sys.stderr,
    )


def _fresh(args: list[str], workers: int | None = None) -> tuple[float, str]:
    """Run this file in a new process (as a user's command starts: no rclpy, nothing loaded): wall s, stdout."""
    import os
    import subprocess

    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    if workers is not None:
        env["ROTOCHUTE_WORKERS"] = str(workers)
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, __file__, *args], capture_output=True, text=True, env=env, check=False)
    wall = time.perf_counter() - t0
    if res.returncode != 0:
        raise RuntimeError(f"bench_parallel {' '.join(args)} failed: {res.stderr.strip().splitlines()[-1:]}")
    return wall, res.stdout


def rows(pairs: int = 3) -> list[tuple[str, str, str]]:
    """(benchmark, measured, target) rows for bench/run_bench.py, each from new processes.

    make bench has imported rclpy by then (the node's bench), which makes parallel_map spawn
    its workers instead of forking them: the figures are taken in new processes, as a user's
    fit or diagnose runs. In one process (pool start counted), and whole processes
    (``--once`` with 1 and 2 workers in turn, ``pairs`` pairs, the median of their ratios).
    """
    import json
    import statistics

    m = json.loads(_fresh(["--json"])[1])
    walls = [(_fresh(["--once"], 1)[0], _fresh(["--once"], 2)[0]) for _ in range(pairs)]
    ratio = statistics.median(a / b for a, b in walls)
    one, two = statistics.median(a for a, _ in walls), statistics.median(b for _, b in walls)
    name = f"{ITERATIONS} Jacobians of {len(PARAMS)} columns x 3 trials (drop, flight, hop 2), 1 -> 2 workers"
    return [
        (
            f"{name} (parallel_map, in one process, pool start counted)",
            f"{m['one_s']:.1f} s -> {m['two_s']:.1f} s = {m['speedup']:.2f}x (pool warm {m['speedup_warm']:.2f}x)",
            f">= {TARGET}x",
        ),
        (
            f"{name} (whole processes: start-up, imports and the pool counted; {pairs} pairs)",
            f"{one:.2f} s -> {two:.2f} s = {ratio:.2f}x",
            f">= {TARGET}x",
        ),
        *(row for kind in COMMANDS for row in command_rows(kind)),
    ]


#: a whole `rotochute fit` as a user runs it: the mismatch world's four standard trials (a drop and three hops,
#: 19.5 s), the constants a calibration starts from
FIT_FREE = ("rotor.thrust_lin", "rotor.thrust_quad", "rotor.motor_tau_up", "rotor.motor_tau_down")
#: the discovery commands timed whole on 1 and 2 workers: fit (FIT_FREE), calibrate (its 14 default constants) on
#: the world without an effect, diagnose (the stepwise search) on the world with a hidden yaw torque (as
#: bench_diagnose.py)
COMMANDS = ("fit", "calibrate", "diagnose")


def command(kind: str = "fit") -> list[str]:
    """The command line of ``kind`` (one of COMMANDS) on the mismatch world's four standard trials (made once in the
    world, cached in the temporary directory)."""
    import tempfile

    from rotochute_sim.worlds.trialsets import standard_trials

    if kind not in COMMANDS:
        raise ValueError(f"bench_parallel: no command {kind!r} (one of {', '.join(COMMANDS)})")
    cache = Path(tempfile.gettempdir()) / "rotochute-bench-world"
    spec, sub = ("mismatch:yaw_torque", "yaw_torque") if kind == "diagnose" else ("mismatch", "none")
    paths = list(map(str, standard_trials(spec, cache / sub)))
    base = [sys.executable, "-m", "rotochute_sim.cli", kind, *paths]
    out = str(Path(tempfile.gettempdir()) / f"rotochute-bench-{kind}")
    if kind == "fit":
        return [*base, "--free", *FIT_FREE, "--out", out]
    if kind == "calibrate":
        return [*base, "--out", out + ".yaml"]
    return [*base, "--json"]


def command_rows(kind: str = "fit", pairs: int = 1) -> list[tuple[str, str, str]]:
    """(benchmark, measured, target) of ``kind``'s command on 1 and 2 workers, whole processes in turn."""
    import os
    import statistics
    import subprocess

    cmd = command(kind)
    walls = []
    for _ in range(pairs):
        pair = []
        for n in (1, 2):
            env = dict(os.environ, ROTOCHUTE_WORKERS=str(n), PYTHONPATH=str(ROOT))
            t0 = time.perf_counter()
            subprocess.run(cmd, capture_output=True, env=env, check=True)
            pair.append(time.perf_counter() - t0)
        walls.append(pair)
    ratio = statistics.median(a / b for a, b in walls)
    one, two = statistics.median(a for a, _ in walls), statistics.median(b for _, b in walls)
    what = {
        "fit": f"rotochute fit of {len(FIT_FREE)} constants on the mismatch world's 4 trials",
        "calibrate": "rotochute calibrate (its 14 constants) on the mismatch world's 4 trials",
        "diagnose": "rotochute diagnose (the whole search) on the mismatch world's 4 trials, hidden yaw torque",
    }[kind]
    return [
        (
            f"{what}, 1 -> 2 workers (whole processes; {pairs} pair(s))",
            f"{one:.1f} s -> {two:.1f} s = {ratio:.2f}x",
            f">= {TARGET}x",
        )
    ]


def ceiling(pairs: int = 1) -> dict[str, float]:
    """What two cores give this machine on the fit at all: the fit on one worker alone, then two such fits at once
    (each on one worker); 2 x alone / together is the most any split of the work over two workers can reach."""
    import os
    import statistics
    import subprocess

    cmd = command("fit")
    env = dict(os.environ, ROTOCHUTE_WORKERS="1", PYTHONPATH=str(ROOT))
    alone, together = [], []
    for _ in range(pairs):
        t0 = time.perf_counter()
        subprocess.run(cmd, capture_output=True, env=env, check=True)
        alone.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        procs = [subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env) for _ in range(2)]
        if any(p.wait() for p in procs):
            raise RuntimeError("a fit of the ceiling measurement failed")
        together.append(time.perf_counter() - t0)
    a, b = statistics.median(alone), statistics.median(together)
    return {"alone_s": a, "two_at_once_s": b, "ceiling": 2.0 * a / b}


def main() -> int:
    """Print the figures (or, with --once, run the workload once on ROTOCHUTE_WORKERS workers; --fit-command,
    --calibrate-command, --diagnose-command: print that command line; --ceiling: what two cores give on the fit at
    all)."""
    if "--once" in sys.argv:
        once()
        return 0
    for kind in COMMANDS:
        if f"--{kind}-command" in sys.argv:
            print(" ".join(command(kind)))
            return 0
    if "--ceiling" in sys.argv:
        c = ceiling()
        print(
            f"fit on one worker: alone {c['alone_s']:.1f} s, two at once {c['two_at_once_s']:.1f} s: two cores give "
            f"at most {c['ceiling']:.2f}x on this work"
        )
        return 0
    m = measure()
    if "--json" in sys.argv:
        import json

        print(json.dumps(m))
        return 0
    print(
        f"{ITERATIONS} Jacobians of {len(PARAMS)} columns x 3 trials: 1 worker {m['one_s']:.2f} s, 2 workers {m['two_s']:.2f} s "
        f"({m['speedup']:.2f}x, target {TARGET}x); pool already started {m['two_warm_s']:.2f} s ({m['speedup_warm']:.2f}x)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
