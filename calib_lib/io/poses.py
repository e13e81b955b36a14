"""Static poses: CSV with ``q1..q6,x,y,z`` and optional ``group``, ``split``, ``time``.

Angles in the declared angle_unit, positions in the declared length_unit,
``group`` an integer (e.g. the waypoint), ``split`` ``train`` or ``test``,
``time`` in s; a header may write these units after the name (``q1 [deg]``,
``x (mm)``, ``time (s)``), any other unit is an error. Rows keep the file order;
extra columns are ignored.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from calib_lib.errors import DatasetError
from calib_lib.files import write_text
from calib_lib.io.csv_streams import XYZ, columns_array, frame_text, locators
from calib_lib.io.records import StaticSamples, frozen_array
from calib_lib.io.table import (
    Table,
    check_units,
    numbered_columns,
    read_table,
    require_columns,
)
from calib_lib.io.validate import check_angles, check_lengths, unit_factor, writer_arrays

SPLITS = ("train", "test")


def read_poses(
    path, angle_unit: str = "rad", length_unit: str = "mm", n_joints: int = 6
) -> StaticSamples:
    """Static samples q (N, n) rad, xyz (N, 3) m, group, optional split, time.

    Without a group column each pose is its own group (0, 1, ...).
    """
    table = read_table(Path(path), delimiter=",")
    names = numbered_columns(table, "q", 1, n_joints)
    require_columns(table, XYZ)
    check_units(table, names, angle_unit, "angle_unit")
    check_units(table, XYZ, length_unit, "length_unit")
    check_units(table, ["time"], "s", "time")
    cell, _ = locators(table, names)
    q = check_angles(table.path, columns_array(table, names), angle_unit, cell)
    _, row = locators(table, XYZ)
    xyz = check_lengths(table.path, columns_array(table, XYZ), length_unit, row)
    has = set(table.columns).__contains__
    return StaticSamples(
        frozen_array(q),
        frozen_array(xyz),
        _groups(table) if has("group") else frozen_array(np.arange(len(q)), dtype=np.int64),
        _splits(table) if has("split") else None,
        frozen_array(table.numeric("time")) if has("time") else None,
        table.path,
    )


def _groups(table: Table) -> np.ndarray:
    values = table.numeric("group")
    fractional = np.flatnonzero(values != np.round(values))
    if fractional.size:
        raise DatasetError(
            table.path,
            f"{table.where(fractional[0], 'group')}: group "
            f"{values[fractional[0]]:g} is not an integer",
        )
    return frozen_array(values, dtype=np.int64)


def _splits(table: Table) -> np.ndarray:
    values = table.frame["split"].str.lower()
    bad = np.flatnonzero(~values.isin(SPLITS).to_numpy())
    if bad.size:
        raise DatasetError(
            table.path,
            f"{table.where(bad[0], 'split')}: "
            f"{table.frame['split'].iloc[bad[0]]!r} is not one of "
            f"{', '.join(SPLITS)}",
        )
    return frozen_array(values.to_numpy(dtype=str), dtype=str)


def write_poses(
    path,
    q,
    xyz,
    group=None,
    split=None,
    time=None,
    angle_unit: str = "rad",
    length_unit: str = "mm",
) -> Path:
    """Write q (N, n) rad and xyz (N, 3) m (and optional columns) in the file's units."""
    path = Path(path)
    q = np.asarray(q, dtype=float)
    if q.ndim != 2:
        raise DatasetError(path, f"q: expected shape (N, n), got {q.shape}")
    _, q = writer_arrays(path, np.zeros(len(q)), q, q.shape[1], "q")
    _, xyz = writer_arrays(path, np.zeros(len(q)), xyz, 3, "xyz")
    q = q / unit_factor(path, angle_unit, "angle")
    xyz = xyz / unit_factor(path, length_unit, "length")
    columns = {f"q{i + 1}": q[:, i] for i in range(q.shape[1])}
    columns |= dict(zip(XYZ, xyz.T, strict=True))
    for name, values in (("group", group), ("split", split), ("time", time)):
        if values is not None:
            columns[name] = _optional_column(path, name, values, len(q))
    return write_text(path, frame_text(columns))


def _optional_column(path: Path, name: str, values, n: int) -> np.ndarray:
    values = np.asarray(values)
    if values.shape != (n,):
        raise DatasetError(path, f"{name}: expected shape ({n},), got {values.shape}")
    if name == "split":
        if not np.isin(values.astype(str), SPLITS).all():
            raise DatasetError(path, f"split: values must be {' or '.join(SPLITS)}")
        return values.astype(str)
    values = values.astype(float)
    if not np.all(np.isfinite(values)):
        raise DatasetError(path, f"{name}: contains NaN or inf")
    if name == "group":
        if np.any(values != np.round(values)):
            raise DatasetError(path, "group: values must be integers")
        return values.astype(np.int64)
    return values
