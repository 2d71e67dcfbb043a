"""CSV text of a numeric table, each cell exactly as Python's ``fmt % value`` writes it, NaN as an empty cell.

``format_table(data, formats)`` is ``"".join(",".join(f % v for f, v in zip(formats, row)) + "\\n"
for row in data)`` with "nan" cells left empty, byte for byte, for the formats the trial files
use (``%d``, ``%.Nf``, ``%.Ng``), 3-6 times faster: 10 s of a 500 Hz trial are 100 000 cells
of markers.csv and as many of truth.csv, which took 0.05 s one by one (as long as 3.5 s of the
model at rest) and take 0.012 s here.

Hand-written (compiled with numba) because the libraries format cell by cell in Python as
well (numpy.savetxt, numpy.char.mod, pandas' float_format) or in another style (pyarrow's CSV
writer prints the shortest round-trip digits, not ``%.10g``). Correctly rounded digits without
big-number arithmetic: each value is scaled by an exact power of ten, and a cell whose scaled
value lies within that scaling's rounding error of a rounding tie (about 1 in 10^5 cells), an
infinity or a value beyond 1e300 or below 1e-300 is formatted by Python itself.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence

import numpy as np
from numba import njit

__all__ = ["format_table"]

K_INT, K_FIXED, K_GENERAL = 0, 1, 2
_FORMAT = re.compile(r"%(d|\.(\d{1,2})([fg]))")
_MAX_PREC = 15  # scaled values stay below 10^15 < 2^52, where floor() and the fraction are exact
_POW10 = np.array([10.0**k for k in range(23)])  # exact in binary64 up to 10^22
_ULP = 2.0**-53  # relative rounding error of one multiplication or division
_CELL_BYTES = 25
_MAX_HOLES = 4096  # cells Python formats before it formats the whole table (about 1 in 10^5 cells)


def _parse(fmt: str) -> tuple[int, int] | None:
    m = _FORMAT.fullmatch(fmt)
    if m is None:
        return None
    if m.group(1) == "d":
        return K_INT, 0
    prec = int(m.group(2))
    if not 1 <= prec <= _MAX_PREC:
        return None
    return (K_FIXED if m.group(3) == "f" else K_GENERAL), prec


@njit(cache=True, inline="always")
def _scaled(av, k):
    """av * 10^k (av > 0) by exact powers of ten; returns it and its rounding error bound (absolute)."""
    y = av
    ops = 0
    while k > 22:
        y *= 1e22
        k -= 22
        ops += 1
    while k < -22:
        y /= 1e22
        k += 22
        ops += 1
    if k > 0:
        y *= _POW10[k]
        ops += 1
    elif k < 0:
        y /= _POW10[-k]
        ops += 1
    return y, 2.0 * (ops + 1) * _ULP * y


@njit(cache=True, inline="always")
def _round(y, err):
    """y rounded to the nearest integer (y >= 0, < 2^52); -1 when y is within err of a tie (Python decides)."""
    r = math.floor(y)
    frac = y - r  # exact below 2^52
    if abs(frac - 0.5) <= err:
        return -1
    return int(r) + (1 if frac > 0.5 else 0)


@njit(cache=True)
def _cell(v, kind, prec):
    """(status, digits, exponent) of one cell: status 0 NaN (empty), 1 written here, 2 by Python.

    K_INT: digits = the integer (|v|); K_FIXED: digits = |v| 10^prec rounded; K_GENERAL: prec
    significant digits (10^(prec-1) <= digits < 10^prec) and the decimal exponent of the first.
    """
    if math.isnan(v):
        return 0, 0, 0
    if math.isinf(v):
        return 2, 0, 0
    av = abs(v)
    if kind == K_INT:
        if av >= 2.0**62 or av != math.floor(av):
            return 2, 0, 0
        return 1, int(av), 0
    if kind == K_FIXED:
        y, err = _scaled(av, prec)
        if y >= 2.0**52:
            return 2, 0, 0
        n = _round(y, err)
        return (2, 0, 0) if n < 0 else (1, n, 0)
    if av == 0.0:
        return 1, 0, 0
    if av > 1e300 or av < 1e-300:
        return 2, 0, 0
    x = int(math.floor(math.log10(av)))
    lo, hi = 10.0 ** (prec - 1), 10.0**prec
    for _ in range(3):  # log10 may miss the exponent by one near a power of ten
        y, err = _scaled(av, prec - 1 - x)
        if y >= hi:
            x += 1
        elif y < lo:
            x -= 1
        else:
            n = _round(y, err)
            if n < 0:
                return 2, 0, 0
            if n >= int(hi):  # rounded up to the next power of ten
                return 1, n // 10, x + 1
            return 1, n, x
    return 2, 0, 0


@njit(cache=True, inline="always")
def _put_int(buf, pos, n, width):
    """Write n >= 0 in decimal, zero-padded to at least width digits; returns the new position."""
    nd = 1
    t = n
    while t >= 10:
        t //= 10
        nd += 1
    if nd < width:
        nd = width
    for i in range(nd - 1, -1, -1):
        buf[pos + i] = 48 + n % 10
        n //= 10
    return pos + nd


@njit(cache=True)
def _put_cell(buf, pos, v, kind, prec, n, x):
    """Write one cell of status 1 (as Python's %d, %.{prec}f or %.{prec}g); returns the new position."""
    if kind == K_INT:
        if v < 0.0:  # %d of -0.0 is "0"
            buf[pos] = 45
            pos += 1
        return _put_int(buf, pos, n, 1)
    if math.copysign(1.0, v) < 0.0:
        buf[pos] = 45  # "-", also for -0.0 and values rounding to zero, as Python writes them
        pos += 1
    if kind == K_FIXED:
        scale = 10**prec
        pos = _put_int(buf, pos, n // scale, 1)
        buf[pos] = 46  # "."
        return _put_int(buf, pos + 1, n % scale, prec)
    if n == 0:  # %g of zero: "0"
        buf[pos] = 48
        return pos + 1
    nd = prec
    while n % 10 == 0:  # %g drops trailing zeros (and a point with nothing after it)
        n //= 10
        nd -= 1
    if -4 <= x < prec:
        if x < 0:  # 0.000ddd
            buf[pos], buf[pos + 1] = 48, 46
            pos += 2
            for _ in range(-x - 1):
                buf[pos] = 48
                pos += 1
            return _put_int(buf, pos, n, nd)
        if nd <= x + 1:  # an integer: digits then zeros
            pos = _put_int(buf, pos, n, nd)
            for _ in range(x + 1 - nd):
                buf[pos] = 48
                pos += 1
            return pos
        div = 10 ** (nd - x - 1)
        pos = _put_int(buf, pos, n // div, 1)
        buf[pos] = 46
        return _put_int(buf, pos + 1, n % div, nd - x - 1)
    div = 10 ** (nd - 1)  # d[.ddd]e+XX
    buf[pos] = 48 + n // div
    pos += 1
    if nd > 1:
        buf[pos] = 46
        pos = _put_int(buf, pos + 1, n % div, nd - 1)
    buf[pos] = 101  # "e"
    buf[pos + 1] = 45 if x < 0 else 43
    return _put_int(buf, pos + 2, abs(x), 2)


@njit(cache=True)
def _write(data, kinds, precs, buf, holes):
    """The table's text into buf; a cell Python must format is left out, its (flat index, place) in holes.

    Returns the text's length and the number of holes (more than holes has rows: the text is incomplete).
    """
    nr, nc = data.shape
    pos = 0
    n_holes = 0
    for i in range(nr):
        for j in range(nc):
            if j:
                buf[pos] = 44  # ","
                pos += 1
            v = data[i, j]
            status, n, x = _cell(v, kinds[j], precs[j])
            if status == 1:
                pos = _put_cell(buf, pos, v, kinds[j], precs[j], n, x)
            elif status == 2:
                if n_holes < holes.shape[0]:
                    holes[n_holes, 0] = i * nc + j
                    holes[n_holes, 1] = pos
                n_holes += 1
        buf[pos] = 10  # "\n"
        pos += 1
    return pos, n_holes


def _python_rows(a: np.ndarray, formats: Sequence[str]) -> str:
    """The same text from Python's % per row (the reference; formats this writer does not know)."""
    line = ",".join(formats)
    return "".join((line % tuple(r)).replace("nan", "") + "\n" for r in a.tolist())


def format_table(data: np.ndarray, formats: Sequence[str]) -> str:
    """CSV text of data (n rows, one format per column: %d, %.Nf or %.Ng), a line per row ending in \\n; NaN cells empty."""
    a = np.ascontiguousarray(data, dtype=float)
    if a.ndim != 2 or a.shape[1] != len(formats):
        raise ValueError(f"data must be (rows, {len(formats)}) for {len(formats)} formats, got shape {a.shape}")
    specs = [_parse(f) for f in formats]
    if any(s is None for s in specs):  # a format this writer does not know: Python's, row by row
        return _python_rows(a, formats)
    kinds = np.array([s[0] for s in specs], dtype=np.int64)
    precs = np.array([s[1] for s in specs], dtype=np.int64)
    # the longest cell written here: "-0.0000" and 15 digits (%g), or a sign and 19 digits (%d); a comma each
    buf = np.empty(a.shape[0] * (_CELL_BYTES * a.shape[1] + 1), dtype=np.uint8)
    holes = np.empty((min(a.size, _MAX_HOLES), 2), dtype=np.int64)
    n, n_holes = _write(a, kinds, precs, buf, holes)
    if n_holes > len(holes):  # a table full of infinities or huge numbers: Python's, row by row
        return _python_rows(a, formats)
    text = buf[:n].tobytes()
    if n_holes:  # the cells Python formats, put in their places
        flat = a.reshape(-1)
        parts, prev = [], 0
        for k, at in holes[:n_holes].tolist():
            parts += [text[prev:at], (formats[k % a.shape[1]] % flat[k]).encode()]
            prev = at
        parts.append(text[prev:])
        text = b"".join(parts)
    return text.decode("ascii")
