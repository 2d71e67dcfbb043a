"""Marker names of an export to the layout's g1 ... g6: by ``--map`` or by name, every choice explained, ambiguity refused."""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence

from rotochute_sim.errors import TrialError
from rotochute_sim.sensing.markers import BASE_NAMES
from rotochute_sim.trials.importers.common import Label, Text, say
from rotochute_sim.trials.importers.options import ImportOptions

__all__ = ["map_markers"]


#: kinds of column preferred when a name appears more than once (Motive: measured over solved)
_KIND_RANK = {"Marker": 0, "": 0, "Rigid Body Marker": 1, "Bone Marker": 2}


def _prefer(cands: list[Label]) -> list[Label]:
    if not cands:
        return cands
    best = min(_KIND_RANK.get(c.kind, 3) for c in cands)
    return [c for c in cands if _KIND_RANK.get(c.kind, 3) == best]


def _auto_candidates(target: str, labels: Sequence[Label]) -> tuple[list[Label], str]:
    t = target.lower()
    exact = [lb for lb in labels if lb.marker_part.lower() == t]
    if exact:
        return exact, "marker name"
    token = [lb for lb in labels if t in re.split(r"[^0-9a-z]+", lb.marker_part.lower())]
    return token, "word in the marker name"


def map_markers(
    txt: Text, labels: Sequence[Label], opts: ImportOptions, fmt: str, say: Callable[[str], None] = say
) -> dict[str, Label]:
    """The column group of each layout marker (absent ones left out); explains each choice, refuses ambiguity, needs g1, g2, g3."""
    names = opts.layout.names
    chosen: dict[str, Label] = {}
    how: dict[str, str] = {}
    for target in names:
        want = opts.marker_map.get(target)
        if want is not None and want.lower() == "none":
            how[target] = "--map says not in this take"
            continue
        if want is not None:
            cands = [lb for lb in labels if lb.name == want] or [
                lb for lb in labels if lb.marker_part.lower() == want.lower()
            ]
            if not cands:
                have = ", ".join(sorted({lb.name for lb in labels})) or "none"
                raise TrialError(f"{txt.path}: --map {target}={want}: no column named {want!r} (the file has: {have})")
            why = f"--map {target}={want}"
        else:
            cands, why = _auto_candidates(target, labels)
            why = f"{why} matches {target}"
        best = _prefer(cands)
        if len(best) > 1:
            raise txt.err(
                best[0].row,
                None,
                f"marker {target} is ambiguous: {', '.join(c.describe() for c in best)}; "
                f"choose one with --map {target}=NAME",
            )
        if best:
            lb = best[0]
            skipped = [c for c in cands if c is not lb]
            if skipped:
                why += f"; preferred over {', '.join(c.describe() for c in skipped)}"
            chosen[target] = lb
            how[target] = why
    used: dict[Label, str] = {}
    for target, lb in chosen.items():
        if lb in used:
            raise txt.err(
                lb.row,
                lb.col,
                f"column {lb.describe()} would be both {used[lb]} and {target}; give --map for one of them",
            )
        used[lb] = target
    missing = [n for n in BASE_NAMES if n not in chosen]
    if missing:
        have = ", ".join(lb.name for lb in labels) or "none"
        raise TrialError(
            f"{txt.path}: no column for base marker(s) {', '.join(missing)} (needed for the attitude); "
            f"labels in the file: {have}; name them with --map {missing[0]}=NAME"
        )
    for target in names:
        if target in chosen:
            say(f"{fmt}: {target} <- {chosen[target].describe()}: {how[target]}")
        else:
            say(f"{fmt}: {target}: not in this take ({how.get(target, 'no label matches its name')})")
    ignored = [lb.name for lb in labels if lb not in used]
    if ignored:
        say(
            f"{fmt}: {len(ignored)} other column group(s) not used: {', '.join(ignored[:8])}{' ...' if len(ignored) > 8 else ''}"
        )
    return chosen
