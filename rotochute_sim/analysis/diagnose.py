"""Diagnose (``rotochute diagnose TRIAL ...``): where the model fails and which physical effect (or wrong number) it lacks.

1. where: the model is replayed through every trial (rotochute_sim.analysis.replay, restart
   policy ``landings`` by default); its output error is reported as compare reports it under
   the same policy, and split by phase and channel (position mm, attitude deg, 1 deg counted
   as 10 mm, weighted by the noise floors of replicas of the trials).
2. residual loads: needed (smoothed kinematics, Eqs. 1-5) minus model (at the measured
   state), per axis, as time series (``--report``).
3. which effect: every candidate - each library effect, each user effect given with
   ``--candidate file.py:Class``, and a re-estimate of each of the model's own parameters -
   is fitted to the residual loads (Gauss-Newton on its parameters), then simulated
   through the trials with the fitted values to measure the drop in output error.
   The drop is the mean of the relative drops of the RMS position and attitude errors.
   (A candidate explaining less than MIN_EXPLAINED cannot be best and is not simulated: drop 0.)
   Candidates are ranked by that drop, less 3 % per parameter beyond the first; the best
   one must explain at least MIN_EXPLAINED of the residual and cut the output error by at
   least MIN_DROP, else no candidate explains the residual and its signature is described.
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rotochute_sim.analysis import residuals as R
from rotochute_sim.analysis.replay import DEFAULT_RESTART, Measured, error_summary, error_text, measure, replay
from rotochute_sim.effects import library_effects
from rotochute_sim.errors import UserError
from rotochute_sim.model import dynamics as dyn
from rotochute_sim.model.params import get_param, set_param
from rotochute_sim.model.vehicle import Model

MIN_DROP = 0.5  # the best candidate must cut the output error by half ...
MIN_EXPLAINED = 0.05  # ... and explain a share of the (noisy) residual loads
PARAM_PENALTY = 0.03  # per parameter beyond the first

#: the model's own numbers that diagnose re-estimates (SI, ``section.key[i]`` for a component)
PARAM_CANDIDATES = (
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
)


@dataclass
class Candidate:
    """One candidate explanation: an effect or a model parameter, its fitted values and evidence."""

    name: str
    kind: str
    params: dict[str, float]
    explained: float
    error_drop: float
    after: dict[str, float] = field(default_factory=dict)
    sigma: dict[str, float] = field(default_factory=dict)
    equation: str = ""
    loads: list = field(
        default_factory=list, repr=False
    )  # per trial (N,6) fitted loads along the measured motion (N, N m)

    @property
    def score(self) -> float:
        """Ranking score: output-error drop less a penalty per extra parameter."""
        return self.error_drop - PARAM_PENALTY * max(len(self.params) - 1, 0)


@dataclass
class Diagnosis:
    """The result of diagnose: ranked candidates, where the error is, the verdict."""

    best: str | None
    candidates: list[Candidate]
    where: list[dict[str, Any]]
    residual_where: list[dict[str, Any]]
    signature: dict[str, Any]
    verdict: str
    before: dict[str, Any]
    residuals: list[R.TrialResidual] = field(repr=False, default_factory=list)
    seconds: float = 0.0
    restart: str = DEFAULT_RESTART["diagnose"]
    floors: list[R.NoiseFloor] = field(repr=False, default_factory=list)  # per trial, for the report's noise bands

    def to_json(self) -> dict[str, Any]:
        """The --json document."""
        return {
            "best": self.best,
            "restart": self.restart,
            "verdict": self.verdict,
            "before": self.before,
            "candidates": [
                {
                    "effect": c.name,
                    "kind": c.kind,
                    "params": c.params,
                    "sigma": c.sigma,
                    "explained": round(c.explained, 4),
                    "error_drop": round(c.error_drop, 4),
                    "after": c.after,
                }
                for c in self.candidates
            ],
            "where": self.where,
            "residual_where": self.residual_where,
            "signature": self.signature,
            "seconds": round(self.seconds, 1),
        }


def load_trials(paths: Sequence[str]) -> list[Any]:
    """Trials from directories (or bags), one-line TrialError if one is bad."""
    from rotochute_sim.trials.load import load_trial

    if not paths:
        raise UserError("give at least one trial")
    return [load_trial(p) for p in paths]


def _where(oe: R.OutputError) -> list[dict[str, Any]]:
    tot = sum(oe.sq.values()) or 1.0
    rows = [{"phase": p, "channel": c, "share": round(v / tot, 4)} for (p, c), v in oe.sq.items() if v > 0]
    return sorted(rows, key=lambda r: -r["share"])


def _excess(rs: Sequence[R.TrialResidual], floors: Sequence[R.NoiseFloor] | None) -> np.ndarray:
    """Weighted residual power above its noise floor per (phase, axis)."""
    E, F = R.block_power(rs, floors)
    return np.clip(E - F, 0.0, None)


def _residual_where(
    rs: Sequence[R.TrialResidual], floors: Sequence[R.NoiseFloor] | None = None
) -> list[dict[str, Any]]:
    """Share of the residual load above the noise floor by phase and axis, largest first."""
    X = _excess(rs, floors)
    tot = float(X.sum()) or 1.0
    rows = [
        {"phase": p, "axis": a, "share": round(float(X[pi, ai]) / tot, 4)}
        for pi, p in enumerate(R.PHASES)
        for ai, a in enumerate(R.LOAD_AXES)
        if X[pi, ai] > 0
    ]
    return sorted(rows, key=lambda r: -r["share"])


FEATURES = ("altitude", "climb rate", "rotor speed", "speed", "penetration", "time")


def signature(rs: Sequence[R.TrialResidual], floors: Sequence[R.NoiseFloor] | None = None) -> dict[str, Any]:
    """Where the residual load above its noise floor lives (phase, axis) and the state it grows with most (|correlation|)."""
    rw = _residual_where(rs, floors)
    if not rw:
        return {}
    pi, ai = _signature_block(rs, floors)
    top = next(
        (w for w in rw if w["phase"] == R.PHASES[pi] and w["axis"] == R.LOAD_AXES[ai]),
        {"phase": R.PHASES[pi], "axis": R.LOAD_AXES[ai], "share": 0.0},
    )
    ys, feats = [], {f: [] for f in FEATURES}
    for r in rs:
        m = (r.phase == pi) & (R.weights(r)[:, ai] > 0)
        if not m.any():
            continue
        y = r.residual_body()[m, ai] if ai < 3 else r.residual[m, ai]  # forces in body axes
        ys.append(y)
        vel_I = np.einsum("nij,nj->ni", r.T, r.kin.vel_B)
        feats["altitude"].append(-r.kin.pos_I[m, 2])
        feats["climb rate"].append(-vel_I[m, 2])
        feats["rotor speed"].append(r.act[m, 0])
        feats["speed"].append(np.linalg.norm(r.kin.vel_B[m], axis=1))
        feats["penetration"].append(np.clip(-r.out[m, dyn.O_MIN_DEPTH], 0, None))
        feats["time"].append(r.t[m] - r.t[0])
    if not ys:
        return {"phase": top["phase"], "axis": top["axis"]}
    y = np.concatenate(ys)
    corr = {}
    for f, v in feats.items():
        x = np.concatenate(v)
        if np.std(x) > 0 and np.std(y) > 0:
            corr[f] = float(np.corrcoef(x, y)[0, 1])
    grows = max(corr, key=lambda f: abs(corr[f])) if corr else None
    axis_name = {
        "F_x": "force along x",
        "F_y": "force along y",
        "F_z": "force along z (down)",
        "M_x": "roll moment",
        "M_y": "pitch moment",
        "M_z": "yaw moment",
    }[top["axis"]]
    return {
        "phase": top["phase"],
        "axis": top["axis"],
        "axis_words": axis_name,
        "share": top["share"],
        "grows_with": grows,
        "correlation": round(corr.get(grows, 0.0), 3) if grows else None,
        "mean": float(np.mean(y)),
        "rms": float(np.sqrt(np.mean(y**2))),
        "correlations": {k: round(v, 3) for k, v in corr.items()},
    }


def _signature_block(rs: Sequence[R.TrialResidual], floors: Sequence[R.NoiseFloor] | None) -> tuple[int, int]:
    """(phase, axis) of the residual's signature.

    The phase is the one whose residual stands highest above its noise floor *relative to that
    floor* (an impact's floor - pose noise through the contact stiffness - is orders of magnitude
    above a flight's, so raw excess power would always point at the impacts); within it the axis
    with the largest excess, moments made comparable to forces over the vehicle's reference
    diameter (a moment M acts like a force M / D on the motion of a body of size D).
    """
    E, F = R.block_power(rs, floors)
    X = np.clip(E - F, 0.0, None)
    Fp = F.sum(axis=1)
    Ep = X.sum(axis=1)
    if floors is None or not np.any(Fp > 0):
        snr = Ep
    else:
        snr = np.where(Fp > 0, Ep / np.maximum(Fp, 1e-300), 0.0)
    pi = int(np.argmax(snr)) if np.any(Ep > 0) else int(np.argmax(E.sum(axis=1)))
    scale = np.r_[np.ones(3), np.full(3, (R.L_REF / R.D_REF) ** 2)]  # weights carry 1/(W L_REF); power: squared
    row = (X[pi] if np.any(X[pi] > 0) else E[pi]) * scale
    return pi, int(np.argmax(row))


def _fmt(v: float) -> str:
    return f"{v:.4g}"


def _model_has(model: Model, name: str) -> bool:
    return any(e.name == name for e in model.effects)


def diagnose(
    trials: Sequence[Any],
    model: Model,
    user_candidates: Sequence[str] = (),
    with_params: bool = True,
    quiet: bool = False,
    restart: str = DEFAULT_RESTART["diagnose"],
) -> Diagnosis:
    """Rank every candidate effect and parameter re-estimate by how much of the residual it explains and how far it cuts the output error."""
    from rotochute_sim.effects import load_effect

    t0 = time.time()
    say = (lambda m: None) if quiet else R.progress
    say(f"diagnose: {len(trials)} trial(s): measured states and the model's replay (restart: {restart}) ...")
    measured = [measure(tr, model) for tr in trials]
    runs = [replay(model, m, restart) for m in measured]
    poses = [R.marker_pose(m) for m in measured]
    rs = R.prepare(measured, model, runs, poses=poses)
    say("diagnose: noise floors from replicas of the trials ...")
    floors = R.noise_floors(model, measured, runs, poses)
    excess = _excess(rs, floors).sum(axis=1)  # per phase
    oe0 = R.output_error(runs, floors=floors)
    before = _after(oe0, error_summary(runs))
    say(
        f"diagnose: model output error {error_text(before)} (noise-floor weighted {oe0.rms_position_mm:.1f} mm, {oe0.rms_attitude_deg:.2f} deg)"
    )
    snaps = [r.snapshots(model) for r in rs]
    classes = [cls for n, cls in library_effects().items() if not _model_has(model, n)]
    for spec in user_candidates:
        e = load_effect(spec)
        classes.append(type(e))
    cands: list[Candidate] = []
    for cls in classes:
        say(f"diagnose: effect {cls.name} ...")
        reg = R.regress_effect(cls, rs, snaps)
        m2 = Model(model.params.copy(), [type(e)(**e.p) for e in model.effects] + [cls(**reg.params)])
        # a candidate that explains too little of the residual cannot be best: not replayed (drop 0)
        oe, summ = (
            _try_output_error(m2, measured, restart, floors)
            if _explained(reg, excess) >= MIN_EXPLAINED
            else (None, None)
        )
        spec_name = cls.name if cls.__module__.startswith("rotochute_sim.effects") else _user_spec(cls, user_candidates)
        cands.append(
            Candidate(
                spec_name,
                "effect",
                reg.params,
                _explained(reg, excess),
                _drop(oe0, oe),
                _after(oe, summ),
                reg.sigma,
                getattr(cls, "equation", ""),
                reg.predicted,
            )
        )
    if with_params:
        for key in PARAM_CANDIDATES:
            say(f"diagnose: re-estimating {key} ...")
            try:
                reg = R.regress_params([key], model, rs, measured, restart=restart)
                P = model.params.copy()
                set_param(P, key, reg.params[key])
                m2 = model.with_params(P)
            except UserError:
                continue
            ok = _explained(reg, excess) >= MIN_EXPLAINED
            oe, summ = _try_output_error(m2, measured, restart, floors) if ok else (None, None)
            cands.append(
                Candidate(
                    key,
                    "param",
                    reg.params,
                    _explained(reg, excess),
                    _drop(oe0, oe),
                    _after(oe, summ),
                    {},
                    f"re-estimate {key} (now {_fmt(get_param(model.params, key))})",
                )
            )
    cands.sort(key=lambda c: -c.score)
    top = cands[0] if cands else None
    ok = top is not None and top.error_drop >= MIN_DROP and top.explained >= MIN_EXPLAINED
    best = top.name if ok else None
    sig = signature(rs, floors)
    verdict = _verdict(top if ok else None, sig, before, model)
    return Diagnosis(
        best,
        cands,
        _where(oe0),
        _residual_where(rs, floors),
        sig,
        verdict,
        before,
        rs,
        time.time() - t0,
        restart,
        floors,
    )


def _user_spec(cls: type, specs: Sequence[str]) -> str:
    for s in specs:
        if f":{cls.__name__}" in s:
            path, _, rest = s.partition(".py:")
            return f"{path}.py:{cls.__name__}"
    return cls.name


def _explained(reg: R.Regression, excess: np.ndarray) -> float:
    """Share of the residual load above its noise floor that the candidate removes in the phase where it removes most, 0..1.

    Per phase, because the phases' floors differ by orders of magnitude: an impact's residual
    (pose noise through the contact stiffness) would swamp what an in-flight effect explains.
    """
    shares = [reg.removed_by_phase[p] / excess[p] for p in range(len(excess)) if excess[p] > 0]
    return float(np.clip(max(shares), 0.0, 1.0)) if shares else 0.0


def _try_output_error(
    m2: Model, measured: Sequence[Measured], restart: str, floors=None
) -> tuple[R.OutputError | None, dict | None]:
    """A candidate model replayed through the measured trials: its weighted output error and its error summary."""
    try:
        runs = [replay(m2, m, restart) for m in measured]
        return R.output_error(runs, floors=floors), error_summary(runs)
    except UserError:
        return None, None


def _drop(oe0: R.OutputError, oe: R.OutputError | None) -> float:
    """Relative fall of the combined output error (position mm and attitude at 10 mm per deg)."""
    if oe is None or oe0.cost <= 0:
        return 0.0
    return float(1.0 - oe.cost / oe0.cost)


def _after(oe: R.OutputError | None, summary: dict | None = None) -> dict[str, Any]:
    """The replay's error summary (restart, RMS position mm, attitude deg, as compare reports it) plus the noise-floor weighted error."""
    if oe is None:
        return {}
    d = dict(summary or {})
    d.update(
        {"weighted_position_mm": round(oe.rms_position_mm, 3), "weighted_attitude_deg": round(oe.rms_attitude_deg, 3)}
    )
    return d


def _verdict(c: Candidate | None, sig: dict[str, Any], before: dict[str, Any], model: Model) -> str:
    if c is not None:
        vals = ", ".join(f"{k} = {_fmt(v)}" for k, v in c.params.items())
        ev = (
            f"it explains {c.explained:.0%} of the residual loads and cuts the weighted output error by "
            f"{c.error_drop:.0%} ({error_text(before)} -> {error_text(c.after)})"
        )
        if c.kind == "param":
            return (
                f"A wrong number, not missing physics: re-estimating {c.name} from "
                f"{_fmt(get_param(model.params, c.name))} to {vals.split(' = ')[-1]} (SI); {ev}."
            )
        return f"The model most likely lacks '{c.name}' ({c.equation}) with {vals}; {ev}. Try: rotochute fit ... --effect {c.name}."
    if not sig:
        return "No candidate explains the residual, and there is no residual to describe."
    grows = (
        f"it grows with {sig['grows_with']} (correlation {sig['correlation']:+.2f})"
        if sig.get("grows_with")
        else "it follows none of altitude, climb rate, rotor speed, speed, penetration, time"
    )
    return (
        f"No candidate explains the residual (output error {error_text(before)}). Its signature: mostly in {sig['phase']}, on the {sig.get('axis_words', sig['axis'])} "
        f"({sig['axis']}, {sig.get('share', 0):.0%} of the residual, mean {sig.get('mean', 0):+.3g}, "
        f"rms {sig.get('rms', 0):.3g} {'N' if sig['axis'].startswith('F') else 'N m'}); {grows}. "
        "Write an effect with that dependence (EFFECTS.md) and rank it with --candidate file.py:Class."
    )


def write_report(d: Diagnosis, out_dir: str | Path) -> None:
    """Residual-load series (CSV), the result (JSON) and the candidate table (text) in out_dir (its page: rotochute_sim.reports)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for r in d.residuals:
        name = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in str(r.trial.name)) or "trial"
        rb = r.residual_body()
        cols = ["time_s", "phase"] + [f"res_{a}_{'N' if a.startswith('F') else 'Nm'}_body" for a in R.LOAD_AXES]
        rows = [",".join(cols)]
        for k in range(len(r.t)):
            rows.append(
                ",".join([f"{r.t[k]:.4f}", R.PHASES[r.phase[k]].replace(" ", "_")] + [f"{v:.6g}" for v in rb[k]])
            )
        (out / f"residual_{name}.csv").write_text("\n".join(rows) + "\n")
    (out / "diagnose.json").write_text(json.dumps(d.to_json(), indent=2))
    (out / "diagnose.txt").write_text(format_text(d))


def format_text(d: Diagnosis) -> str:
    """The human-readable result."""
    lines = [
        f"Output error of the model: {error_text(d.before)} over the trials "
        f"(noise-floor weighted: {d.before.get('weighted_position_mm', float('nan')):.1f} mm, "
        f"{d.before.get('weighted_attitude_deg', float('nan')):.2f} deg)",
        "",
        "Where (share of the output error):",
    ]
    for w in d.where[:6]:
        lines.append(f"  {w['phase']:<17} {w['channel']:<12} {w['share']:6.1%}")
    lines += ["", "Residual loads (share, weighted):"]
    for w in d.residual_where[:6]:
        lines.append(f"  {w['phase']:<17} {w['axis']:<4} {w['share']:6.1%}")
    lines += ["", f"{'rank':<5}{'candidate':<28}{'explained':>10}{'error drop':>12}  fitted"]
    for i, c in enumerate(d.candidates, 1):
        vals = ", ".join(f"{k}={_fmt(v)}" for k, v in c.params.items())
        lines.append(f"{i:<5}{c.name:<28}{c.explained:>10.1%}{c.error_drop:>12.1%}  {vals}")
    lines += ["", d.verdict]
    return "\n".join(lines) + "\n"
