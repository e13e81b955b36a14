"""Converter for the real UR5 dataset of Jacobi (2025) into a static dataset.

Source CSV columns: step_order, x_t, y_t, z_t (commanded position, mm),
x_dif, y_dif, z_dif (target minus measured, mm), joint_1..joint_6 (commanded
angles, degrees). Written: poses.csv with q1..q6 in deg (the source's unit,
no rounding), x, y, z = target - dif in mm, group = step_order (one group per
pose), and dataset.yaml (static, robot ur5, tool [0, 0, 0.031] m, measured).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from calib_lib.errors import DatasetError
from calib_lib.io.csv_streams import columns_array
from calib_lib.io.dataset import write_dataset_yaml
from calib_lib.io.poses import write_poses
from calib_lib.io.table import read_table, require_columns
from calib_lib.io.validate import ANGLE_UNITS

NAME = "ur5-jacobi2025"
CITATION = (
    'Jacobi, P. (2025), "A Hybrid Error Compensation Method for Enhancing the Pose '
    "Accuracy of Serial Industrial Robots\", Master's thesis, Tsinghua University; "
    "data: github.com/pauljac7700/serial_robots_datasets (MIT licence)"
)
TARGET = ["x_t", "y_t", "z_t"]
DIF = ["x_dif", "y_dif", "z_dif"]
JOINTS = [f"joint_{i}" for i in range(1, 7)]


def convert_jacobi(src_csv, out_folder, tool_offset_m=(0.0, 0.0, 0.031)) -> Path:
    """Write the static dataset (poses.csv, dataset.yaml) to out_folder; returns the folder."""
    table = read_table(Path(src_csv), delimiter=",")
    require_columns(table, ["step_order", *TARGET, *DIF, *JOINTS])
    step = table.numeric("step_order")
    if np.any(step != np.round(step)):
        raise DatasetError(table.path, "step_order holds values that are not integers")
    measured_mm = columns_array(table, TARGET) - columns_array(table, DIF)
    q_rad = columns_array(table, JOINTS) * ANGLE_UNITS["deg"]
    out = Path(out_folder)
    write_poses(
        out / "poses.csv",
        q_rad,
        measured_mm * 1e-3,
        group=step.astype(np.int64),
        angle_unit="deg",
        length_unit="mm",
    )
    write_dataset_yaml(
        out,
        {
            "name": NAME,
            "kind": "static",
            "robot": "ur5",
            "tool_offset_m": [float(v) for v in tool_offset_m],
            "poses": {"file": "poses.csv", "angle_unit": "deg", "length_unit": "mm"},
            "source": "measured",
            "citation": CITATION,
        },
    )
    return out
