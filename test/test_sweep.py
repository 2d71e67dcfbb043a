"""rotochute sweep on Dask: a local cluster of two worker processes, a cluster started with Dask's own
`dask scheduler` / `dask worker`, a worker killed mid-sweep, table values against direct single runs,
and the Monte Carlo spread against the covariance it draws from.

Hops are kept short: runs ending at 2.5 s, a handful of runs.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rotochute_sim.cli.main import main
from rotochute_sim.cli.sweep import cluster
from rotochute_sim.errors import UserError
from rotochute_sim.model.params import RPM, UNITS, load_params, write_overlay
from rotochute_sim.model.vehicle import build_model
from rotochute_sim.scenarios import reproduce
from rotochute_sim.scenarios import sweep as S

SHORT = ["scenarios.hop_t_end=2.5"]
DASK = Path(sys.executable).with_name("dask")
REPO = Path(__file__).resolve().parents[1]


def direct(rpm: float, width: float, sets: list[str] = ()) -> dict[str, float]:
    """apex (m), range to touchdown (m) and charge (mAh) of one hop run here with reproduce.run_hop, no sweep code."""
    m = build_model(sets=SHORT + list(sets))
    t_end = max(2.5, width + 2.5 - 1.0)  # hop_t_end, or the pulse plus the fall time after the 1 s hop pulse
    r, _ = reproduce.run_hop(m, rpm * RPM, m.psi_im_ref, width, t_end, record_dt=0.002)
    return {"apex_m": r["max_altitude"], "range_m": r["dist_touchdown"], "charge_mAh": r["charge"] / 3.6}


def test_cli_on_a_local_cluster_of_two_workers_matches_direct_runs(tmp_path, capsys):
    argv = ["sweep", "--vary", "rpm=2800,3600", "--vary", "rotor.thrust_lin=0.40e-3,0.44e-3", "--workers", "2"]
    argv += [a for s in SHORT for a in ("--set", s)] + ["--out", str(tmp_path), "--json", "--quiet"]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["runs"] == 4 and doc["failed"] == 0 and doc["workers"] == 2
    assert doc["scheduler"].startswith("tcp://127.0.0.1:"), "the local cluster listens on this machine only"
    df = pd.read_csv(doc["table"])
    assert list(df["run"]) == [0, 1, 2, 3] and {"apex_m", "range_m", "charge_mAh"} <= set(df)
    # the runs ran in the cluster's worker processes (which one took which is the scheduler's choice)
    assert df["worker"].str.startswith("tcp://127.0.0.1:").all()
    for _, row in df.iterrows():
        ref = direct(row["rpm"], row["pulse_s"], [f"rotor.thrust_lin={row['rotor.thrust_lin']}"])
        for k, v in ref.items():  # the same compiled code on the same inputs: equal to round-off
            assert row[k] == pytest.approx(v, rel=1e-9), (k, row.to_dict())
    assert df.loc[3, "apex_m"] > df.loc[0, "apex_m"], "more speed and thrust, higher hop"
    assert all(Path(p).is_file() for p in doc["figures"]) and any(p.endswith(".svg") for p in doc["figures"])


def test_bad_input_is_one_line_before_any_run(tmp_path):
    m = build_model(sets=SHORT)
    with pytest.raises(S.SweepError, match="not a command setting"):
        S.parse_vary("rotor.thrust_line=1,2", m)
    with pytest.raises(UserError, match="'contact.mu' must not be negative"):
        S.parse_vary("contact.mu=1,-1", m)
    with pytest.raises(S.SweepError, match="LO:HI:N"):
        S.parse_vary("rpm=2800:4000:x", m)
    with pytest.raises(S.SweepError, match="a range is LO:HI:N \\(N the count of values\\), got '2800:4000'"):
        S.parse_vary("rpm=2800:4000", m)
    # a speed the transmitter cannot command, an internal mass beyond a turn (as commands.csv refuses)
    with pytest.raises(S.SweepError, match="rpm 99999 is above the transmitter's full throttle, 4500 rpm"):
        S.parse_vary("rpm=3000,99999", m)
    with pytest.raises(S.SweepError, match=r"psi_im_deg must be within \+-360 deg, got 720"):
        S.parse_vary("psi_im_deg=720", m)
    assert list(S.parse_vary("rpm=4500", m).values) == [4500.0]  # full throttle itself flies
    with pytest.raises(S.SweepError, match="no effect 'climb_inflow'"):
        S.parse_vary("effects.climb_inflow.k=0.1", m)
    assert S.parse_vary("rpm=2800:4000:4", m).values == (2800.0, 3200.0, 3600.0, 4000.0)
    ov = tmp_path / "plain.yaml"
    write_overlay(ov, {"contact.mu": 2.0}, P=m.params)
    with pytest.raises(S.SweepError, match="needs a covariance"):
        S.monte_carlo(m, [ov], 3)
    # a drawn value the model refuses is that run's error, not the sweep's
    row = S.run_one(m, {"run": 0, "contact.mu": -0.5})
    assert "must not be negative" in row["error"] and np.isnan(row["apex_m"])


def test_a_drop_and_a_hop_that_never_leaves_the_ground():
    m = build_model(sets=SHORT)
    # released at 1.2 m, rotor off: the apex is the release height, the vehicle falls straight down
    drop = S.run_one(m, {"run": 0, "rpm": 0.0, "drop_altitude_m": 1.2})
    assert drop["error"] == "" and drop["landed"] and drop["apex_m"] == pytest.approx(1.2, abs=1e-9)
    assert drop["range_m"] < 0.01, "no horizontal push: it lands under the release point (m)"
    # free fall to the cushion's first touch takes t0 = sqrt(2 h / g); drag only slows it (at 4.7 m/s it is
    # about a fifth of the weight, so the fall takes well under 10 % longer)
    h = 1.2 - m.resting_altitude(m.psi_im_ref)
    t0 = np.sqrt(2 * h / m.params.get("environment.gravity"))
    assert t0 - 0.002 <= drop["touchdown_time_s"] <= 1.1 * t0  # 0.002 s: the record step
    still = S.run_one(m, {"run": 1, "rpm": 0.0})
    assert still["error"] == "" and not still["lifted_off"] and still["range_m"] < 1e-3


def test_a_calibration_overlay_carries_the_covariance_the_monte_carlo_reads(tmp_path):
    from rotochute_sim.analysis.calibrate import Calibration

    m = build_model(sets=SHORT)
    names = ["contact.mu", "rotor.thrust_lin"]
    vals = {"contact.mu": 2.5, "rotor.thrust_lin": 1.01 * m.params.get("rotor.thrust_lin")}
    cov = [[0.04, 1e-6], [1e-6, 1e-10]]
    cal = Calibration(
        names,
        vals,
        vals,
        {"contact.mu": 0.2, "rotor.thrust_lin": 1e-5},
        {},
        {},
        {},
        [],
        [],
        [],
        {},
        {},
        "none",
        covariance=cov,
    )
    path = tmp_path / "cal.yaml"
    cal.write(path, m.params)
    fitted = build_model(overlays=[path], sets=SHORT)
    assert fitted.params.get("contact.mu") == pytest.approx(2.5)
    got, mat, draws = S.monte_carlo(fitted, [path], 2000, seed=0)
    assert got == names and np.array_equal(mat, cov)
    mu = np.array([d["contact.mu"] for d in draws])
    assert mu.mean() == pytest.approx(2.5, abs=4 * 0.2 / np.sqrt(2000)) and mu.std() == pytest.approx(0.2, rel=0.1)


@pytest.fixture(scope="module")
def local_client():
    with cluster(2, None) as client:
        yield client


def _overlay(tmp_path: Path, name: str, var: float) -> Path:
    """An overlay whose covariance gives rotor.thrust_lin the variance ``var`` (SI)."""
    P = load_params(sets=SHORT)
    p = tmp_path / name
    write_overlay(p, {}, P=P, covariance={"params": ["rotor.thrust_lin"], "matrix": [[var]]})
    return p


def test_monte_carlo_spread_follows_the_covariance(tmp_path, local_client):
    m = build_model(sets=SHORT)
    theta0 = m.params.get("rotor.thrust_lin")  # SI, N s/rad
    sd = 0.01 * theta0
    # zero covariance: every draw is the model itself, no spread at all
    names, _, draws = S.monte_carlo(m, [_overlay(tmp_path, "zero.yaml", 0.0)], 3, seed=1)
    rows = S.run_sweep(local_client, m, S.plan([{}], draws), progress=False)
    sp = S.spread(rows)
    for k in ("apex_m", "range_m", "charge_mAh"):  # equal values (a std of equal floats is round-off, not 0)
        assert len({r[k] for r in rows}) == 1 and sp[k]["std"] < 1e-12, k
    assert max(sp["landing_ellipse_95"]["semi_axes_m"]) < 1e-9  # m: one landing point
    base = S.run_one(m, {"run": 0})
    assert all(r["apex_m"] == base["apex_m"] for r in rows)
    # 1 % and 2 % standard deviation, same seed: the draws scale by exactly 2, the apex spread by ~2
    out = {}
    for k, var in ((1, sd**2), (2, (2 * sd) ** 2)):
        names, cov, draws = S.monte_carlo(m, [_overlay(tmp_path, f"c{k}.yaml", var)], 4, seed=3)
        assert names == ["rotor.thrust_lin"] and cov[0, 0] == var
        rows = S.run_sweep(local_client, m, S.plan([{}], draws), progress=False)
        assert not any(r["error"] for r in rows)
        theta = np.array([r["rotor.thrust_lin"] for r in rows]) * UNITS["N/rpm"]  # the table's N/rpm -> SI
        out[k] = (theta, np.array([r["apex_m"] for r in rows]))
    np.testing.assert_allclose(out[2][0] - theta0, 2 * (out[1][0] - theta0), rtol=1e-9, atol=1e-18)
    dev1, dev2 = out[1][1] - base["apex_m"], out[2][1] - base["apex_m"]
    # apex is smooth in the thrust: doubling the deviation doubles the apex change to within 10 %
    np.testing.assert_allclose(dev2, 2 * dev1, rtol=0.1, atol=1e-4)
    # and to first order each change is the sensitivity (central difference of two direct runs) x the draw
    tl = load_params().display("rotor.thrust_lin")
    up = direct(3200, 1.0, [f"rotor.thrust_lin={tl * 1.01}"])["apex_m"]
    dn = direct(3200, 1.0, [f"rotor.thrust_lin={tl * 0.99}"])["apex_m"]
    g = (up - dn) / (0.02 * theta0)  # m per N s/rad
    np.testing.assert_allclose(dev1, g * (out[1][0] - theta0), rtol=0.1, atol=2e-4)
    assert abs(g) * sd > 0.01, "the test needs a visible spread (cm), else it proves nothing"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def dask_cluster():
    """`dask scheduler` and two `dask worker` processes (no nanny: a killed worker stays dead) on 127.0.0.1."""
    if not DASK.is_file():
        pytest.skip(f"no dask command next to {sys.executable}")
    from distributed import Client

    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": env}
    procs = [
        subprocess.Popen(
            [str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"], **quiet
        )
    ]
    try:
        worker = [str(DASK), "worker", addr, "--nthreads", "1", "--no-nanny", "--host", "127.0.0.1"]
        procs += [subprocess.Popen([*worker, "--no-dashboard", "--name", f"w{i}"], **quiet) for i in range(2)]
        deadline = time.time() + 60
        client = None
        while client is None:
            try:
                client = Client(addr, timeout="5s")
            except OSError:
                if time.time() > deadline:
                    raise
                time.sleep(0.5)
        client.wait_for_workers(2, timeout=60)
        client.close()
        yield addr, procs[1:]
    finally:
        for p in procs[::-1]:
            if p.poll() is None:
                p.terminate()
        for p in procs[::-1]:
            try:
                p.wait(timeout=3)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_cli_on_a_cluster_started_with_dask_commands(tmp_path, capsys, dask_cluster):
    addr, _ = dask_cluster
    argv = ["sweep", "--vary", "pulse_s=0.5,0.8", "--vary", "rpm=3600", "--scheduler", addr]
    argv += [a for s in SHORT for a in ("--set", s)] + ["--out", str(tmp_path), "--json", "--quiet"]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert (doc["runs"], doc["failed"], doc["workers"], doc["scheduler"]) == (2, 0, 2, addr)
    df = pd.read_csv(doc["table"])
    for _, row in df.iterrows():
        assert row["apex_m"] == pytest.approx(direct(3600, row["pulse_s"])["apex_m"], rel=1e-9)


def test_a_worker_killed_mid_sweep_costs_only_its_runs(dask_cluster):
    from distributed import Client

    addr, procs = dask_cluster
    m = build_model(sets=SHORT)
    runs = S.plan(S.grid([S.Axis("rpm", (2800.0, 3000.0, 3200.0, 3400.0, 3600.0, 3800.0))]))
    with Client(addr, timeout="10s") as client:
        pids = client.run(os.getpid)  # worker address -> pid
        by_pid = {p.pid: p for p in procs}
        killed: dict[str, object] = {}

        def kill_one_busy_worker(row):
            if killed:
                return
            busy = {w: ks for w, ks in client.processing().items() if ks and w in pids}
            if not busy:
                return
            victim, keys = next(iter(busy.items()))
            by_pid[pids[victim]].send_signal(signal.SIGKILL)
            by_pid[pids[victim]].wait(timeout=10)
            killed.update(address=victim, keys=list(keys))

        rows = S.run_sweep(client, m, runs, progress=False, on_row=kill_one_busy_worker)
    assert killed, "a worker was busy when the first result came back"
    assert [r["run"] for r in rows] == list(range(len(runs))) and not any(r["error"] for r in rows)
    lost = [int(k.rsplit("-", 1)[1]) for k in killed["keys"] if "-hop-" in k]
    survivor = next(w for w in pids if w != killed["address"])
    assert lost and all(rows[i]["worker"] == survivor for i in lost), "the killed worker's runs were redone"
    ref = direct(3200.0, 1.0)
    assert rows[2]["apex_m"] == pytest.approx(ref["apex_m"], rel=1e-9)
