"""The plan: rank the menu's feasible flights, say why the winner separates, write its commands and figure."""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rotochute_sim.analysis.parallel import default_workers, parallel_map
from rotochute_sim.analysis.plan.competitors import Misfit
from rotochute_sim.analysis.plan.design import effect_name, fisher, interval_shrink, step_of, with_values
from rotochute_sim.analysis.plan.discriminate import information as observed_information
from rotochute_sim.analysis.plan.discriminate import observed, sample_weights, separation, upper_bound
from rotochute_sim.analysis.plan.menu import Flight, Room
from rotochute_sim.analysis.plan.predict import (
    chaos_floor,
    landing_restarts,
    phases,
    predict,
    predict_restarted,
    settle,
)
from rotochute_sim.errors import UserError
from rotochute_sim.model import dynamics as dyn
from rotochute_sim.model.frames import T_IB
from rotochute_sim.model.params import Params, get_param, range_of
from rotochute_sim.model.simulator import Simulator
from rotochute_sim.model.vehicle import Model

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd
    from matplotlib.figure import Figure


class PlanError(UserError):
    """A plan cannot be made (no competitors, no feasible flight, a bad option)."""


@dataclass
class Limits:
    """The lab's limits on one flight and what it records (SI except charge in mAh and tilt in deg).

    ``rotor``: the rotor speed is evidence besides the markers (the flown trials measure it and
    diagnose judges it: competitors.judges_rotor_speed), with noise ``rotor_noise`` (rad/s).
    """

    room: Room
    ceiling_margin: float
    wall_margin: float
    charge_mAh: float
    tilt_deg: float
    noise: float
    chaos_roll: float
    record_dt: float
    rotor_noise: float = 0.0
    rotor: bool = False

    @classmethod
    def from_params(cls, P: Params, room: str | None = None, rotor: bool = False) -> Limits:
        """From params/plan.yaml (and --room LxWxH); ``rotor``: the rotor speed is recorded and judged too."""
        g = P.get
        return cls(
            Room.from_params(P, room),
            float(g("plan.ceiling_margin")),
            float(g("plan.wall_margin")),
            float(g("plan.charge_per_flight")) / 3.6,
            math.degrees(float(g("plan.tip_over_deg"))),
            float(g("plan.marker_noise")),
            float(g("plan.chaos_roll")),
            float(g("plan.record_dt")),
            float(g("plan.rotor_speed_noise")),
            bool(rotor),
        )


@dataclass
class Scored:
    """One feasible flight of the menu with its score."""

    flight: Flight
    score: float
    separation_mm: float = 0.0
    rotor_rpm: float | None = None  # the predicted rotor speeds' largest difference above its floor (None: not judged)
    shrink: float = 1.0
    why: str = ""
    predictions: dict[str, Any] = field(default_factory=dict, repr=False)

    def to_dict(self) -> dict[str, Any]:
        """The flight's entry of --json."""
        c = self.flight.commands
        return {
            "kind": self.flight.kind,
            "settings": self.flight.settings_display(),
            "commands": [
                {
                    "time_s": round(float(t), 4),
                    "rotor_speed_cmd_rpm": round(float(w) * 30 / math.pi, 1),
                    "servo_cmd_deg": round(float(np.degrees(p)) % 360.0, 1),
                }
                for t, w, p in zip(c.time_s, c.rotor, c.psi)
            ],
            "init": None
            if self.flight.init is None
            else {
                "altitude_m": self.flight.init.altitude,
                "roll_deg": round(math.degrees(self.flight.init.roll), 3),
                "pitch_deg": round(math.degrees(self.flight.init.pitch), 3),
            },
            "duration_s": round(float(self.flight.duration), 3),
            "score": float(f"{self.score:.4g}"),
            "predicted_separation_mm": round(self.separation_mm, 2),
            "predicted_rotor_separation_rpm": None if self.rotor_rpm is None else round(self.rotor_rpm, 1),
            "interval_shrink": round(self.shrink, 4),
            "why": self.why,
        }


