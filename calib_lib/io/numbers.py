"""Text cells to floats, the values ``pandas.to_numeric(cells, errors="coerce")`` gives.

Without importing pandas for the cells of ordinary files: pandas parses a plain
decimal (``-?digits[.digits][e[+-]digits]``, ASCII, no leading ``+``) correctly
rounded, as ``float`` does, and a column of plain integers that fit int64 as
integers (so ``-0`` is 0.0). Any other column (a cell signed ``+``, an integer
beyond int64, a cell that is not a number) is read by pandas itself, imported
then: its quirks (``+``-signed digits rounded twice, underscores and non-ASCII
digits refused) and so the file's values and error messages stay exactly theirs.
"""

from __future__ import annotations

import re

import numpy as np

PLAIN = re.compile(r"-?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?")
INTEGER = re.compile(r"-?[0-9]+")
INT64 = (-(2**63), 2**63 - 1)
SMALLEST_NORMAL = np.finfo(float).tiny  # below it, pandas' parser may round otherwise


def to_floats(cells: list[str]) -> np.ndarray:
    """The cells as float64 (N,), NaN where one is not a number."""
    if all(map(PLAIN.fullmatch, cells)):
        if all(map(INTEGER.fullmatch, cells)):
            integers = [int(cell) for cell in cells]
            if INT64[0] <= min(integers) and max(integers) <= INT64[1]:
                return np.array(integers, dtype=float)
        else:
            values = np.array([float(cell) for cell in cells])
            magnitude = np.abs(values)
            if not np.any((magnitude < SMALLEST_NORMAL) & (magnitude > 0)):
                return values
    import pandas as pd  # only for a column of unusual cells

    return pd.to_numeric(pd.Series(cells, dtype=str), errors="coerce").to_numpy(dtype=float)
