"""The competing explanations a plan tells apart: named candidates, each fitted to the flown trials first."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rotochute_sim.analysis.plan.design import with_effect, with_values
from rotochute_sim.effects import library_effects
from rotochute_sim.errors import UserError
from rotochute_sim.model.params import RPM
from rotochute_sim.model.vehicle import Model


def is_parameter(model: Model, name: str) -> bool:
    """True if ``name`` is one of the model's own parameters (section.key), or several refitted together
    ("a+b", as diagnose names a group of constants), not an effect."""
    if ".py:" in name or "." not in name:
        return False
    try:
        for key in parameter_keys(name):
            model.params.entry(key.split("[")[0])
        return True
    except UserError:
        return False


def parameter_keys(name: str) -> list[str]:
    """The parameter keys of a parameter candidate's name ("a+b" -> [a, b])."""
    return [k.strip() for k in name.split("+")]


def check_candidate(model: Model, name: str) -> None:
    """A clear error unless ``name`` is a library effect, a user effect file.py:Class or a model parameter."""
    if is_parameter(model, name) or ".py:" in name or name.split(":")[0] in library_effects():
        return
    raise UserError(
        f"'{name}' is neither an effect (library: {', '.join(sorted(library_effects()))}; or file.py:Class) "
        "nor a model parameter (section.key, e.g. vehicle.cd_powered)"
    )


def fitted_model(trials: Sequence[Any], model: Model, name: str, quiet: bool = True) -> tuple[Model, dict[str, float]]:
    """The model with candidate ``name`` added (an effect) or freed (a parameter), fitted to the trials by output error."""
    from rotochute_sim.analysis.fit import fit

    check_candidate(model, name)
    if is_parameter(model, name):
        res = fit(trials, model, free=parameter_keys(name), quiet=quiet)
        return with_values(model, res.free_values), res.free_values
    res = fit(trials, model, effect=name, quiet=quiet)
    return varied(model, name, res.effect_values), res.effect_values


def varied(model: Model, name: str, values: dict[str, float]) -> Model:
    """The model with candidate ``name``'s values set (SI): a parameter's {section.key: v}, an effect's {param: v}
    (the effect added if the model lacks it)."""
    return with_values(model, values) if is_parameter(model, name) else with_effect(model, name, values)


#: a regime (rotor-speed band, phase) counts as flown with at least this many samples of the replays
MIN_REGIME_SAMPLES = 20


@dataclass
class Misfit:
    """What fitted explanations still miss the flown trials by, per regime: RMS position error (m) of diagnose's
    replay by (commanded rotor-speed band, analysis.phases phase); band 0 is the rotor off, band i >= 1 the
    commands in [(i - 1) w, i w) for the band width w (rad/s, params/plan.yaml misfit_rpm_band). Where diagnose
    judges the measured rotor speed (analysis.residuals.rotor_judged), ``rotor`` holds its RMS error (rad/s) the same
    way; empty where no flown trial measures it.

    A difference two explanations predict for a new flight, smaller than what they miss the
    flown ones by in that regime, is no evidence: the model's other errors can hide or fake it.
    A regime not flown yet (another rotor speed, a powered landing) gets the worst flown one's,
    times one plus the bands to the nearest flown rotor speed: there the model's form (its
    thrust curve, say) has not been checked, and the less the further out.
    """

    table: dict[tuple[int, int], float]
    band: float
    rotor: dict[tuple[int, int], float] = field(default_factory=dict)

    def bands(self, rotor_cmd: np.ndarray) -> np.ndarray:
        """Band index of each commanded rotor speed (rad/s)."""
        w = np.asarray(rotor_cmd, dtype=float)
        return np.where(w > 0, np.floor(w / self.band).astype(int) + 1, 0)

    def at(self, rotor_cmd: np.ndarray, phase: np.ndarray, rotor_speed: bool = False) -> np.ndarray:
        """The misfit of each sample's regime (m; with ``rotor_speed`` the rotor speed's, rad/s); where the regime was
        not flown, the worst flown one times one plus the number of bands to the nearest flown rotor speed (the
        further out, the less the flown trials vouch)."""
        table = self.rotor if rotor_speed else self.table
        worst = max(table.values(), default=0.0)
        flown = np.array(sorted({b for b, _ in table if b > 0}))
        out = np.empty(len(phase))
        for i, (b, p) in enumerate(zip(self.bands(rotor_cmd), phase)):
            key = (int(b), int(p))
            if key in table:
                out[i] = table[key]
            else:
                away = int(np.min(np.abs(flown - b))) if b > 0 and len(flown) else 0
                out[i] = worst * (1 + away)
        return out

    @staticmethod
    def combine(parts: Sequence[Misfit]) -> Misfit:
        """The RMS over several explanations' misfits, regime by regime (those all of them have)."""

        def rms(tables: list[dict]) -> dict:
            keys = set.intersection(*(set(t) for t in tables)) if tables else set()
            return {k: float(np.sqrt(np.mean([t[k] ** 2 for t in tables]))) for k in keys}

        return Misfit(rms([p.table for p in parts]), parts[0].band if parts else 1.0, rms([p.rotor for p in parts]))