@dataclass
class PlanResult:
    """The ranked flights (best first) and what they were ranked for."""

    mode: str  # "discriminate" or "parameters"
    between: list[str]
    ranked: list[Scored]
    infeasible: int
    menu_size: int
    seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """The --json document."""
        trials = [s.to_dict() for s in self.ranked]
        identify = self.mode == "parameters"
        for t in trials if identify else ():  # no two predictions to part: the interval shrink is the measure
            t["predicted_separation_mm"] = None
        return {
            "mode": self.mode,
            ("identify" if identify else "between"): self.between,
            "menu": self.menu_size,
            "infeasible": self.infeasible,
            "trials": trials,
            "seconds": round(self.seconds, 1),
        }

    def to_dataframe(self) -> pd.DataFrame:
        """A pandas DataFrame: one row per ranked flight (rank, kind, settings in rpm/s/deg/m, score, separation mm,
        rotor separation rpm, interval shrink, why)."""
        from rotochute_sim.analysis.tables import plan_frame

        return plan_frame(self)

    def plot(self) -> Figure:
        """A matplotlib Figure: the best flight's competing predictions (altitude, ground track, how far the markers
        part against the floor, the rotor speeds where judged); for constants, each ranked flight's interval shrink."""
        from rotochute_sim.analysis.plots import plan_figure

        return plan_figure(self)

    def summary(self) -> str:
        """The text `rotochute plan` prints."""
        if not self.ranked:
            return "no feasible flight in the menu"
        best = self.ranked[0]
        disc = self.mode == "discriminate"
        what = f"telling apart {' and '.join(self.between)}" if disc else f"identifying {', '.join(self.between)}"
        lines = [
            f"Fly next: {best.flight.describe()}.",
            f"  {best.why}",
            f"  ({what}; {self.menu_size} flights on the menu, {self.infeasible} infeasible, {self.seconds:.0f} s)",
            "",
            f"{'rank':>4}  {'score':>9}  " + (f"{'separation mm':>13}" if disc else f"{'interval x':>10}") + "  flight",
        ]
        for i, s in enumerate(self.ranked, 1):
            col = f"{s.separation_mm:13.1f}" if disc else f"{s.shrink:10.2f}"
            lines.append(f"{i:>4}  {s.score:9.3g}  {col}  {s.flight.describe()}")
        return "\n".join(lines)


def _chunks(seq: Sequence[Any], n: int) -> list[list[Any]]:
    k = max(1, math.ceil(len(seq) / n))
    return [list(seq[i : i + k]) for i in range(0, len(seq), k)]


def _loads(model: Model, tr, idx: np.ndarray) -> np.ndarray:
    """Total force (N, inertial) the model gives at the recorded states idx of a trajectory."""
    sim = Simulator(model, settle=False)
    out = np.zeros((len(idx), 3))
    f0 = dyn.OUT["F_x"]
    for j, k in enumerate(idx):
        x = np.zeros(model.n_states)
        x[: dyn.N_RIGID] = tr.x[k, : dyn.N_RIGID]
        sim.set_state(x, tr.a[k].copy(), float(tr.t[k]))
        sim.set_commands(float(tr.rotor_cmd[k]), float(tr.psi_cmd[k]))
        o = sim.diagnostics()
        out[j] = T_IB(tr.x[k, 3:6]) @ o[f0 : f0 + 3]
    return out


