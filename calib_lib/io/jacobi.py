"""Static poses from the CSV of the real UR5 dataset of Jacobi (2025), read in place.

``poses: {format: jacobi}`` in dataset.yaml. Columns: step_order (pose index),
x_t, y_t, z_t (commanded position), x_dif, y_dif, z_dif (target minus
measured), joint_1..joint_n (commanded angles), in the declared length_unit
and angle_unit (the original file: mm and deg). Returned: q rad, xyz =
target - dif in m, group = step_order; no split, no time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from calib_lib.errors import DatasetError
from calib_lib.io.csv_streams import columns_array, locators
from calib_lib.io.records import StaticSamples, frozen_array
from calib_lib.io.table import check_units, numbered_columns, read_table, require_columns
from calib_lib.io.validate import check_angles, check_lengths

TARGET = ["x_t", "y_t", "z_t"]
DIF = ["x_dif", "y_dif", "z_dif"]


def read_jacobi(
    path, angle_unit: str = "deg", length_unit: str = "mm", n_joints: int = 6
) -> StaticSamples:
    """Static poses q (N, n) rad, xyz (N, 3) m and group = step_order from a Jacobi CSV."""
    table = read_table(Path(path), delimiter=",")
    require_columns(table, ["step_order", *TARGET, *DIF])
    joints = numbered_columns(table, "joint_", 1, n_joints)
    check_units(table, joints, angle_unit, "angle_unit")
    check_units(table, TARGET + DIF, length_unit, "length_unit")
    step = table.numeric("step_order")
    if np.any(step != np.round(step)):
        raise DatasetError(table.path, "step_order holds values that are not integers")
    cell, _ = locators(table, joints)
    q = check_angles(table.path, columns_array(table, joints), angle_unit, cell)
    measured = columns_array(table, TARGET) - columns_array(table, DIF)
    xyz = check_lengths(table.path, measured, length_unit, locators(table, joints)[1])
    return StaticSamples(
        q=frozen_array(q),
        xyz=frozen_array(xyz),
        group=frozen_array(step, dtype=np.int64),
        split=None,
        time=None,
        path=table.path,
    )
