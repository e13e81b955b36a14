"""How a 6-DoF probe's orientation is written in a data file: dataset.yaml's ``orientation``.

The probe's rotation R (probe frame to tracker frame) comes in one of three forms:

- ``quaternion`` (the default, no key needed): columns ``qw, qx, qy, qz``,
  a unit quaternion, scalar first;
- ``euler``: three angles (``unit`` deg or rad) in columns ``angle1, angle2,
  angle3``, the turns about the axes of ``sequence`` (three letters of x, y,
  z, two neighbours never equal: ``xyz``, ``zyx``, ``zxz``, ...) in that
  order. ``axes: extrinsic`` turns about the tracker's fixed axes, so
  sequence ``xyz`` is R = Rz(angle3) Ry(angle2) Rx(angle1) (roll, pitch,
  yaw); ``axes: intrinsic`` turns about the moving axes, so ``xyz`` is
  R = Rx(angle1) Ry(angle2) Rz(angle3). (scipy's Rotation.from_euler writes
  the same as lower-case "xyz" and upper-case "XYZ".)
- ``rotvec``: a rotation vector (axis times angle, ``unit`` deg or rad) in
  columns ``rx, ry, rz``.

``columns`` (three names) renames the euler or rotvec columns, e.g. a tracker
export's ``[Rx, Ry, Rz]`` (header names match case-insensitively, and a header
may write the unit after the name, ``angle1 [deg]``). In dataset.yaml::

    orientation: {form: euler, sequence: xyz, axes: extrinsic, unit: deg}

``form_of`` checks the mapping (DatasetError naming dataset.yaml);
``quaternions`` turns the file's columns into unit quaternions (w, x, y, z).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from calib_lib.errors import DatasetError
from calib_lib.io.table import normalize_name
from calib_lib.robot.geometry import matrix_quaternions, rotate, rotation_vector_matrices

FORMS = ("quaternion", "euler", "rotvec")
AXES = ("extrinsic", "intrinsic")
UNITS = ("deg", "rad")
KEYS = {
    "quaternion": ("form",),
    "euler": ("form", "sequence", "axes", "unit", "columns"),
    "rotvec": ("form", "unit", "columns"),
}
DEFAULT_COLUMNS = {
    "quaternion": ("qw", "qx", "qy", "qz"),
    "euler": ("angle1", "angle2", "angle3"),
    "rotvec": ("rx", "ry", "rz"),
}


@dataclass(frozen=True)
class OrientationForm:
    """An orientation convention: form, euler sequence (lower case) and axes, unit, columns."""

    form: str = "quaternion"
    sequence: str = ""
    axes: str = ""
    unit: str = "rad"
    columns: tuple[str, ...] = DEFAULT_COLUMNS["quaternion"]


QUATERNION_FORM = OrientationForm()


def form_of(path, entry, where: str = "poses.orientation") -> OrientationForm:
    """The convention of a dataset.yaml ``orientation`` mapping (None: quaternions);
    DatasetError naming ``path`` (and the key ``where``) for a bad or incomplete one."""
    if entry is None:
        return QUATERNION_FORM
    if not isinstance(entry, dict):
        raise DatasetError(path, f"{where}: expected a mapping {{form: ..., ...}}, got {entry!r}")
    form = entry.get("form")
    if form not in FORMS:
        raise DatasetError(path, f"{where}.form {form!r} is not one of {', '.join(FORMS)}")
    unknown = sorted(set(entry) - set(KEYS[form]), key=str)
    if unknown:
        raise DatasetError(
            path,
            f"{where}: unknown key {unknown[0]!r} for form {form}; allowed: "
            f"{', '.join(KEYS[form])}",
        )
    if form == "quaternion":
        return QUATERNION_FORM
    for key in KEYS[form][1:-1]:
        if key not in entry:
            raise DatasetError(path, f"{where}: form {form} needs key {key!r}")
    unit = entry["unit"]
    if unit not in UNITS:
        raise DatasetError(path, f"{where}.unit {unit!r} is not one of {', '.join(UNITS)}")
    columns = entry.get("columns", DEFAULT_COLUMNS[form])
    if (
        not isinstance(columns, list | tuple)
        or len(columns) != 3
        or not all(isinstance(c, str) and c for c in columns)
        or len(set(columns)) != 3
    ):
        raise DatasetError(path, f"{where}.columns: expected 3 different names, got {columns!r}")
    columns = tuple(normalize_name(c) for c in columns)  # as the table's header names
    if len(set(columns)) != 3:
        raise DatasetError(path, f"{where}.columns: expected 3 different names, got {columns!r}")
    if form == "rotvec":
        return OrientationForm(form, unit=unit, columns=columns)
    sequence, axes = entry["sequence"], entry["axes"]
    if axes not in AXES:
        raise DatasetError(path, f"{where}.axes {axes!r} is not one of {', '.join(AXES)}")
    text = sequence.lower() if isinstance(sequence, str) else ""
    if not (
        len(text) == 3 and set(text) <= set("xyz") and text[0] != text[1] and text[1] != text[2]
    ):
        raise DatasetError(
            path,
            f"{where}.sequence {sequence!r}: expected three axes of x, y, z, neighbours "
            "different (e.g. xyz, zyx, zxz)",
        )
    return OrientationForm(form, text, axes, unit, columns)


def quaternions(form: OrientationForm, values) -> np.ndarray:
    """Unit quaternions (N, 4) (w, x, y, z) of euler angles or rotation vectors (N, 3)."""
    values = np.asarray(values, dtype=float) * (math.pi / 180 if form.unit == "deg" else 1.0)
    if form.form == "rotvec":
        return matrix_quaternions(rotation_vector_matrices(values))
    rotations = []
    for angles in values:
        pairs = zip(form.sequence, angles, strict=True)
        turns = [rotate(axis, angle)[:3, :3] for axis, angle in pairs]
        if form.axes == "extrinsic":  # fixed axes: each later turn applies on the left
            turns = turns[::-1]
        rotations.append(turns[0] @ turns[1] @ turns[2])
    return matrix_quaternions(np.array(rotations).reshape(-1, 3, 3))
