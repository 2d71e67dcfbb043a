"""One number format for every report: 3 significant figures, NaN as a dash, the unit beside the number."""

from __future__ import annotations

import html
import math
from collections.abc import Sequence

#: significant figures of every number a report prints
SIG_FIGS = 3


def sig(v, digits: int = SIG_FIGS) -> str:
    """A number to ``digits`` significant figures (no exponent between 1e-3 and 1e6; integers as they are), NaN/None as a dash."""
    if v is None:
        return "\u2013"
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, int):
        return f"{v:d}"
    x = float(v)
    if not math.isfinite(x):
        return "\u2013"
    if x == 0.0:
        return "0"
    mag = math.floor(math.log10(abs(x)))
    if mag < -3 or mag >= 6:
        return f"{x:.{digits - 1}e}"
    xr = round(x, digits - 1 - mag)  # may carry into the next decade (99.96 -> 100)
    mag = math.floor(math.log10(abs(xr))) if xr else mag
    return f"{xr:.{max(digits - 1 - mag, 0)}f}"


def pct(v) -> str:
    """A fraction (0.51) as a percentage to SIG_FIGS figures at most, no decimals above 10 % ("51 %")."""
    if v is None or not math.isfinite(float(v)):
        return "\u2013"
    p = 100.0 * float(v)
    return f"{p:.0f}\u00a0%" if abs(p) >= 10 else f"{sig(p, 2)}\u00a0%"  # no line break before the sign


def cell(v) -> str:
    """A table cell: numbers through sig, text escaped."""
    if isinstance(v, (int, float)) and not isinstance(v, bool) or v is None:
        return sig(v)
    return html.escape(str(v))


def html_table(headers: Sequence[str], rows: Sequence[Sequence], caption: str = "") -> str:
    """An HTML table; every number through sig (one format for the page); text cells escaped."""
    head = "".join(f"<th>{html.escape(h)}</th>" for h in headers)
    body = "".join("<tr>" + "".join(f"<td>{cell(c)}</td>" for c in r) + "</tr>" for r in rows)
    cap = f"<caption>{html.escape(caption)}</caption>" if caption else ""
    return f"<div class='table'><table>{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>"
