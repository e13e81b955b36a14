"""Static poses: CSV with ``q1..q6,x,y,z`` and optional ``group``, ``split``, ``time``,
``pose`` and ``cycle``, and the optional channels of ``calib_lib.io.channels``
(``temperature_c``, a 6-DoF probe's ``qw,qx,qy,qz`` or the orientation form of
dataset.yaml, ``sigma_pos_mm``, ``sigma_rot_deg``, ``sigma_x_mm,sigma_y_mm,sigma_z_mm``).

Angles in the declared angle_unit, positions in the declared length_unit,
``group`` an integer (e.g. the waypoint), ``split`` ``train`` or ``test``,
``time`` in s; ``pose`` (a name: letters, digits, ``.``, ``_``, ``-``, e.g.
P1) and ``cycle`` (an integer from 1) label the visits of a repeated-pose
test such as ISO 9283 and come together, each (pose, cycle) once; without a
group column the pose is the group. a header may write these units after the name (``q1 [deg]``,
``x (mm)``, ``time (s)``), any other unit is an error. Rows keep the file order;
extra columns are ignored.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from calib_lib.errors import DatasetError
from calib_lib.files import write_text
from calib_lib.io.channels import channel_columns, read_channels
from calib_lib.io.csv_streams import XYZ, columns_array, frame_text, locators
from calib_lib.io.orientation_forms import QUATERNION_FORM, OrientationForm
from calib_lib.io.records import NO_CHANNELS, Channels, StaticSamples, frozen_array
from calib_lib.io.table import (
    Table,
    check_units,
    numbered_columns,
    read_table,
    require_columns,
)
from calib_lib.io.validate import check_angles, check_lengths, unit_factor, writer_arrays

SPLITS = ("train", "test")
POSE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,39}")


def read_poses(
    path,
    angle_unit: str = "rad",
    length_unit: str = "mm",
    n_joints: int = 6,
    orientation: OrientationForm = QUATERNION_FORM,
) -> StaticSamples:
    """Static samples q (N, n) rad, xyz (N, 3) m, group, optional split, time; a probe's
    orientation in the columns of ``orientation`` (``calib_lib.io.orientation_forms``).

    Without a group column the ``pose`` column is the group (poses numbered
    in the order they first appear), without either each row is its own
    group (0, 1, ...).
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
    labels = _labels(table)
    if has("group"):
        group = _groups(table)
    elif labels is not None:
        group = frozen_array(_first_appearance(labels[0]), dtype=np.int64)
    else:
        group = frozen_array(np.arange(len(q)), dtype=np.int64)
    return StaticSamples(
        frozen_array(q),
        frozen_array(xyz),
        group,
        _splits(table) if has("split") else None,
        frozen_array(table.numeric("time")) if has("time") else None,
        table.path,
        read_channels(table, orientation),
    )


def read_pose_labels(path) -> tuple[np.ndarray, np.ndarray] | None:
    """(pose (N,) str, cycle (N,) int) of a static poses CSV, None without those columns."""
    return _labels(read_table(Path(path), delimiter=","))


def _first_appearance(names: np.ndarray) -> np.ndarray:
    """Integer codes 0, 1, ... of names in the order they first appear."""
    codes: dict[str, int] = {}
    return np.array([codes.setdefault(name, len(codes)) for name in names])


def _labels(table: Table) -> tuple[np.ndarray, np.ndarray] | None:
    has = [name in table.columns for name in ("pose", "cycle")]
    if not any(has):
        return None
    if not all(has):
        given, missing = ("pose", "cycle") if has[0] else ("cycle", "pose")
        raise DatasetError(
            table.path, f"column {given!r} needs a {missing!r} column too (they label one visit)"
        )
    names = table.cells["pose"]
    bad = [i for i, name in enumerate(names) if not POSE_NAME.fullmatch(name)]
    if bad:
        raise DatasetError(
            table.path,
            f"{table.where(bad[0], 'pose')}: pose name {names[bad[0]]!r}: use up to 40 "
            "letters, digits, '.', '_' and '-'",
        )
    cycles = table.numeric("cycle")
    bad = np.flatnonzero((cycles != np.round(cycles)) | (cycles < 1))
    if bad.size:
        raise DatasetError(
            table.path,
            f"{table.where(bad[0], 'cycle')}: cycle {cycles[bad[0]]:g} is not an integer from 1",
        )
    seen: dict[tuple[str, int], int] = {}
    for row, key in enumerate(zip(names, cycles.astype(np.int64).tolist(), strict=True)):
        if key in seen:
            raise DatasetError(
                table.path,
                f"line {table.lines[row]}: pose {key[0]} cycle {key[1]} appears twice "
                f"(first on line {table.lines[seen[key]]})",
            )
        seen[key] = row
    return frozen_array(names, dtype=str), frozen_array(cycles, dtype=np.int64)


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
    values = [cell.lower() for cell in table.cells["split"]]
    bad = [row for row, value in enumerate(values) if value not in SPLITS]
    if bad:
        raise DatasetError(
            table.path,
            f"{table.where(bad[0], 'split')}: "
            f"{table.cells['split'][bad[0]]!r} is not one of "
            f"{', '.join(SPLITS)}",
        )
    return frozen_array(values, dtype=str)


def write_poses(
    path,
    q,
    xyz,
    group=None,
    split=None,
    time=None,
    angle_unit: str = "rad",
    length_unit: str = "mm",
    pose=None,
    cycle=None,
    channels: Channels = NO_CHANNELS,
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
    if (pose is None) != (cycle is None):
        raise DatasetError(path, "pose and cycle: give both or neither")
    optional = (
        ("group", group),
        ("split", split),
        ("time", time),
        ("pose", pose),
        ("cycle", cycle),
    )
    for name, values in optional:
        if values is not None:
            columns[name] = _optional_column(path, name, values, len(q))
    columns |= channel_columns(path, channels, len(q))
    return write_text(path, frame_text(columns))


def _optional_column(path: Path, name: str, values, n: int) -> np.ndarray:
    values = np.asarray(values)
    if values.shape != (n,):
        raise DatasetError(path, f"{name}: expected shape ({n},), got {values.shape}")
    if name == "split":
        if not np.isin(values.astype(str), SPLITS).all():
            raise DatasetError(path, f"split: values must be {' or '.join(SPLITS)}")
        return values.astype(str)
    if name == "pose":
        values = values.astype(str)
        if not all(POSE_NAME.fullmatch(v) for v in values):
            raise DatasetError(path, "pose: names of letters, digits, '.', '_' and '-'")
        return values
    values = values.astype(float)
    if not np.all(np.isfinite(values)):
        raise DatasetError(path, f"{name}: contains NaN or inf")
    if name in ("group", "cycle"):
        if np.any(values != np.round(values)) or (name == "cycle" and np.any(values < 1)):
            raise DatasetError(
                path, f"{name}: values must be integers" + (" from 1" if name == "cycle" else "")
            )
        return values.astype(np.int64)
    return values
