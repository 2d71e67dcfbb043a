"""Sweeps: many independent hops on a Dask cluster, over a grid and/or a Monte Carlo of the parameters.

A *run* is one hop (``reproduce.run_hop``: settled at rest, a rotor pulse with its ramp, the mass
held at psi_IM; or released at ``drop_altitude_m`` and pulsed from there) under a model whose
parameters some inputs changed. Its inputs are named like the command line:

* command settings ``rpm``, ``pulse_s``, ``psi_im_deg``, ``drop_altitude_m`` (0 = from rest);
* any parameter ``section.key`` or ``section.key[i]`` in its file's unit (as ``--set``);
* an effect parameter ``effects.NAME.param`` (SI, as the overlay's ``effects:`` section).

A grid is the product of ``--vary`` axes; a Monte Carlo draws the parameters of an overlay's
``covariance:`` section (written by ``rotochute fit --out`` and ``rotochute calibrate --out``)
from a normal distribution centred on the model's values; with both, every grid point gets the
same draws (common random numbers). Each run gives one table row: its inputs, the apex (m, mass center), the range (m, horizontal
distance from the start to the first touchdown), the landing point (world X, Y, m) and the charge
drawn (mAh). A run whose input is impossible (a negative drawn friction) is a failed row with
its one-line reason; a lost worker costs only the runs it held, which the scheduler gives to
another worker (and a task that raised is retried twice).
"""

from __future__ import annotations

import itertools
import sys
import time
import uuid
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rotochute_sim.errors import ParamError, UserError
from rotochute_sim.model.params import (
    RPM,
    UNITS,
    Params,
    get_param,
    overlays_covariance,
    set_in_file_unit,
    split_key,
)
from rotochute_sim.model.vehicle import InitialCondition, Model
from rotochute_sim.scenarios.hop import hop_setting_problem
from rotochute_sim.scenarios.reproduce import run_hop, scen

#: command settings of a run: name -> what it is (defaults in ``default_settings``)
SETTINGS: dict[str, str] = {
    "rpm": "commanded rotor speed of the pulse, rpm (default: hop 2 of Fig. 20)",
    "pulse_s": "pulse width, s (default scenarios.hop_pulse_width)",
    "psi_im_deg": "internal-mass angle psi_IM, deg (default vehicle.internal_mass_psi_ref)",
    "drop_altitude_m": "0: hop from rest on the cushion; > 0: released upright at this mass-center altitude, m",
}
#: outputs of a run (table columns after the inputs)
OUTPUTS = (
    "apex_m",
    "apex_time_s",
    "range_m",
    "land_x_m",
    "land_y_m",
    "touchdown_time_s",
    "charge_mAh",
    "peak_rotor_rpm",
    "lifted_off",
    "landed",
    "t_end_s",
    "seconds",
    "worker",
    "error",
)
MAX_EXTENSIONS = 4  #: a hop still in the air at t_end is run again with twice the time, at most this often
CHI2_95_2DOF = 5.991464547107979  #: -2 ln 0.05: the 95 % ellipse of a 2-D normal (Mahalanobis radius^2)


class SweepError(UserError):
    """A sweep cannot be set up: unknown name, bad values, no covariance for the Monte Carlo."""


@dataclass(frozen=True)
class Axis:
    """One ``--vary`` axis: an input name and its values (settings' units; parameters in their file's unit)."""

    name: str
    values: tuple[float, ...]


def default_settings(model: Model) -> dict[str, float]:
    """The command settings a run has unless varied: hop 2 of Fig. 20's speed, the hop pulse, Table 1 psi_IM."""
    return {
        "rpm": float(np.atleast_1d(scen(model, "hop_rotor_speeds"))[1] / RPM),
        "pulse_s": float(scen(model, "hop_pulse_width")),
        "psi_im_deg": float(np.degrees(model.psi_im_ref)),
        "drop_altitude_m": 0.0,
    }