def _why(names: Sequence[str], models: Sequence[Model], base: Model, pa, sep, floor=None) -> str:
    """In words: where the two explanations part, how the vehicle flies there, and how their loads differ."""
    tr = pa.trajectory
    t0, t1 = sep.window
    sel = np.flatnonzero((tr.t >= t0) & (tr.t <= t1))
    if len(sel) == 0:
        return "the explanations predict the same flight"
    vz = -(np.einsum("nij,nj->ni", T_IB(tr.euler[sel]), tr.vel_B[sel]))[:, 2]  # world up
    powered = float(np.mean(tr.rotor_cmd[sel] > 0))
    touching = float(np.mean(tr.col("n_contact")[sel] > 0))
    if touching > 0.5:
        how = "on the ground and landing"
    elif powered > 0.5:
        how = f"climbing at {np.mean(vz):.1f} m/s" if np.mean(vz) > 0.2 else "in powered flight"
    else:
        how = f"falling at {-np.mean(vz):.1f} m/s" if np.mean(vz) < -0.2 else "coasting near the apex"
    text = (
        f"{how} for {t1 - t0:.2f} s (t = {t0:.2f}-{t1:.2f} s) the predicted markers part by up to "
        f"{sep.separation_mm:.1f} mm against "
        + (
            f"a floor of {np.median(floor[sel[sel < len(floor)]]) * 1e3:.0f} mm there (noise, landing chaos, misfit, "
            "uncertain constants)"
            if floor is not None and len(floor) and np.any(sel < len(floor))
            else "0.5 mm noise"
        )
    )
    if sep.rotor_rpm is not None and round(sep.rotor_rpm) > 0:
        text += f", and the rotor speeds by up to {sep.rotor_rpm:.0f} rpm above their floor"
    elif sep.rotor_rpm is not None:
        text += "; their rotor speeds stay within their floor"
    pick = sel[:: max(1, len(sel) // 25)]
    try:
        f_base = _loads(base, tr, pick)
        d = [np.linalg.norm(_loads(m, tr, pick) - f_base, axis=1).mean() for m in models]
    except Exception:  # the words are a courtesy: never fail a plan for them
        return text
    if min(d) > 0:
        big = int(np.argmax(d))
        text += f"; there the {names[big]} term is {d[big] / d[1 - big]:.1f}x the {names[1 - big]} term's change"
    return text


#: a candidate's parameters are varied by this fraction of their fitted value for its sensitivities (forward)
REL_STEP = 0.05
#: ... an uncertain constant by this fraction of its plausible range (params/*.yaml ``range``)
RANGE_STEP = 0.02


@dataclass
class Refit:
    """What refitting an explanation takes: its name, fitted values (SI) and the flown trials' information on them."""

    name: str
    values: dict[str, float]
    info: np.ndarray | None = None  # p x p, weighted as the discrimination score

    def steps(self, model: Model) -> list[tuple[Model, float]]:
        """The explanation with each of its values stepped, and the step (SI)."""
        from rotochute_sim.analysis.plan.competitors import is_parameter, varied

        prefix = "" if is_parameter(model, self.name) else effect_name(model, self.name) + "."  # effect.param
        out = []
        for key, v in self.values.items():
            h = step_of(model, prefix + key, v, REL_STEP)
            out.append((varied(model, self.name, {**self.values, key: v + h}), h))
        return out


@dataclass
class Nuisance:
    """The model's uncertain constants that neither explanation is about (calibrate's set): their covariance (SI)
    after the flown trials, from a prior of their plausible ranges (range = +-2 sigma)."""

    keys: list[str]
    cov: np.ndarray

    def steps(self, model: Model) -> list[tuple[Model, float]]:
        """The model with each constant stepped by RANGE_STEP of its range, and the step (SI)."""
        out = []
        for k in self.keys:
            lo, hi = range_of(model.params, k)
            h = RANGE_STEP * (hi - lo)
            out.append((with_values(model, {k: get_param(model.params, k) + h}), h))
        return out


def nuisance_keys(model: Model, names: Sequence[str]) -> list[str]:
    """calibrate's uncertain constants with a plausible range, less the competing candidates themselves."""
    from rotochute_sim.analysis.calibrate import DEFAULT_FREE

    return [k for k in DEFAULT_FREE if k not in names and range_of(model.params, k) is not None]


def _sensitivity(steps: Sequence[tuple[Model, float]], f: Flight, ref, starts, track, lim: Limits) -> np.ndarray:
    """d(observed)/d(value) (N, K, p) of the stepped models on one flight, restarted as ``track`` was (K: the weighted
    markers and, with lim.rotor, the rotor speed)."""
    base = observed(track, lim.rotor)
    cols = []
    for m_h, h in steps:
        other = predict_restarted(m_h, f, ref, starts, lim.record_dt)
        n = min(len(base), len(other.t))
        col = np.zeros_like(base)
        col[:n] = (observed(other, lim.rotor)[:n] - base[:n]) / h
        cols.append(col)
    return np.stack(cols, axis=-1) if cols else np.zeros((*base.shape, 0))


def _floor(model: Model, f: Flight, pa, starts, lim: Limits, misfit: Misfit | None) -> np.ndarray:
    """Landing chaos and, with ``misfit``, what the explanations miss the flown trials by in each sample's regime
    (m, per sample)."""
    floor = chaos_floor(model, f, pa, lim.chaos_roll, lim.record_dt, starts)
    if misfit is not None and misfit.table:
        level = misfit.at(pa.trajectory.rotor_cmd, phases(model, pa))[: len(floor)]
        edges = [0, *starts, len(level)]
        for i0, i1 in zip(edges[:-1], edges[1:]):  # a position error made in one regime stays until a restart
            level[i0:i1] = np.maximum.accumulate(level[i0:i1]) if i1 > i0 else level[i0:i1]
        floor = np.hypot(floor, level)
    return floor


def _rotor_floor(model: Model, pa, lim: Limits, misfit: Misfit | None) -> np.ndarray | None:
    """The rotor speed's floor (rad/s, per sample; None unless lim.rotor): its noise and, with ``misfit``, what the
    explanations miss the flown trials' rotor speed by in each sample's regime. No landing chaos: the rotor follows
    its commands, not the bounce (a motor error does not carry over either: the rotor speed is measured anew)."""
    if not lim.rotor:
        return None
    floor = np.full(len(pa.t), lim.rotor_noise)
    if misfit is not None and misfit.rotor:
        floor = np.hypot(floor, misfit.at(pa.trajectory.rotor_cmd, phases(model, pa), rotor_speed=True))
    return floor


def flown_information(
    model: Model, steps: Sequence[tuple[Model, float]], flights: Sequence[Flight], lim: Limits, misfit=None
) -> np.ndarray:
    """The information (p x p) the flown trials hold on the stepped values, weighted as the discrimination."""
    F = np.zeros((len(steps), len(steps)))
    for f in flights:
        p = predict(model, f, record_dt=lim.record_dt)
        starts = landing_restarts(model, p)
        floor = _floor(model, f, p, starts, lim, misfit)
        J = _sensitivity(steps, f, p, starts, p, lim)
        F += observed_information(J, sample_weights(floor[: len(J)], lim.noise, _rotor_floor(model, p, lim, misfit)))
    return F


def prior_information(model: Model, keys: Sequence[str]) -> np.ndarray:
    """What is known of ``keys`` before any flight (p x p, per SI unit^2): each constant's plausible range in params/
    as +-2 sigma, 4 / (hi - lo)^2; nothing (0) for one without a range (an effect's parameter)."""
    from rotochute_sim.analysis.plan.design import effect_key

    out = []
    for k in keys:
        rng = None if effect_key(model, k) is not None else range_of(model.params, k)
        out.append(4.0 / (rng[1] - rng[0]) ** 2 if rng is not None and rng[1] > rng[0] else 0.0)
    return np.diag(out)


def nuisance(model: Model, keys: Sequence[str], flights: Sequence[Flight], lim: Limits, misfit=None) -> Nuisance:
    """The covariance of the uncertain constants ``keys`` after the flown trials (prior: their ranges as +-2 sigma)."""
    keys = list(keys)
    if not keys:
        return Nuisance([], np.zeros((0, 0)))
    prior = prior_information(model, keys)
    F0 = flown_information(model, Nuisance(keys, np.zeros((0, 0))).steps(model), flights, lim, misfit)
    return Nuisance(keys, np.linalg.inv(F0 + prior))


def discriminate(
    models: Sequence[Model],
    refits: Sequence[Refit] | None,
    f: Flight,
    lim: Limits,
    misfit: Misfit | None = None,
    nuis: Nuisance | None = None,
    bound: bool = False,
):
    """One flight: (Separation, prediction a, prediction b, floor m, rotor floor rad/s or None) or the reason it is
    infeasible (str); with ``bound`` only (upper bound of the score, separation mm): the cheap first pass, without
    nuisance and refits.

    The second explanation is judged as diagnose's replay judges a model on a recorded trial, were
    the first one's prediction the record: restarted just before each landing from that state.
    The floor is the landing chaos; with ``misfit`` (m per regime, competitors.misfit) also what the
    explanations still miss the flown trials by in each sample's regime (phase, rotor on or off); with ``nuis`` also the
    spread the model's uncertain constants leave in the prediction (Box and Hill's predictive
    variance): a flight that parts the explanations only where the thrust curve, say, is not
    known yet (another rotor speed) cannot tell them apart. With lim.rotor the rotor speeds are compared too,
    against their own floor (_rotor_floor, the constants' spread in it added likewise).
    """
    pa = predict(models[0], f, record_dt=lim.record_dt)
    why_not = pa.feasible(lim.room, lim.ceiling_margin, lim.wall_margin, lim.charge_mAh, lim.tilt_deg)
    if why_not:
        return why_not
    pb = predict(models[1], f, record_dt=lim.record_dt)
    why_not = pb.feasible(lim.room, lim.ceiling_margin, lim.wall_margin, lim.charge_mAh, lim.tilt_deg)
    if why_not:
        return why_not
    starts = landing_restarts(models[0], pa)
    tb = predict_restarted(models[1], f, pa, starts, lim.record_dt) if starts else pb
    floor = _floor(models[0], f, pa, starts, lim, misfit)
    rotor_floor = _rotor_floor(models[0], pa, lim, misfit)
    if bound:
        return (
            upper_bound(pa, tb, floor, lim.noise, rotor_floor),
            separation(pa, tb, floor, lim.noise, rotor_floor=rotor_floor).separation_mm,
        )
    if nuis is not None and nuis.keys:
        J = _sensitivity(nuis.steps(models[0]), f, pa, starts, pa, lim)
        k = J.shape[1] - 1 if lim.rotor else J.shape[1]  # the marker components; the rotor speed's last
        spread = np.einsum("nkp,pq,nkq->n", J[:, :k], nuis.cov, J[:, :k])
        floor = np.sqrt(floor[: len(spread)] ** 2 + np.maximum(spread, 0.0))
        if rotor_floor is not None:
            spread_r = np.einsum("np,pq,nq->n", J[:, k], nuis.cov, J[:, k])
            rotor_floor = np.sqrt(rotor_floor[: len(spread_r)] ** 2 + np.maximum(spread_r, 0.0))
    refit = None
    if refits is not None:
        refit = tuple(
            (_sensitivity(rf.steps(m), f, pa, starts, tr, lim), rf.info) for m, rf, tr in zip(models, refits, (pa, tb))
        )
    return separation(pa, tb, floor, lim.noise, refit, rotor_floor), pa, pb, floor, rotor_floor


def _score_discrimination(job: tuple) -> list[tuple]:
    """Worker: (competitors, refits, flights, limits, misfit, nuisance, bound) -> per flight (score or its upper
    bound, separation mm, infeasible reason)."""
    models, refits, flights, lim, misfit, nuis, bound = job
    out = []
    for f in flights:
        r = discriminate(models, refits, f, lim, misfit, nuis, bound)
        if isinstance(r, str):
            out.append((0.0, 0.0, r))
        elif bound:
            out.append((r[0], r[1], ""))
        else:
            out.append((r[0].score, r[0].separation_mm, ""))
    return out


def plan_discrimination(
    names: Sequence[str],
    models: Sequence[Model],
    base: Model,
    menu: Sequence[Flight],
    limits: Limits,
    budget: int = 5,
    workers: int | None = None,
    progress: bool = True,
    values: Sequence[dict[str, float]] | None = None,
    flown: Sequence[Flight] = (),
    misfit: Misfit | None = None,
    uncertain: Sequence[str] | None = None,
) -> PlanResult:
    """Rank the menu by how surely each flight tells the two competing models apart (Box and Hill).

    ``values``: each model's fitted candidate values (SI; names[i] a parameter section.key or an
    effect), and ``flown`` the trials they were fitted to: the score is then what is left once
    both are refitted with the new flight in (discriminate.separation). ``misfit`` (m per regime,
    competitors.misfit): what the fitted explanations still miss the flown trials by, added to the floor.
    ``uncertain``: the model's constants whose spread after the flown trials is added to it too
    (default with ``flown``: calibrate's set less the candidates, nuisance_keys).
    """
    import time

    if len(models) != 2:
        raise PlanError(f"model discrimination needs two competing explanations, got {len(models)}")
    t0 = time.time()
    n = workers or default_workers()
    if progress:
        print(f"rotochute plan: {len(menu)} flights x 2 explanations on {n} worker(s) ...", file=sys.stderr)
    psis = {float(f.settings["psi_im"]) for f in menu if f.init is None}
    for m in models:
        settle(m, psis)  # once here, not in every worker
    refits = None
    if values is not None:
        refits = [Refit(nm, dict(v)) for nm, v in zip(names, values)]
        for m, rf in zip(models, refits):
            rf.info = flown_information(m, rf.steps(m), flown, limits, misfit)
    if uncertain is None:
        uncertain = nuisance_keys(base, names[:1]) if flown else []  # the spread of the first explanation
    nuis = nuisance(models[0], uncertain, flown, limits, misfit) if uncertain else None

    def run(flights: Sequence[Flight], bound: bool) -> list[tuple]:
        jobs = [(list(models), refits, c, limits, misfit, nuis, bound) for c in _chunks(flights, 4 * n)]
        return [r for part in parallel_map(_score_discrimination, jobs, workers=n) for r in part]

    # cheap first: feasibility and a bound on the score (no nuisance spread, no refits) for every flight; then the
    # full score in the order of the bound, until no bound left can reach the budget's best
    first = run(menu, True)
    infeasible = sum(1 for r in first if r[2])
    order = sorted((i for i, r in enumerate(first) if not r[2]), key=lambda i: -first[i][0])
    if not order:
        raise PlanError(f"none of the {len(menu)} flights of the menu is feasible in this room ({first[0][2]}, ...)")
    scored: list[Scored] = []
    k, batch = 0, 4 * n
    while k < len(order):
        best = sorted((s.score for s in scored), reverse=True)
        if len(best) >= budget and first[order[k]][0] <= best[budget - 1]:
            break
        part = [menu[i] for i in order[k : k + batch]]
        scored += [Scored(f, r[0], r[1]) for f, r in zip(part, run(part, False))]
        k += batch
    if progress:
        print(f"rotochute plan: {len(scored)} of {len(order)} feasible flights scored in full", file=sys.stderr)
    scored.sort(key=lambda s: -s.score)
    ranked = scored[: max(1, budget)]
    for s in ranked:  # predictions and words for the few that are shown
        sep, pa, pb, floor, rotor_floor = discriminate(models, refits, s.flight, limits, misfit, nuis)
        s.rotor_rpm = sep.rotor_rpm
        s.predictions = {names[0]: pa, names[1]: pb, "floor": floor, "rotor_floor": rotor_floor}
        s.why = _why(names, models, base, pa, sep, floor)
    return PlanResult("discriminate", list(names), ranked, infeasible, len(menu), time.time() - t0)


def _score_parameters(job: tuple) -> list[tuple]:
    """Worker: (model, keys, flights, limits) -> per flight (Fisher matrix or None, infeasible reason)."""
    model, keys, flights, lim = job
    out = []
    for f in flights:
        pa = predict(model, f, record_dt=lim.record_dt)
        why_not = pa.feasible(lim.room, lim.ceiling_margin, lim.wall_margin, lim.charge_mAh, lim.tilt_deg)
        if why_not:
            out.append((None, why_not))
            continue
        out.append(
            (
                fisher(
                    model,
                    f,
                    keys,
                    lim.noise,
                    lim.chaos_roll,
                    lim.record_dt,
                    rotor_noise=lim.rotor_noise if lim.rotor else None,
                ),
                "",
            )
        )
    return out


def information(
    model: Model, keys: Sequence[str], flights: Sequence[Flight], limits: Limits, workers: int | None = None
) -> list[np.ndarray | None]:
    """Fisher information of each flight for the parameters ``keys`` (None where infeasible)."""
    n = workers or default_workers()
    settle(model, {float(f.settings["psi_im"]) for f in flights if f.init is None})
    chunks = _chunks(flights, 4 * n)
    parts = parallel_map(_score_parameters, [(model, list(keys), c, limits) for c in chunks], workers=n)
    return [r[0] for part in parts for r in part]


def _percent(x: float) -> str:
    """A share in percent with two significant digits below 10 % ("0.31 %", "4.2 %", "33 %")."""
    return f"{100 * x:.2g} %" if x < 0.1 else f"{100 * x:.0f} %"


def plan_parameters(
    keys: Sequence[str],
    model: Model,
    F0: np.ndarray,
    menu: Sequence[Flight],
    limits: Limits,
    budget: int = 5,
    workers: int | None = None,
    progress: bool = True,
) -> PlanResult:
    """Rank the menu by how much each flight shrinks the joint interval of ``keys`` given the flown trials'
    information F0 and the constants' plausible ranges (prior_information; D-optimal)."""
    import time

    t0 = time.time()
    F0 = np.asarray(F0, dtype=float) + prior_information(model, keys)
    if progress:
        print(f"rotochute plan: {len(menu)} flights, sensitivities of {', '.join(keys)} ...", file=sys.stderr)
    infos = information(model, keys, menu, limits, workers)
    # the score is 1/2 log det(F0 + F) less 1/2 log det F0: -log of the shrink where F0 is regular, and still a
    # ranking where it is not (nothing flown identifies the keys yet: every shrink is then 0)
    s0, ld0 = np.linalg.slogdet(F0)
    ld0 = ld0 if s0 > 0 else 0.0
    scored = []
    for f, F in zip(menu, infos):
        if F is None:
            continue
        s1, ld1 = np.linalg.slogdet(F0 + F)
        gain = 0.5 * (ld1 - ld0) if s1 > 0 else -math.inf
        scored.append(Scored(f, score=gain, shrink=interval_shrink(F0, F)))
    if not scored:
        raise PlanError(f"none of the {len(menu)} flights of the menu is feasible in this room")
    scored.sort(key=lambda s: -s.score)
    ranked = scored[: max(1, budget)]
    for s in ranked:
        s.why = (
            f"it shrinks the joint 95 % interval of {', '.join(keys)} to {_percent(s.shrink)} of what the flown trials and "
            "the constants' plausible ranges give"
        )
    return PlanResult("parameters", list(keys), ranked, len(menu) - len(scored), len(menu), time.time() - t0)


def write_plan(result: PlanResult, out_dir: str | Path) -> dict[str, Path]:
    """The winner's commands.csv, plan.json and a figure (plots.plan_figure): of the competing predictions over the
    winner (predictions.png), or, for constants, of the ranked flights' interval shrink (interval_shrink.png)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"json": out / "plan.json"}
    paths["json"].write_text(json.dumps(result.to_dict(), indent=1))
    if not result.ranked:
        return paths
    best = result.ranked[0]
    paths["commands"] = best.flight.write_commands(out / "commands.csv")
    from rotochute_sim.analysis.plots import plan_figure

    fig = plan_figure(result)
    paths["figure"] = out / ("predictions.png" if best.predictions else "interval_shrink.png")
    fig.savefig(paths["figure"], dpi=110)
    fig.savefig(paths["figure"].with_suffix(".svg"))
    return paths
