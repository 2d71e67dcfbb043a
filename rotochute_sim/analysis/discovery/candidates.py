"""Candidate loads: what an explanation may be made of.

A candidate is a named, bounded set of values that changes the model: a physical effect
(the library's, or a user's ``file.py:Class``) with its parameters, or one of the model's
own constants (``section.key`` or ``section.key[i]``). Each knows its bounds (a constant's
``range`` in params/*.yaml, else the physical checks around it; an effect's ``bounds`` if it
declares them), its scale (an effect's ``typical`` size, a constant's value), the values at
which it changes nothing, and how to apply values to a model (``build``).

For the equation-error shortlist, ``load_columns`` gives each candidate's loads per unit of
its parameters along the measured motion: d(model loads)/d(theta), (N,6,p) per trial, force
inertial (N), moment body (N m), through the needed loads' kernel.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rotochute_sim.analysis import residuals as R
from rotochute_sim.errors import ModelDiverged, UserError
from rotochute_sim.model.params import CHECKS, range_of
from rotochute_sim.model.vehicle import Model

#: the model's own numbers that discovery may re-estimate (SI, ``section.key[i]`` for a component)
PARAMETERS = (
    "vehicle.mass",
    "vehicle.cg_F[0]",
    "vehicle.cg_F[1]",
    "vehicle.cg_F[2]",
    "vehicle.inertia_diag[0]",
    "vehicle.inertia_diag[1]",
    "vehicle.inertia_diag[2]",
    "vehicle.cd_powered",
    "vehicle.cd_unpowered",
    "vehicle.cp_wl_powered",
    "vehicle.cp_wl_unpowered",
    "vehicle.rotor_lag_tau",
    "contact.k1n",
    "contact.c1n",
    "contact.mu",
    "rotor.thrust_lin",
    "rotor.thrust_quad",
    "rotor.motor_tau_up",
    "rotor.motor_tau_down",
    "rotor.motor_inv_accel",
)

#: constants that change the actuator states (rotor speed) the model's replay gives
ACTUATOR_PARAMETERS = ("rotor.motor_tau_up", "rotor.motor_tau_down", "rotor.motor_inv_accel")
#: constants that are only wrong together: one candidate each, its members refitted jointly (a thrust curve of
#: another form moves both its coefficients; a motor of another kind both its time constants; re-estimated one
#: at a time either makes the error worse; a spin-up that starts slow and ends fast needs a quicker lag under a
#: current limit, each alone moves the spin-up the wrong way at one end)
GROUPS = (
    ("rotor.thrust_lin", "rotor.thrust_quad"),
    ("rotor.motor_tau_up", "rotor.motor_tau_down"),
    ("rotor.motor_tau_up", "rotor.motor_inv_accel"),
)
#: a constant without a ``range`` in params/ may move this share of its value either way
DEFAULT_REL_RANGE = 0.5


@dataclass
class Candidate:
    """One candidate: name, kind (effect|parameter), parameter names, bounds and scale (SI), neutral values."""

    name: str
    kind: str
    params: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    scale: np.ndarray
    neutral: np.ndarray  # values at which the model is unchanged
    effect: type | None = None
    equation: str = ""
    units: dict[str, str] = field(default_factory=dict)
    range_reason: str = ""

    def labels(self) -> list[str]:
        """Names of the values as printed: the key of a parameter, name.param of an effect."""
        return list(self.params) if self.kind == "parameter" else [f"{self.name}.{p}" for p in self.params]

    @property
    def physical(self) -> bool:
        """An effect (missing physics) rather than a constant."""
        return self.kind == "effect"

    def typical(self) -> np.ndarray | None:
        """Its typical values (SI) if it is an effect that declares one for every parameter (``typical``), else None."""
        typ = getattr(self.effect, "typical", None) or {}
        if self.kind != "effect" or not all(typ.get(p) for p in self.params):
            return None
        return np.array([float(typ[p]) for p in self.params])


@dataclass
class Term:
    """A candidate at values (SI)."""

    candidate: Candidate
    values: np.ndarray

    def as_dict(self) -> dict[str, float]:
        """Parameter name -> SI value."""
        return {p: float(v) for p, v in zip(self.candidate.params, self.values)}


def effect_candidate(cls: type, name: str | None = None) -> Candidate:
    """An effect class as a candidate: bounds from its ``bounds`` (else none), scale from ``typical``."""
    names = tuple(cls.params)
    bnds = getattr(cls, "bounds", {}) or {}
    lo = np.array([float(bnds.get(k, (-np.inf, np.inf))[0]) for k in names])
    hi = np.array([float(bnds.get(k, (-np.inf, np.inf))[1]) for k in names])
    scale = np.array([R.param_scale(cls, k) for k in names])
    neutral = np.array([float(cls.params[k]) for k in names])  # an effect is off at its defaults
    return Candidate(
        name or cls.name,
        "effect",
        names,
        lo,
        hi,
        scale,
        neutral,
        cls,
        getattr(cls, "equation", ""),
        dict(getattr(cls, "units", {}) or {}),
    )


def parameter_candidate(key: str, model: Model) -> Candidate:
    """A model constant as a candidate: bounded by its ``range`` in params/ (else +-50 %, the sign kept)."""
    P = model.params
    base = key.split("[")[0]
    e = P.entry(base)
    v = R.get_param(P, key)
    rng = range_of(P, key)
    if rng is not None:
        lo, hi = rng
        reason = e.range_reason
    else:
        d = DEFAULT_REL_RANGE * (abs(v) if v else 1.0)
        lo, hi = v - d, v + d
        if CHECKS.get(base) in ("positive", "nonnegative") or v > 0:
            lo = max(lo, 0.0 if CHECKS.get(base) == "nonnegative" else 1e-3 * abs(v))
        reason = f"+-{DEFAULT_REL_RANGE:.0%} (no range in params/)"
    scale = abs(v) if v else max(abs(hi - lo) / 4.0, 1e-6)
    return Candidate(
        key,
        "parameter",
        (key,),
        np.array([lo]),
        np.array([hi]),
        np.array([scale]),
        np.array([v]),
        None,
        f"re-estimate {key} (now {v:.4g} SI)",
        {key: e.unit},
        reason,
    )


def group_candidate(keys: Sequence[str], model: Model) -> Candidate:
    """Model constants refitted together as one candidate ("a+b"), each bounded as alone (parameter_candidate)."""
    parts = [parameter_candidate(k, model) for k in keys]
    return Candidate(
        "+".join(keys),
        "parameter",
        tuple(keys),
        np.concatenate([c.lower for c in parts]),
        np.concatenate([c.upper for c in parts]),
        np.concatenate([c.scale for c in parts]),
        np.concatenate([c.neutral for c in parts]),
        None,
        "re-estimate " + " and ".join(keys) + " together",
        {k: u for c in parts for k, u in c.units.items()},
        "; ".join(f"{c.name}: {c.range_reason}" for c in parts),
    )


def user_candidates(specs: Sequence[str]) -> list[Candidate]:
    """Candidates from ``file.py:Class`` (or library names) given by the user."""
    from rotochute_sim.effects import load_effect

    out = []
    for spec in specs:
        cls = type(load_effect(spec))
        name = cls.name if ".py:" not in spec else f"{spec.partition('.py:')[0]}.py:{cls.__name__}"
        out.append(effect_candidate(cls, name))
    return out


def library(model: Model, user: Sequence[str] = (), with_params: bool = True) -> list[Candidate]:
    """Every candidate: the library's effects the model lacks, the user's effects, the model's constants."""
    from rotochute_sim.effects import library_effects

    have = {e.name for e in model.effects}
    out = [effect_candidate(cls) for n, cls in library_effects().items() if n not in have]
    out += user_candidates(user)
    if with_params:
        for key in PARAMETERS:
            try:
                out.append(parameter_candidate(key, model))
            except UserError:
                continue
        for keys in GROUPS:
            try:
                out.append(group_candidate(keys, model))
            except UserError:
                continue
    return out