def _numbers(text: str, where: str) -> tuple[float, ...]:
    if text.count(":") == 2:
        lo, hi, n = text.split(":")
        try:
            lo_f, hi_f, n_i = float(lo), float(hi), int(n)
        except ValueError:
            raise SweepError(f"{where}: LO:HI:N needs two numbers and a whole count, got '{text}'") from None
        if n_i < 1:
            raise SweepError(f"{where}: N must be >= 1, got {n_i}")
        vals = tuple(float(v) for v in np.linspace(lo_f, hi_f, n_i))
    elif ":" in text:
        raise SweepError(f"{where}: a range is LO:HI:N (N the count of values), got '{text}'")
    else:
        try:
            vals = tuple(float(v) for v in text.split(",") if v.strip())
        except ValueError:
            raise SweepError(f"{where}: values must be numbers V1,V2,... or LO:HI:N, got '{text}'") from None
    if not vals or not all(np.isfinite(vals)):
        raise SweepError(f"{where}: give finite values V1,V2,... or LO:HI:N, got '{text}'")
    return vals


def check_name(model: Model, name: str, where: str) -> None:
    """Stop with a one-line error unless ``name`` is a command setting, a parameter or an effect parameter of ``model``."""
    if name in SETTINGS:
        return
    if name.startswith("effects."):
        _, eff, par = (name.split(".", 2) + ["", ""])[:3]
        e = next((e for e in model.effects if e.name == eff), None)
        if e is None:
            have = ", ".join(x.name for x in model.effects) or "none"
            raise SweepError(f"{where}: the model has no effect '{eff}' (has: {have}; add it with --effect {eff})")
        if par not in e.p:
            raise SweepError(f"{where}: effect '{eff}' has no parameter '{par}' (has: {', '.join(e.p)})")
        return
    try:
        get_param(model.params, name)
    except UserError as exc:
        raise SweepError(
            f"{where}: '{name}' is not a command setting ({', '.join(SETTINGS)}) nor a parameter ({exc})"
        ) from None


def parse_vary(text: str, model: Model) -> Axis:
    """An axis from ``NAME=V1,V2,...`` or ``NAME=LO:HI:N``; its values are checked against the model's rules."""
    where = f"--vary {text}"
    name, eq, vals = text.partition("=")
    name = name.strip()
    if not eq or not name:
        raise SweepError(f"{where}: expected NAME=V1,V2,... or NAME=LO:HI:N (e.g. rpm=2800:4000:4)")
    check_name(model, name, where)
    axis = Axis(name, _numbers(vals, where))
    for v in axis.values:  # impossible values stop here, before any run
        if name in SETTINGS:
            problem = hop_setting_problem(model, name, v)
            if problem:
                raise SweepError(f"{where}: {problem}")
        elif not name.startswith("effects."):
            _set_params(model.params.copy(), {name: v}, where)
    return axis


def grid(axes: Sequence[Axis]) -> list[dict[str, float]]:
    """Every combination of the axes' values (the last axis fastest); one empty point without axes."""
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        raise SweepError(f"--vary: a name is given twice ({', '.join(names)})")
    return [dict(zip(names, combo)) for combo in itertools.product(*(a.values for a in axes))]


def monte_carlo(
    model: Model, overlays: Sequence[str | Path], n: int, seed: int = 0
) -> tuple[list[str], np.ndarray, list[dict[str, float]]]:
    """``n`` parameter draws from the overlays' covariance (SI), centred on the model's values: names, covariance, draws.

    Draws are in the run's input units (parameters in their file's unit, effect parameters SI).
    """
    try:
        names, cov = overlays_covariance(overlays)  # block-diagonal: overlays fitted separately are independent
    except ParamError as e:
        raise SweepError(str(e)) from None
    if not names:
        raise SweepError(
            "--monte-carlo needs a covariance: give --params OVERLAY.yaml with a covariance: section "
            "(written by rotochute fit --out or rotochute calibrate --out)"
        )
    if n < 1:
        raise SweepError(f"--monte-carlo N must be >= 1, got {n}")
    for name in names:
        check_name(model, name, "covariance")
    mean = np.array([_si_value(model, k) for k in names])
    draws = np.random.default_rng(seed).multivariate_normal(mean, cov, size=n, method="eigh")
    to_input = np.array([_si_per_input_unit(model.params, k) for k in names])
    return names, cov, [dict(zip(names, (row / to_input).tolist())) for row in draws]


def _si_value(model: Model, name: str) -> float:
    if name.startswith("effects."):
        _, eff, par = name.split(".", 2)
        return float(next(e for e in model.effects if e.name == eff).p[par])
    return get_param(model.params, name)