def _regime_rms(bands: np.ndarray, phase: np.ndarray, e2: np.ndarray, sq: dict, n: dict) -> None:
    """Add squared errors e2 to the sums of their regimes (band, phase)."""
    for b, p, e in zip(bands, phase, e2):
        key = (int(b), int(p))
        sq[key] = sq.get(key, 0.0) + float(e)
        n[key] = n.get(key, 0) + 1


def judges_rotor_speed(trials: Sequence[Any], model: Model) -> bool:
    """Whether diagnose judges the rotor speed of these trials: switched on (analysis.residuals.judge_rotor_speed) and
    some trial measures it (not declared absent, a rotor-marker sample valid): a plan then counts it as evidence."""
    from rotochute_sim.analysis.replay import measure
    from rotochute_sim.analysis.residuals import ROTOR_CHANNEL, judge_rotor_speed, rotor_speed_judged

    if not judge_rotor_speed():  # before measuring any trial
        return False
    return any(
        rotor_speed_judged(tr.extra.get("channels_absent") or (), measure(tr, model).channels.get(ROTOR_CHANNEL))
        for tr in trials
    )


def misfit(trials: Sequence[Any], model: Model) -> Misfit:
    """How far a fitted explanation still misses the flown trials, per regime (Misfit), by diagnose's replay."""
    from rotochute_sim.analysis.replay import DEFAULT_RESTART, measure, replay
    from rotochute_sim.analysis.residuals import ROTOR_CHANNEL, rotor_judged

    out = Misfit({}, float(model.params.get("plan.misfit_rpm_band")))
    sq: dict[tuple[int, int], float] = {}
    n: dict[tuple[int, int], int] = {}
    sq_r: dict[tuple[int, int], float] = {}
    n_r: dict[tuple[int, int], int] = {}
    for tr in trials:
        r = replay(model, measure(tr, model), DEFAULT_RESTART["diagnose"])
        e2 = np.sum(r.error_matrix()[:, :3] ** 2, axis=1)
        ok = r.valid & np.isfinite(e2)
        bands = out.bands(np.asarray(r.rotor_cmd_rpm, dtype=float) * RPM)
        _regime_rms(bands[ok], r.phase[ok], e2[ok], sq, n)
        if rotor_judged(r):
            er = r.error(ROTOR_CHANNEL) * RPM  # rad/s
            ok = np.isfinite(er)
            _regime_rms(bands[ok], r.phase[ok], er[ok] ** 2, sq_r, n_r)
    out.table = {k: float(np.sqrt(sq[k] / n[k])) * 1e-3 for k in sq if n[k] >= MIN_REGIME_SAMPLES}
    out.rotor = {k: float(np.sqrt(sq_r[k] / n_r[k])) for k in sq_r if n_r[k] >= MIN_REGIME_SAMPLES}
    return out
