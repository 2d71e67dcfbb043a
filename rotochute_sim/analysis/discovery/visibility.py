"""What the trials could have shown: each library effect at its typical size, added to the explained model.

A search that names nothing has two readings: the effect is not there, or these trials cannot show it.
For every effect with a declared ``typical`` size that the explanation (and the model) lacks, the
explained model is replayed once more with that effect at its typical size, and the change in the
judged motion (the output error's units: mm, 10 mm per deg, weighted by the trials' predictability)
is set against what the search asks of a term. Were the effect there on top of what is measured, with
the rest of the error unrelated to it, the error would be sqrt(e^2 + m^2) for the error e and the
change m, and fitting the effect could cut at most the difference: below the search's bar (MIN_GAIN
per parameter of that error and NOISE_GAIN of the replicas' level) these trials cannot show the effect
at its typical size, whatever the search does. Judged by size and balanced (each phase x channel block
against its own level, as the search's second look); seen by either is seen. An upper bound: where
other terms can take up part of the change (confounding), the search sees less.

The same replay says whether the effect, unfitted at its typical size, already cuts the error as much
as the search asks of a term (``pays``, explain.pays_for_itself: the step's own bar). The search's
last step asks that of every effect off its shortlist (explain._heard_by_the_motion) and fits those
that do; one that pays here was refused by a step's check, or the search stopped before it looked
(the error at the replicas' level, or MAX_TERMS in), and the verdict proposes fitting it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from rotochute_sim.analysis.discovery.candidates import Candidate, Term
from rotochute_sim.analysis.discovery.explain import MIN_GAIN, NOISE_GAIN, pays_for_itself
from rotochute_sim.analysis.discovery.optimize import BlockBalance, Context, Errors, Problem, combined_rms, judge
from rotochute_sim.errors import UserError
from rotochute_sim.model.vehicle import Model


@dataclass
class Visibility:
    """One effect left out, against these trials: how much it moves the judged motion at its typical size and the
    smallest size the search could take (mm: position, 10 mm per deg of attitude, weighted by predictability)."""

    name: str
    params: dict[str, float]  # its typical size (SI)
    moves_mm: float  # RMS change of the judged motion at its typical size, by size
    needs_mm: float  # the least change the search could take a term of this many parameters for, by size
    smallest: float  # the smallest size the trials could show, as a share of the typical (by size or balanced)
    #: the combined error (mm) with the effect at its typical size, unfitted, and without it: by size
    error_at_typical_mm: float = math.nan
    error_without_mm: float = math.nan
    pays: bool = False  # at its typical size, unfitted, it cuts the error as much as the search asks of a term

    @property
    def seen(self) -> bool:
        """Whether the trials could show it at its typical size."""
        return self.smallest <= 1.0

    def smallest_params(self) -> dict[str, float]:
        """The smallest size the trials could show, per parameter (SI)."""
        return {k: v * self.smallest for k, v in self.params.items()}

    def to_dict(self) -> dict[str, Any]:
        """The JSON entry (``diagnose --json``'s "visibility")."""
        return {
            "name": self.name,
            "typical": self.params,
            "moves_mm": round(self.moves_mm, 3),
            "needs_mm": round(self.needs_mm, 3),
            "smallest_share": round(self.smallest, 4) if math.isfinite(self.smallest) else None,
            "smallest": {k: float(f"{v:.4g}") for k, v in self.smallest_params().items()}
            if math.isfinite(self.smallest)
            else None,
            "seen": self.seen,
            "error_at_typical_mm": _mm(self.error_at_typical_mm),
            "error_without_mm": _mm(self.error_without_mm),
            "pays": self.pays,
        }


def _mm(v: float) -> float | None:
    """An error for the JSON: mm to the micrometre, None where not computed (no NaN in the document)."""
    return round(v, 3) if math.isfinite(v) else None


def needed_change(now_mm: float, p: int, floor_cost: float, min_gain: float = MIN_GAIN) -> float:
    """The least RMS change of the judged motion (mm) that a term of p parameters would have to make, present on
    top of an error of now_mm and unrelated to it, for fitting it to cut the error by as much as the search asks:
    the error would be hypot(now, m), the cut hypot(now, m) - now, at least NOISE_GAIN x floor_cost and MIN_GAIN
    per parameter of hypot(now, m)."""
    b = NOISE_GAIN * floor_cost
    by_floor = math.sqrt(b * (2.0 * now_mm + b))
    keep = 1.0 - min_gain * p
    by_share = now_mm * math.sqrt(1.0 / keep**2 - 1.0) if keep > 0 else math.inf
    return max(by_floor, by_share)


def visibility(
    ctx: Context,
    base: Model,
    terms: Sequence[Term],
    now: Errors,
    pool: Sequence[Candidate],
    floor_cost: float,
    min_gain: float = MIN_GAIN,
) -> list[Visibility]:
    """Each library effect the explanation (``terms``, errors ``now``) and the model lack, replayed at its typical
    size: how much it moves the judged motion of these trials and the smallest size the search could take, scaled
    linearly from that one replay (an estimate, and optimistic: where the change is a landing's chaos, or other
    terms take part of it up, the search sees less); most visible first. One replay per effect and trial, spread
    over the cores."""
    have = {t.candidate.name for t in terms} | {e.name for e in base.effects}
    sel = [t.candidate for t in terms]
    x_sel = np.concatenate([t.values for t in terms]) if terms else np.zeros(0)
    todo: list[tuple[Candidate, np.ndarray, Problem]] = []
    for c in pool:
        typ = c.typical()
        if typ is None or c.name in have:
            continue
        prob = Problem(ctx, base, sel + [c], now.sizes)
        try:
            prob.model(np.concatenate([x_sel, typ]))
        except UserError:  # an effect the model refuses at that size (its checks): nothing to say of it
            continue
        todo.append((c, typ, prob))
    if not todo:
        return []
    # through the search's own replay (``judge``): what its last step heard at these values is not replayed again
    trials = range(len(ctx.measured))
    runs = judge([(prob, np.concatenate([x_sel, typ]), trials) for _c, typ, prob in todo])
    plain = now.with_balance(None)
    balanced = plain.with_balance(BlockBalance.of(plain))
    ref, w = plain.weighted(), balanced.weights()
    out = []
    for (c, typ, _p), with_it in zip(todo, runs):
        d = with_it.weighted() - ref
        p = len(c.params)
        moves, moves_b = combined_rms(d), combined_rms(d * w)
        needs = needed_change(plain.cost, p, floor_cost, min_gain)
        needs_b = needed_change(balanced.cost, p, floor_cost, min_gain)
        share = min(needs / moves if moves > 0 else math.inf, needs_b / moves_b if moves_b > 0 else math.inf)
        at_typ = with_it.cost
        # unfitted, at its typical size, judged as a step of the search judges a term (by size or balanced)
        paid = pays_for_itself(plain.cost, at_typ, p, floor_cost, min_gain) or pays_for_itself(
            balanced.cost, with_it.with_balance(balanced.balance).cost, p, floor_cost, min_gain
        )
        out.append(
            Visibility(c.name, dict(zip(c.params, map(float, typ))), moves, needs, share, at_typ, plain.cost, paid)
        )
    return sorted(out, key=lambda v: v.smallest)