def _si_per_input_unit(P: Params, name: str) -> float:
    """Factor from a run input's unit to SI: the parameter file's unit; effect parameters are SI already."""
    if name.startswith("effects."):
        return 1.0
    return UNITS[P.entry(split_key(name)[0]).unit]


def plan(grid_points: Sequence[Mapping[str, float]], draws: Sequence[Mapping[str, float]] = ()) -> list[dict[str, Any]]:
    """The runs: each grid point once, or with draws each grid point x each draw; ``run`` (and ``draw``) numbered."""
    runs: list[dict[str, Any]] = []
    for point in grid_points or [{}]:
        for k, draw in enumerate(draws or [None]):
            r: dict[str, Any] = {"run": len(runs)}
            if draw is not None:
                r["draw"] = k
                r.update(draw)
            r.update(point)  # a varied name wins over a drawn one
            runs.append(r)
    return runs


def _set_params(P: Params, values: Mapping[str, float], where: str) -> None:
    """Set ``section.key`` / ``section.key[i]`` to values in the unit of its file (as --set), in place."""
    for key, v in values.items():
        set_in_file_unit(P, key, float(v), where)


def configure(model: Model, inputs: Mapping[str, Any]) -> tuple[Model, dict[str, float]]:
    """The model and command settings of one run: ``model`` with the run's parameter inputs applied."""
    settings = default_settings(model)
    settings.update({k: float(v) for k, v in inputs.items() if k in SETTINGS})
    params = {k: v for k, v in inputs.items() if "." in k and not k.startswith("effects.")}
    effect_vals: dict[str, dict[str, float]] = {}
    for k, v in inputs.items():
        if k.startswith("effects."):
            _, eff, par = k.split(".", 2)
            effect_vals.setdefault(eff, {})[par] = float(v)
    if not params and not effect_vals:
        return model, settings
    P = model.params.copy()
    _set_params(P, params, f"run {inputs.get('run', '')}".strip())
    P.effects = {}  # already in model.effects; Model() would put the overlay's values back over the inputs
    effects = [type(e)(**{**e.p, **effect_vals.get(e.name, {})}) for e in model.effects]
    return Model(P, effects), settings


def hop(model: Model, settings: Mapping[str, float], record_dt: float = 0.002) -> dict[str, Any]:
    """One run's outputs: apex (m), range to the first touchdown (m), landing point (world X, Y, m), charge (mAh)."""
    rotor = settings["rpm"] * RPM
    psi = float(np.radians(settings["psi_im_deg"]))
    width = settings["pulse_s"]
    h0 = settings["drop_altitude_m"]
    init = InitialCondition(altitude=h0, psi_im=psi) if h0 > 0 else None
    fall = scen(model, "hop_t_end") - scen(model, "hop_pulse_width")  # time after the pulse to come down
    t_end = max(float(scen(model, "hop_t_end")), width + fall)
    for _ in range(MAX_EXTENSIONS + 1):
        m, tr = run_hop(model, rotor, psi, width, t_end, record_dt=record_dt, init=init)
        lifted = bool(h0 > 0 or np.any(tr.col("n_contact") == 0))
        landed = bool(np.isfinite(m["dist_touchdown"]))
        if landed or not lifted or "diverged" in tr.meta:
            break
        t_end *= 2.0
    error = ""
    if "diverged" in tr.meta:
        error = f"the integration diverged {tr.meta['diverged']}"
    elif lifted and not landed:
        error = f"still in the air at {t_end:g} s"
    xy_end = tr.pos_I[-1, :2] - tr.pos_I[0, :2]
    x_l, y_l = (m["x_touchdown"], m["y_touchdown"]) if landed else (xy_end[0], xy_end[1])
    return {
        "apex_m": m["max_altitude"],
        "apex_time_s": m["apex_time"],
        "range_m": m["dist_touchdown"] if landed else (float(np.hypot(*xy_end)) if not lifted else float("nan")),
        "land_x_m": float(x_l),
        "land_y_m": float(-y_l),  # world Y = -paper y (docs/CONVENTIONS.md)
        "touchdown_time_s": m["touchdown_time"],
        "charge_mAh": m["charge"] / UNITS["mAh"],
        "peak_rotor_rpm": m["peak_rotor_speed"] / RPM,
        "lifted_off": lifted,
        "landed": landed,
        "t_end_s": t_end,
        "error": error,
    }


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return "local"


