"""`rotochute sweep`: hops over a grid of parameters and command settings and/or a Monte Carlo, on Dask.

    rotochute sweep --vary rpm=2800:4000:4 --vary pulse_s=1,2,5 --out out/trade
    rotochute sweep --monte-carlo 200 --params fitted.yaml --out out/mc
    rotochute sweep --vary contact.mu=0.5,1,2 --scheduler tcp://HOST:8786 --out out/mu --json

Without ``--scheduler`` a local cluster is started (one worker process per core, or ``--workers K``,
listening on 127.0.0.1 only) and stopped at the end. Writes ``sweep.csv`` (and ``sweep.parquet``
when pyarrow is installed), ``summary.json`` and the figures (PNG and SVG) to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from rotochute_sim.cli.common import add_model_arguments
from rotochute_sim.errors import UserError
from rotochute_sim.scenarios import sweep as S


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Options of `rotochute sweep`."""
    parser.add_argument(
        "--vary",
        action="append",
        default=[],
        metavar="NAME=V1,V2,...|LO:HI:N",
        help=f"an axis of the grid: a command setting ({', '.join(S.SETTINGS)}), a parameter section.key[i] "
        "(its file's unit, as --set) or effects.NAME.param (repeatable; the grid is every combination)",
    )
    parser.add_argument(
        "--monte-carlo",
        type=int,
        default=0,
        metavar="N",
        help="N draws of the parameters from the covariance: section of the --params overlays (from rotochute fit)",
    )
    parser.add_argument("--seed", type=int, default=0, help="random seed of the Monte Carlo (default 0)")
    add_model_arguments(parser)
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        "--workers", type=int, default=None, metavar="K", help="local cluster of K worker processes (default: cores)"
    )
    where.add_argument("--scheduler", metavar="tcp://HOST:8786", help="run on this existing Dask cluster")
    parser.add_argument("--out", default="out/sweep", metavar="DIR", help="folder for the table and figures")
    parser.add_argument("--record-dt", type=float, default=0.002, help="record step of each hop, s (default 0.002)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


@contextmanager
def cluster(workers: int | None, scheduler: str | None):
    """A Dask client: of the cluster at ``scheduler``, else of a local cluster on 127.0.0.1 (closed after)."""
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout="15s")
        except (OSError, TimeoutError) as exc:
            raise UserError(f"--scheduler {scheduler}: cannot connect ({type(exc).__name__}: {exc})") from None
        try:
            client.wait_for_workers(1, timeout=60)
        except TimeoutError:
            client.close()
            raise UserError(f"--scheduler {scheduler}: no worker joined within 60 s") from None
        try:
            yield client
        finally:
            client.close()
        return
    n = workers if workers is not None else max(1, os.cpu_count() or 1)
    if n < 1:
        raise UserError(f"--workers must be >= 1, got {n}")
    with (
        LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            silence_logs=logging.ERROR,
        ) as lc,
        Client(lc) as client,
    ):
        yield client


def table(rows: list[dict[str, Any]], axes: list[S.Axis], drawn: list[str]) -> Any:
    """The results as a DataFrame: run, draw, the varied and drawn inputs, the settings, then the outputs."""
    import pandas as pd

    df = pd.DataFrame(rows)
    first = ["run"] + (["draw"] if "draw" in df else []) + [a.name for a in axes]
    first += [n for n in drawn if n not in first] + [s for s in S.SETTINGS if s not in first]
    cols = [c for c in first if c in df] + [c for c in S.OUTPUTS if c in df]
    cols += [c for c in df.columns if c not in cols]
    df = df[cols]
    df["error"] = df["error"].fillna("")
    return df


def write_table(df: Any, out: Path) -> tuple[Path, Path | None]:
    """sweep.csv, and sweep.parquet when pyarrow is installed (None otherwise)."""
    csv = out / "sweep.csv"
    df.to_csv(csv, index=False)  # full precision: the table is data, not a report
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return csv, None
    pq = out / "sweep.parquet"
    df.to_parquet(pq, index=False)
    return csv, pq