def build(base: Model, terms: Sequence[Term]) -> Model:
    """The base model with each term applied: constants set, effects added (replacing one of the same name)."""
    P = base.params.copy()
    P.effects = {}
    effects = {e.name: type(e)(**e.p) for e in base.effects}
    for t in terms:
        c = t.candidate
        if c.kind == "parameter":
            for key, v in zip(c.params, t.values):
                R.set_param(P, key, float(v))
        else:
            effects[c.name] = c.effect(**t.as_dict())
    return Model(P, list(effects.values()))


# ---- equation error: loads per unit parameter along the measured motion --------------------------
def _effect_columns(c: Candidate, rs: Sequence[R.TrialResidual], snaps: Sequence[list]) -> list[np.ndarray]:
    p = len(c.params)
    base = [R.effect_loads(c.effect(**dict(zip(c.params, c.neutral))), r, s) for r, s in zip(rs, snaps)]
    cols = [np.zeros(b.shape + (p,)) for b in base]
    for j in range(p):
        v = c.neutral.copy()
        v[j] += c.scale[j]
        eff = c.effect(**dict(zip(c.params, v)))
        for k, (r, s) in enumerate(zip(rs, snaps)):
            cols[k][:, :, j] = (R.effect_loads(eff, r, s) - base[k]) / c.scale[j]
    return cols


