"""The equation-error view of discovery: the residual loads of the measured motion, whitened by each (phase, axis)
block's noise floor, regressed on the candidates' load columns, and what a term's loads do to each block.

``EquationError`` stacks the trials' whitened residual loads and candidate columns; ``BlockChange`` says what a
fitted term adds to or removes from each block (and whether its loads contradict the measured ones); the phase
helpers say where a candidate's loads lie and where a constant does its work (the range-edge rule of
discovery.explain); ``evidence`` is the per-block table of the diagnosis.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from rotochute_sim.analysis import residuals as R
from rotochute_sim.analysis.discovery import noise as N
from rotochute_sim.analysis.discovery.candidates import Candidate, Term

#: an effect's fitted loads that add more than this times the residual they remove (flight blocks, squared noise
#: units) contradict the measured ones. Not 1: the loads are taken at the measured pose with the model's own lever
#: arms and thrust law, so a true effect fitted by the motion overshoots in some block; the mismatch world's rotor
#: drag (the issue's four trials) added 1.02x and 1.8x what it removed at the steps it was tried on 2026-12-22,
#: where a stand-in of the wrong form adds many times (a wind fitted to a roll moment: a side force at 21x noise)
CONTRADICT_RATIO = 1.5
#: the phases whose residual loads judge an effect's own loads (MIN_BLOCK_SHARE, BlockChange.contradicted): in flight
#: the loads are smooth functions of the measured state; in contact they are stiff functions of the penetration, which
#: the model takes from its own cushion geometry at the measured pose, and a millimetre there moves a vertex's force
#: by more than the contact block's noise floor (0.38 N on the mismatch world). An effect acting in contact alone
#: (a hardening foam at its true size adds 4.5 squared noise units per sample to contact F_z there) is judged by
#: the output error and held-out trials alone.
LOAD_JUDGED_PHASES = ("powered_flight", "unpowered_flight")


class EquationError:
    """The whitened residual loads and candidate columns of all trials, stacked for linear regressions."""

    def __init__(self, rs: Sequence[R.TrialResidual], floors: Sequence[Any], cols: dict[str, list[np.ndarray]]):
        self.rs = list(rs)
        self.y = np.concatenate([N.whiten(r, f).ravel() for r, f in zip(rs, floors)])
        self.cols = {
            name: np.concatenate([N.whiten(r, f, c).reshape(-1, c.shape[2]) for r, f, c in zip(rs, floors, cs)], axis=0)
            for name, cs in cols.items()
        }
        self.raw_cols = cols
        self.floors = list(floors)
        self.balance = self._balance()
        self.block_id = np.concatenate([(r.phase[:, None] * 6 + np.arange(6)[None, :]).ravel() for r in rs])

    def _balance(self) -> np.ndarray:
        """Row scale making every block that stands out of its noise one unit of evidence: 1/sqrt(its excess),
        blocks within twice their noise count nothing."""
        S, n = self.blocks(self.y)
        excess = S - n
        w = np.where((n > 0) & (S > 2.0 * n), 1.0 / np.sqrt(np.maximum(excess, 1e-300)), 0.0)
        parts = []
        for r in self.rs:
            parts.append(w[r.phase].ravel())
        return np.concatenate(parts)

    def residual(self, terms: Sequence[tuple[Candidate, np.ndarray]]) -> np.ndarray:
        """Whitened residual left by terms at values (linearised about each candidate's neutral values)."""
        y = self.y.copy()
        for c, v in terms:
            if c.name in self.cols:
                y -= self.cols[c.name] @ (np.asarray(v) - c.neutral)
        return y

    def regress(self, y: np.ndarray, names: Sequence[str], balanced: bool = False) -> tuple[np.ndarray, float]:
        """Least-squares values (deltas) of the named columns on y, and the squares they remove (``balanced``: each
        block standing out of its noise weighs one, the gain is in blocks explained)."""
        names = [n for n in names if n in self.cols]
        if not names:
            return np.zeros(0), 0.0
        A = np.concatenate([self.cols[n] for n in names], axis=1)
        if balanced:
            A, y = A * self.balance[:, None], y * self.balance
        d, *_ = np.linalg.lstsq(A, y, rcond=None)
        r = y - A @ d
        return d, float(y @ y - r @ r)

    def signature(self, name: str, delta: np.ndarray) -> np.ndarray:
        """The candidate's fitted whitened loads (its load signature)."""
        return self.cols[name] @ delta

    def blocks(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Squares of a stacked whitened series per (phase, axis) and the sample counts."""
        parts, i = [], 0
        for r in self.rs:
            n = len(r.t) * 6
            parts.append(y[i : i + n].reshape(-1, 6))
            i += n
        return N.blocks(self.rs, parts)

    def predicted(self, c: Candidate, values: np.ndarray) -> list[np.ndarray]:
        """The candidate's loads along each trial at values (N, N m; force inertial, moment body)."""
        d = np.asarray(values) - c.neutral
        return [col @ d for col in self.raw_cols[c.name]]


def in_phases(phases: Sequence[str]) -> np.ndarray:
    """True for each of R.PHASES that is one of ``phases``: the one mask every load rule restricts itself by."""
    return np.isin(np.array(R.PHASES), list(phases))


@dataclass(frozen=True)
class BlockChange:
    """What a term's loads do to the whitened residual of each (phase, axis) block: the squares before and after,
    summed over samples, and the sample counts (a block at its noise floor holds as many squares as samples)."""

    before: np.ndarray  # (len(R.PHASES), 6)
    after: np.ndarray
    n: np.ndarray

    @classmethod
    def of(cls, ee: EquationError, before: np.ndarray, after: np.ndarray) -> BlockChange:
        """From two stacked whitened residual series (without the term, with it)."""
        (S0, n), (S1, _) = ee.blocks(before), ee.blocks(after)
        return cls(S0, S1, n)

    @classmethod
    def of_last(cls, ee: EquationError, terms: Sequence[Term]) -> BlockChange:
        """What the last of some fitted terms adds to the residual the others leave."""
        tv = [(t.candidate, t.values) for t in terms]
        return cls.of(ee, ee.residual(tv[:-1]), ee.residual(tv))

    def contradicted(self, phases: Sequence[str] = R.PHASES) -> tuple[float, float, str]:
        """What the loads add to the blocks (of ``phases``) they make worse and remove from the others (squared
        noise units), and the block they raise most ("phase axis"). Loads that add more than they remove are
        not in the measured motion."""
        judged = in_phases(phases)[:, None]
        added = np.where(judged, np.clip(self.after - self.before, 0.0, None), 0.0)
        removed = float(np.where(judged, np.clip(self.before - self.after, 0.0, None), 0.0).sum())
        pi, ai = np.unravel_index(int(np.argmax(added)), added.shape)
        return float(added.sum()), removed, f"{R.PHASES[pi]} {R.LOAD_AXES[ai]}"

    def contradicts(self, phases: Sequence[str] = LOAD_JUDGED_PHASES) -> tuple[bool, float, str]:
        """Whether the loads add more than CONTRADICT_RATIO times the residual they remove in the blocks of
        ``phases`` (they are not in the measured motion), that ratio, and the block they raise most."""
        added, removed, where = self.contradicted(phases)
        return added > CONTRADICT_RATIO * removed, added / max(removed, 1e-12), where

    def rows(self, top: int = 3, phases: Sequence[str] = R.PHASES) -> list[dict[str, Any]]:
        """The blocks (of ``phases``) where the term removes most residual, in noise units: the share of the
        block's excess over its noise it removes, the signal-to-noise before and after."""
        S0, S1, n = self.before, self.after, self.n
        excess = np.clip(S0 - n, 0.0, None)
        removed = S0 - S1
        judged = in_phases(phases)
        rows = []
        for pi, ph in enumerate(R.PHASES):
            for ai, ax in enumerate(R.LOAD_AXES):
                if judged[pi] and n[pi, ai] > 0 and excess[pi, ai] > 0 and removed[pi, ai] > 0:
                    rows.append(
                        {
                            "phase": ph,
                            "axis": ax,
                            "share": round(float(min(removed[pi, ai] / excess[pi, ai], 1.0)), 3),
                            "snr_before": round(float(math.sqrt(S0[pi, ai] / n[pi, ai])), 2),
                            "snr_after": round(float(math.sqrt(max(S1[pi, ai], 0.0) / n[pi, ai])), 2),
                            "noise_units": round(float(removed[pi, ai] / n[pi, ai]), 3),
                        }
                    )
        rows.sort(key=lambda r: -r["noise_units"])
        return rows[:top]


def phase_squares(ee: EquationError, name: str, delta: np.ndarray) -> np.ndarray:
    """A candidate's whitened load squares at ``delta`` from its neutral values, summed per phase of R.PHASES."""
    sig = ee.signature(name, np.asarray(delta, dtype=float))
    return np.bincount(ee.block_id // 6, weights=sig * sig, minlength=len(R.PHASES))


def judged_elsewhere(ee: EquationError, name: str, delta: np.ndarray, share: float = 0.1) -> bool:
    """Whether a candidate's loads at ``delta`` from its neutral values act, and put less than ``share`` of their
    squares (whitened) into the blocks of LOAD_JUDGED_PHASES (a load in contact alone)."""
    per = phase_squares(ee, name, delta)
    inside = float(per[in_phases(LOAD_JUDGED_PHASES)].sum())
    return inside < share * float(per.sum())  # no load at all: 0 < 0, not one in contact alone


def main_phase(ee: EquationError, name: str, delta: np.ndarray) -> tuple[int, float]:
    """The phase (index in R.PHASES) holding most of a candidate's whitened load squares at ``delta``, and its share
    (-1 and 0 for no load at all)."""
    per = phase_squares(ee, name, delta)
    total = float(per.sum())
    if total <= 0.0:
        return -1, 0.0
    i = int(np.argmax(per))
    return i, float(per[i]) / total


def where_explained(ee: EquationError, terms: Sequence[Term]) -> int:
    """The phase (index in R.PHASES) of the block where the last of some fitted terms removes most residual, in
    noise units per sample, given the others (-1 if it removes none): where a constant does its work. Its loads
    may be largest elsewhere (a heavier vehicle adds weight at rest, which the measured contact forces absorb)."""
    rows = BlockChange.of_last(ee, terms).rows(top=1)
    return R.PHASES.index(rows[0]["phase"]) if rows else -1


def same_phase_effects(
    ee: EquationError, phases: set[int], pool: Sequence[Candidate], skip: set[str]
) -> list[Candidate]:
    """The effects of ``pool`` (not in ``skip``) whose loads at their typical size put at least half their whitened
    squares into one of ``phases`` (indices in R.PHASES): what may do a constant's work there in another form."""
    out: list[Candidate] = []
    for e in pool:
        if e.kind != "effect" or e.name in skip or e.name not in ee.cols or not np.all(e.scale > 0):
            continue
        ph, share = main_phase(ee, e.name, e.scale)
        if ph in phases and share >= 0.5:
            out.append(e)
    return out


def edge_phases(ee: EquationError, terms: Sequence[Term]) -> set[int]:
    """Where the last of some fitted terms (a constant) acts: the phase of its own largest loads and the one where it
    removes most residual (indices in R.PHASES; a cushion stiffness in contact, a mass in powered flight too)."""
    c, v = terms[-1].candidate, terms[-1].values
    return {p for p in (main_phase(ee, c.name, v - c.neutral)[0], where_explained(ee, terms)) if p >= 0}


def evidence(ee: EquationError, before: np.ndarray, after: np.ndarray, floor_rms: np.ndarray) -> list[dict]:
    """Every (phase, axis) block: its residual before and after the explanation in units of its noise floor."""
    S0, n = ee.blocks(before)
    S1, _ = ee.blocks(after)
    out = []
    for pi, ph in enumerate(R.PHASES):
        for ai, ax in enumerate(R.LOAD_AXES):
            if n[pi, ai] <= 0:
                continue
            out.append(
                {
                    "phase": ph,
                    "axis": ax,
                    "samples": int(n[pi, ai]),
                    "residual_over_floor": round(float(math.sqrt(S0[pi, ai] / n[pi, ai])), 3),
                    "after_over_floor": round(float(math.sqrt(max(S1[pi, ai], 0.0) / n[pi, ai])), 3),
                    "floor_rms": float(floor_rms[pi, ai]) if np.isfinite(floor_rms[pi, ai]) else None,
                    "unit": "N" if ax.startswith("F") else "N m",
                }
            )
    out.sort(key=lambda r: -r["residual_over_floor"])
    return out