def format_text(summary: dict[str, Any], df: Any, shown: list[str]) -> str:
    """A few lines for the terminal: counts, where the files are, the first rows, the Monte Carlo spread."""
    lines = [
        f"{summary['runs']} runs ({summary['failed']} failed) on {summary['workers']} workers "
        f"in {summary['seconds']:.1f} s; table {summary['table']}"
    ]
    cols = [c for c in shown + ["apex_m", "range_m", "charge_mAh", "error"] if c in df]
    lines.append(df[cols].head(20).to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    if len(df) > 20:
        lines.append(f"... {len(df) - 20} more rows in the table")
    mc = summary.get("monte_carlo")
    if mc:
        sp = mc["spread"]
        e = sp["landing_ellipse_95"]
        lines.append(
            f"Monte Carlo ({mc['draws']} draws of {', '.join(mc['params'])}): apex {sp['apex_m']['mean']:.3f} m "
            f"+- {1e3 * sp['apex_m']['std']:.3g} mm, range {sp['range_m']['mean']:.3f} m "
            f"+- {1e3 * sp['range_m']['std']:.3g} mm (1 sd)"
        )
        if "semi_axes_m" in e:
            lines.append(
                f"landing 95 % ellipse: center ({e['center_m'][0]:.3f}, {e['center_m'][1]:.3f}) m, semi-axes "
                f"{1e3 * e['semi_axes_m'][0]:.3g} x {1e3 * e['semi_axes_m'][1]:.3g} mm, major axis at "
                f"{e['angle_deg']:.0f} deg from X"
            )
    lines += [f"wrote {p}" for p in summary["figures"]]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Plan the runs, run them on the cluster, write the table, summary and figures."""
    from rotochute_sim.model.vehicle import build_model
    from rotochute_sim.scenarios.sweep_figures import grid_figure, monte_carlo_figure

    if not (args.record_dt > 0):
        raise UserError(f"--record-dt must be positive, got {args.record_dt}")
    model = build_model(args.params, args.set, args.effects)
    axes = [S.parse_vary(v, model) for v in args.vary]
    drawn: list[str] = []
    draws: list[dict[str, float]] = []
    if args.monte_carlo:
        drawn, _, draws = S.monte_carlo(model, args.params, args.monte_carlo, args.seed)
    elif not axes:
        raise UserError("nothing to sweep: give --vary NAME=V1,V2,... and/or --monte-carlo N --params fitted.yaml")
    runs = S.plan(S.grid(axes), draws)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with cluster(args.workers, args.scheduler) as client:
        n_workers = len(client.scheduler_info()["workers"])
        address = client.scheduler.address
        if not args.quiet:
            print(f"rotochute sweep: {len(runs)} runs on {n_workers} workers ({address})", file=sys.stderr)
        rows = S.run_sweep(client, model, runs, record_dt=args.record_dt, progress=not args.quiet)
    seconds = time.perf_counter() - t0
    df = table(rows, axes, drawn)
    csv, pq = write_table(df, out)
    figures = []
    if any(len(a.values) > 1 for a in axes):
        figures += grid_figure(df, [a for a in axes if len(a.values) > 1], out)
    if draws:
        figures += monte_carlo_figure(df, axes, out)
    failed = int((df["error"] != "").sum())
    summary: dict[str, Any] = {
        "runs": len(df),
        "failed": failed,
        "table": str(csv),
        "parquet": str(pq) if pq else None,
        "workers": n_workers,
        "scheduler": address,
        "seconds": round(seconds, 2),
        "grid": {a.name: list(a.values) for a in axes},
        "figures": [str(p) for p in figures],
        "errors": sorted(set(df.loc[df["error"] != "", "error"]))[:10],
    }
    if draws:
        summary["monte_carlo"] = {
            "draws": len(draws),
            "seed": args.seed,
            "params": drawn,
            "spread": S.spread(rows),
        }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    shown = ["run"] + [a.name for a in axes] + (drawn[:2] if draws else [])
    print(json.dumps(summary, indent=2) if args.json else format_text(summary, df, shown))
    if failed and not args.quiet:
        print(f"rotochute sweep: {failed} run(s) failed; see the error column of {csv}", file=sys.stderr)
    return 0