def run_one(model: Model, inputs: Mapping[str, Any], record_dt: float = 0.002) -> dict[str, Any]:
    """One table row: the run's inputs and outputs; an impossible input gives a row with its error, not an exception."""
    t0 = time.perf_counter()
    row: dict[str, Any] = dict(inputs)
    try:
        m, settings = configure(model, inputs)
        row.update({k: v for k, v in settings.items() if k not in row})
        row.update(hop(m, settings, record_dt))
    except UserError as exc:  # the same input fails the same way anywhere: no retry
        row.update(failed_outputs(str(exc)))
    row["seconds"] = time.perf_counter() - t0
    row["worker"] = _worker_name()
    return row


def failed_outputs(error: str) -> dict[str, Any]:
    """The output columns of a run that gave no result."""
    out: dict[str, Any] = {k: float("nan") for k in OUTPUTS}
    out.update(lifted_off=False, landed=False, worker="", error=error)
    return out


def _identity(x: Any) -> Any:
    return x


def run_sweep(
    client: Any,
    model: Model,
    runs: Sequence[Mapping[str, Any]],
    record_dt: float = 0.002,
    progress: bool = True,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Every run on the Dask cluster of ``client`` (a progress bar on stderr); the rows in run order.

    The model goes to the cluster once as a task (recomputed if the worker holding it is lost);
    each run is a task with two retries; a run that still fails is a row with the error.
    """
    from distributed import as_completed
    from tqdm import tqdm

    tag = uuid.uuid4().hex[:8]
    model_f = client.submit(_identity, model, key=f"rotochute-model-{tag}", pure=False)
    futures = {
        client.submit(run_one, model_f, dict(r), record_dt, key=f"rotochute-hop-{tag}-{r['run']}", retries=2): r
        for r in runs
    }
    rows: dict[int, dict[str, Any]] = {}
    bar = tqdm(total=len(futures), unit="run", desc="sweep", file=sys.stderr, disable=not progress, smoothing=0.1)
    try:
        for fut in as_completed(futures):
            r = futures[fut]
            try:
                row = fut.result()
            except Exception as exc:  # retries used up (a task that kills workers, a lost cluster): this run only
                row = {**r, **failed_outputs(f"{type(exc).__name__}: {exc}".strip())}
            rows[int(r["run"])] = row
            bar.update(1)
            if row.get("error"):
                bar.set_postfix_str(f"failed {sum(1 for x in rows.values() if x.get('error'))}")
            if on_row is not None:
                on_row(row)
    finally:
        bar.close()
        client.cancel(list(futures) + [model_f])
    return [rows[int(r["run"])] for r in runs]


def landing_ellipse(x: np.ndarray, y: np.ndarray) -> dict[str, Any]:
    """The 95 % ellipse of landing points (m) of a 2-D normal fitted to them: center, semi-axes, angle (deg from X)."""
    pts = np.column_stack([x, y])
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) < 2:
        return {"n": len(pts), "center_m": pts.mean(axis=0).tolist() if len(pts) else None}
    c = np.cov(pts.T)
    w, v = np.linalg.eigh(c)  # ascending
    w = np.clip(w, 0.0, None)
    major = v[:, 1]
    return {
        "n": len(pts),
        "center_m": pts.mean(axis=0).tolist(),
        "cov_m2": c.tolist(),
        "semi_axes_m": [float(np.sqrt(CHI2_95_2DOF * w[1])), float(np.sqrt(CHI2_95_2DOF * w[0]))],
        "angle_deg": float(np.degrees(np.arctan2(major[1], major[0]))),
    }


def spread(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Mean and standard deviation of apex, range and charge over the runs that gave a result, and the landing ellipse."""
    ok = [r for r in rows if not r.get("error")]
    out: dict[str, Any] = {"n": len(ok)}
    for k in ("apex_m", "range_m", "charge_mAh"):
        v = np.array([r[k] for r in ok], dtype=float)
        v = v[np.isfinite(v)]
        out[k] = {"mean": float(v.mean()) if v.size else None, "std": float(v.std(ddof=1)) if v.size > 1 else 0.0}
    out["landing_ellipse_95"] = landing_ellipse(
        np.array([r["land_x_m"] for r in ok], dtype=float), np.array([r["land_y_m"] for r in ok], dtype=float)
    )
    return out
