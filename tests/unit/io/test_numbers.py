"""Cells to floats without pandas: the values pandas.to_numeric(errors="coerce") gives.

The reference is pandas itself, on the columns whose cells it reads in its own way:
integers (``-0`` is 0.0 in a column of integers, -0.0 among floats), ``+``-signed
digits (rounded twice by pandas), underscores, non-ASCII digits, words, overflow.
"""

import numpy as np
import pandas as pd
import pytest

from calib_lib.io.numbers import to_floats

COLUMNS = [
    ["0", "-0", "12"],
    ["-0", "1.5"],
    ["0.1", "-1.4", "1.4e-3", "2E5", ".5", "5.", "-.5", "00012"],
    ["+2334789637.45791310007", "1"],  # pandas' own rounding of a "+" sign
    ["+5", "1"],
    ["9223372036854775808", "1"],  # beyond int64
    ["-1", "18446744073709551615"],
    ["99999999999999999999", "1.0"],
    ["1_000", "1"],
    ["\u0661", "1"],  # an Arabic-Indic one: Python's float reads it, pandas does not
    ["nan", "inf", "-Infinity", "", "1e", "0x10", "1 2", "1e400", "1e-400", "-1e-400"],
    ["4.9406564584124654e-324", "2.2250738585072e-308", "1"],  # subnormal
    ["0.12345678901234567", "-1.2345678901234567e-05", "123456789012345678.5"],
]


def pandas_floats(cells):
    return pd.to_numeric(pd.Series(cells, dtype=str), errors="coerce").to_numpy(dtype=float)


def same_bits(a, b) -> bool:
    """Equal floats with equal signs of zero, NaN where the other is NaN."""
    return bool(np.all((a.view(np.int64) == b.view(np.int64)) | (np.isnan(a) & np.isnan(b))))


@pytest.mark.parametrize("cells", COLUMNS)
def test_a_column_reads_as_pandas_reads_it(cells):
    assert same_bits(to_floats(cells), pandas_floats(cells))


def test_full_precision_numbers_read_as_pandas_reads_them():
    rng = np.random.default_rng(0)
    values = rng.standard_normal(20000) * 10.0 ** rng.integers(-300, 300, 20000)
    cells = [repr(v) for v in values.tolist()]
    assert same_bits(to_floats(cells), pandas_floats(cells))
    assert same_bits(to_floats(cells), values)  # repr round-trips
