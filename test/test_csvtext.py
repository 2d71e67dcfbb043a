"""The compiled CSV writer (trials/csvtext.py) against Python's own ``fmt % value``, cell for cell."""

from __future__ import annotations

import numpy as np
import pytest

from rotochute_sim.trials.csvtext import format_table

#: values a formatter gets wrong first: signed zeros, exact binary ties (0.0625, 2.5), decimal
#: near-ties (0.0015 is below its tie in binary), the %g switch to exponents at 1e-4 and 10^P,
#: rounding up to the next power of ten, the limits of the fast path (2^52, 1e+-300), subnormals
SPECIAL = np.array(
    [
        0.0,
        -0.0,
        0.5,
        1.5,
        2.5,
        0.0625,
        0.0005,
        0.0015,
        0.1,
        1 / 3,
        2 / 3,
        9.9999999995,
        99999.99995,
        0.00009999999999,
        0.000099999999995,
        1e-4,
        1e-5,
        1e9,
        1e10,
        9999999999.5,
        9999999999.4,
        999999999.95,
        123456789012.0,
        1e15,
        1e16,
        2.0**52,
        2.0**53,
        1e300,
        1.5e300,
        1e-300,
        9e-301,
        5e-324,
        1.7976931348623157e308,
        np.nan,
        np.inf,
    ]
)


def _python(data: np.ndarray, formats: list[str]) -> str:
    """The writer it replaces: Python's % per row, "nan" cells emptied."""
    line = ",".join(formats)
    return "".join((line % tuple(r)).replace("nan", "") + "\n" for r in data.tolist())


def _values(seed: int = 0, n: int = 20000) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.concatenate(
        [
            10.0 ** rng.uniform(-320, 300, n) * rng.choice([-1.0, 1.0], n),  # every magnitude
            rng.uniform(-3000.0, 3000.0, n),  # marker coordinates, mm
            rng.normal(0.0, 1e-3, n),  # small states near rest
            np.round(rng.uniform(-100.0, 100.0, n), 3),  # decimals that sit on the %.3f/%.6f grid
            rng.integers(-(10**6), 10**6, n) / 8.0,  # exact binary ties of %.1f and %.2f
            rng.integers(0, 10**11, n).astype(float),  # whole numbers around %.10g's 10 digits
            SPECIAL,
            -SPECIAL,
        ]
    )


@pytest.mark.parametrize("fmt", ["%.3f", "%.6f", "%.9g", "%.10g", "%.1f", "%.2f", "%.15f", "%.1g", "%.15g"])
def test_cells_are_pythons_to_the_byte(fmt):
    v = _values()
    assert format_table(v.reshape(-1, 1), [fmt]) == _python(v.reshape(-1, 1), [fmt])


def test_integers_are_pythons_to_the_byte():
    v = _values()
    v = np.concatenate([np.trunc(v[np.abs(v) < 1e18]), [2.0**62, -(2.0**63), 3.5, -3.5, -0.0]])
    assert format_table(v.reshape(-1, 1), ["%d"]) == _python(v.reshape(-1, 1), ["%d"])


def test_rows_of_mixed_columns_with_empty_cells():
    """A markers.csv-like table: frame, time and coordinates, NaN where occluded; and a table of no rows."""
    rng = np.random.default_rng(3)
    data = np.column_stack([np.arange(500.0), np.arange(500) / 500.0, rng.normal(0, 300, (500, 6))])
    data[rng.random(data.shape) < 0.1] = np.nan
    data[:, 0] = np.arange(500.0)
    formats = ["%d", "%.6f", "%.3f", "%.3f", "%.3f", "%.10g", "%.10g", "%.10g"]
    text = format_table(data, formats)
    assert text == _python(data, formats)
    assert ",," in text  # the empty cells are there
    assert format_table(np.zeros((0, 3)), ["%.3f"] * 3) == ""


def test_unknown_format_falls_back_to_python_and_bad_shapes_are_refused():
    data = np.array([[1.25, -3.0], [np.nan, 7.5]])
    assert format_table(data, ["%8.2e", "%.3f"]) == _python(data, ["%8.2e", "%.3f"])
    with pytest.raises(ValueError, match="2 formats"):
        format_table(data[:, :1], ["%.3f", "%.3f"])


def test_a_table_mostly_python_cells_is_still_pythons():
    """More cells than the writer leaves to Python (infinities, values beyond 1e300): the whole table by Python."""
    data = np.full((3000, 3), np.inf)
    data[::2, 1] = 1e305
    data[::3, 2] = 1.25
    formats = ["%.3f", "%.10g", "%.6f"]
    assert format_table(data, formats) == _python(data, formats)
