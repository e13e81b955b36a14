"""Generic CSV streams: joints ``time,q1..q6`` and tracker ``time,x,y,z``.

Time in s (robot/PC clock for joints, tracker clock for the tracker), angles in
the declared angle_unit, positions in the declared length_unit; a header may
write them after the name (``Time (s)``, ``q1 [deg]``, ``x [mm]``), and any other
unit there is an error. Extra columns are ignored. Writers write full float
precision (shortest round-trip repr).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from calib_lib.files import write_text
from calib_lib.io.channels import channel_columns, read_channels
from calib_lib.io.orientation_forms import QUATERNION_FORM, OrientationForm
from calib_lib.io.records import NO_CHANNELS, Channels, JointStream, TrackerStream
from calib_lib.io.table import Table, check_units, numbered_columns, read_table, require_columns
from calib_lib.io.validate import (
    check_angles,
    check_times,
    joint_stream,
    tracker_stream,
    unit_factor,
    writer_arrays,
)

XYZ = ["x", "y", "z"]
INSIDE_COLUMN = "inside_measured_range"  # 1/0 beside a prediction: within the model's domain


def columns_array(table: Table, names: list[str]) -> np.ndarray:
    """Numeric columns side by side, (N, len(names)), each cell validated."""
    return np.column_stack([table.numeric(name) for name in names])


def locators(table: Table, names: list[str]):
    """(cell locator, row locator) naming file lines and the given columns."""
    return (lambda row, col: table.where(row, names[col]), lambda row: f"line {table.lines[row]}")


def read_joints_csv(path: Path, angle_unit: str, n_joints: int) -> JointStream:
    """Joints from a ``time,q1..qn`` CSV, angles in angle_unit, -> s and rad."""
    table = read_table(path, delimiter=",")
    require_columns(table, ["time"])
    names = numbered_columns(table, "q", 1, n_joints)
    check_units(table, ["time"], "s", "time")
    check_units(table, names, angle_unit, "angle_unit")
    cell, row = locators(table, names)
    return joint_stream(
        table.path, table.numeric("time"), columns_array(table, names), angle_unit, cell, row
    )


def read_tracker_csv(
    path: Path, length_unit: str, orientation: OrientationForm = QUATERNION_FORM
) -> TrackerStream:
    """Tracker positions from a ``time,x,y,z`` CSV, in length_unit, -> s and m.

    The optional channels of ``calib_lib.io.channels`` (temperature_c, the
    probe orientation in the form ``orientation``, the sigmas) are read with them.
    """
    table = read_table(path, delimiter=",")
    require_columns(table, ["time", *XYZ])
    check_units(table, ["time"], "s", "time")
    check_units(table, XYZ, length_unit, "length_unit")
    _, row = locators(table, XYZ)
    return tracker_stream(
        table.path,
        table.numeric("time"),
        columns_array(table, XYZ),
        length_unit,
        row,
        channels=read_channels(table, orientation),
    )


def frame_text(columns: dict[str, np.ndarray], sep: str = ",") -> str:
    """Delimited text of columns with a header line, as pandas' ``to_csv`` writes it: floats
    at full precision (shortest round-trip repr), NaN as an empty cell, other values by str,
    a cell quoted only where it holds the separator, a quote or a line break."""
    cells = []
    for values in columns.values():
        values = np.asarray(values)
        if values.dtype.kind == "f":
            text = values.astype(str)
            text[np.isnan(values)] = ""
            cells.append(text.tolist())
        else:
            cells.append([str(value) for value in values.tolist()])
    out = io.StringIO()
    writer = csv.writer(out, delimiter=sep, lineterminator="\n", quoting=csv.QUOTE_MINIMAL)
    writer.writerow(columns)
    writer.writerows(zip(*cells, strict=True))
    return out.getvalue()


def write_joints_csv(path: Path, t, q, angle_unit: str, n_joints: int) -> Path:
    """Write t (N,) s and q (N, n) rad as ``time,q1..qn`` in angle_unit."""
    t, q = writer_arrays(path, t, q, n_joints, "q")
    q = q / unit_factor(path, angle_unit, "angle")
    return write_text(
        path, frame_text({"time": t} | {f"q{i + 1}": q[:, i] for i in range(n_joints)})
    )


def write_tracker_csv(
    path: Path, t, xyz, length_unit: str, channels: Channels = NO_CHANNELS
) -> Path:
    """Write t (N,) s and xyz (N, 3) m as ``time,x,y,z`` in length_unit (and the channels)."""
    t, xyz = writer_arrays(path, t, xyz, 3, "xyz")
    xyz = xyz / unit_factor(path, length_unit, "length")
    columns = {"time": t} | dict(zip(XYZ, xyz.T, strict=True))
    return write_text(path, frame_text(columns | channel_columns(path, channels, len(t))))


def read_joint_angles(path, angle_unit: str = "rad", n_joints: int = 6) -> np.ndarray:
    """Joint angles (N, n) in rad from a CSV with columns q1..qn, in file order.

    A time column, and any other, is allowed and ignored; rows keep their order
    (``read_joint_conditions`` reads the temperature and time).
    """
    table = read_table(Path(path), delimiter=",")
    names = numbered_columns(table, "q", 1, n_joints)
    check_units(table, names, angle_unit, "angle_unit")
    cell, _ = locators(table, names)
    return check_angles(table.path, columns_array(table, names), angle_unit, cell)


def read_joint_conditions(path) -> dict:
    """The optional ``temperature_c`` (deg C) and ``time`` (s) columns of a joints CSV.

    {"temperature": (N,) or None, "time": (N,) or None}, rows in file order;
    DatasetError naming the file and line for an implausible temperature or a time stamp
    beyond +-1e10 s (``validate.MAX_TIME_S``).
    """
    table = read_table(Path(path), delimiter=",")
    check_units(table, ["time"], "s", "time")
    time = table.numeric("time") if "time" in table.columns else None
    if time is not None:
        check_times(table.path, time, locators(table, ["time"])[1])
    return {"temperature": read_channels(table).temperature, "time": time}


def write_positions(path, xyz, length_unit: str = "mm", decimals: int = 6, inside=None) -> Path:
    """Write positions xyz (N, 3) in m as ``x,y,z`` in length_unit, fixed decimals.

    inside: (N,) bool or None; when given, a column ``inside_measured_range`` (1 or 0: the
    row lies within the model's measured ranges, ``calibrate.domain``).
    A result that is not finite is an error (DatasetError naming path), never a table.
    """
    _, xyz = writer_arrays(Path(path), np.zeros(len(xyz)), xyz, 3, "xyz")
    xyz = xyz / unit_factor(Path(path), length_unit, "length")
    cell = f"%.{decimals}f"  # as pandas' to_csv(float_format=...) writes it
    rows = [",".join(cell % value for value in row) for row in xyz.tolist()]
    header = ",".join(XYZ)
    if inside is not None:
        header += f",{INSIDE_COLUMN}"
        rows = [f"{row},{int(flag)}" for row, flag in zip(rows, inside, strict=True)]
    return write_text(path, "".join(f"{line}\n" for line in [header, *rows]))