def _parameter_job(job: tuple[Candidate, Model, str]) -> list[np.ndarray] | None:
    """A candidate's load columns by finite differences of the whole residual path (replayed where it moves the
    actuators)."""
    c, model, ctx_path = job
    from rotochute_sim.analysis.discovery.context import _context

    ctx = _context(ctx_path)
    cols = []
    for j, key in enumerate(c.params):
        v = c.neutral.copy()
        # an effect on the motor: a step of its typical size (its loads are the rotor speed's, not small)
        step = (1.0 if c.kind == "effect" else 0.05) * float(c.scale[j])
        if v[j] + step > c.upper[j]:
            step = -step
        v[j] += step
        try:
            m1 = build(model, [Term(c, v)])
            # the actuators are the base replay's unless the candidate moves them (the motor's response)
            runs = None if _moves_actuators(c, key) or not ctx.runs else ctx.runs
            rs1 = R.prepare(
                ctx.measured, m1, runs, keep_snapshots=False, restart=ctx.restart, poses=ctx.poses, diff=ctx.rs[0].diff
            )
        except (UserError, ModelDiverged):
            return None
        # the model's loads rise by what the residual falls (the needed loads move too, for mass and inertia)
        cols.append([(a.residual - b.residual) / step for a, b in zip(ctx.rs, rs1)])
    return [np.stack([col[k] for col in cols], axis=2) for k in range(len(ctx.rs))]


def load_columns(
    cands: Sequence[Candidate], model: Model, ctx: Any, snaps: Sequence[list]
) -> dict[str, list[np.ndarray]]:
    """d(model loads)/d(values) of every candidate along the measured motion (per trial (N,6,p)) at the
    model of ``ctx`` (context.Context); the constants' and the motor effects' (effects.moves_motor) by finite
    differences of the whole residual path, spread over the cores."""
    from rotochute_sim.analysis.parallel import parallel_map
    from rotochute_sim.effects import moves_motor

    out: dict[str, list[np.ndarray]] = {}
    for c in cands:
        if c.kind == "effect" and not moves_motor(c.effect):
            try:
                out[c.name] = _effect_columns(c, ctx.rs, snaps)
            except UserError:
                continue
    # the constants, and the effects on the motor (their loads come through the rotor speed the model reaches)
    pars = [c for c in cands if c.kind == "parameter" or moves_motor(c.effect)]
    jobs = [(c, model, ctx.path) for c in pars]
    for c, cols in zip(pars, parallel_map(_parameter_job, jobs, cost=_parameter_job_cost)):
        if cols is not None:
            out[c.name] = cols
    return {c.name: out[c.name] for c in cands if c.name in out}  # in the pool's order


def _moves_actuators(c: Candidate, key: str) -> bool:
    """Whether a step of the candidate's value ``key`` moves the actuators (the motor's response), so that its load
    columns need the trials replayed, not the base replay's actuators."""
    return c.kind == "effect" or key in ACTUATOR_PARAMETERS


def _parameter_job_cost(job: tuple[Candidate, Model, str]) -> float:
    """A load-column job's relative time: one pass along the trials per value, a replay of them (about 3 passes)
    where that value moves the actuators."""
    c = job[0]
    return sum(4.0 if _moves_actuators(c, k) else 1.0 for k in c.params)
