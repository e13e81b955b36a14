"""Optional measured channels of a tracker sample, beside its position.

- ``temperature_c``: air or robot temperature at the sample (degrees Celsius),
  from the tracker's weather station or a sensor on the arm;
- ``qw, qx, qy, qz``: the measured orientation of a 6-DoF probe (Leica T-Mac,
  T-Frame) as a unit quaternion in the tracker frame, scalar first;
- ``sigma_pos_mm``, ``sigma_rot_deg``: the 1-sigma uncertainty of the
  sample's position (per axis, mm) and orientation (per axis, degrees);
- ``sigma_x_mm, sigma_y_mm, sigma_z_mm``: the 1-sigma uncertainty of the
  position along each tracker axis (mm, any positive finite value; a tracker
  export's std_x, std_y, std_z), which weigh the x, y, z residuals of every
  geometric fit (geometric, auto, the geometric stage of hybrid).

Every channel is optional and comes whole (all four quaternion columns or
none, all three per-axis sigmas or none). The orientation may also be
written as euler angles or a rotation vector (``calib_lib.io.orientation_forms``,
declared in dataset.yaml); it is read as quaternions. ``read_channels``
returns them in SI units (degrees Celsius, rad, m);
``channel_columns`` turns them back into file columns; ``with_default_sigmas``
fills absent uncertainties with dataset.yaml's defaults.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from calib_lib.errors import DatasetError
from calib_lib.io.orientation_forms import QUATERNION_FORM, OrientationForm, quaternions
from calib_lib.io.records import Channels, frozen_array
from calib_lib.io.table import Table, check_units

QUATERNION = ("qw", "qx", "qy", "qz")
SIGMA_XYZ = ("sigma_x_mm", "sigma_y_mm", "sigma_z_mm")
TEMPERATURE_RANGE_C = (-50.0, 150.0)
QUATERNION_NORM_TOL = 1e-3  # |norm - 1| allowed in a file (rounded exports), then normalised
MAX_SIGMA_POS_MM = 10.0
MAX_SIGMA_ROT_DEG = 10.0


def read_channels(table: Table, form: OrientationForm = QUATERNION_FORM) -> Channels:
    """The optional channels of a table, the orientation written in ``form``;
    DatasetError naming the file, line and column."""
    orientation = _orientation(table, form)
    temperature = _bounded(table, "temperature_c", *TEMPERATURE_RANGE_C, "deg C")
    sigma_pos = _bounded(table, "sigma_pos_mm", 0.0, MAX_SIGMA_POS_MM, "mm", positive=True)
    sigma_rot = _bounded(table, "sigma_rot_deg", 0.0, MAX_SIGMA_ROT_DEG, "deg", positive=True)
    sigma_xyz = _sigma_xyz(table)
    return Channels(
        temperature,
        orientation,
        None if sigma_pos is None else frozen_array(sigma_pos * 1e-3),
        None if sigma_rot is None else frozen_array(np.radians(sigma_rot)),
        None if sigma_xyz is None else frozen_array(sigma_xyz * 1e-3),
    )


def _complete(table: Table, names, what: str) -> bool:
    """Whether the table has all of ``names`` (False: none); DatasetError for some."""
    present = [name for name in names if name in table.columns]
    if present and len(present) != len(names):
        missing = [name for name in names if name not in table.columns]
        raise DatasetError(
            table.path,
            f"{what} columns {', '.join(present)} need {', '.join(missing)} too "
            f"({', '.join(names)} come together)",
        )
    return bool(present)


def _orientation(table: Table, form: OrientationForm) -> np.ndarray | None:
    """Unit quaternions (N, 4) of the table's orientation columns in ``form``, or None."""
    if form.form == "quaternion":
        return _quaternions(table) if _complete(table, QUATERNION, "orientation") else None
    if any(name in table.columns for name in QUATERNION):
        raise DatasetError(
            table.path,
            f"columns qw, qx, qy, qz, but dataset.yaml declares orientation form {form.form} "
            f"(columns {', '.join(form.columns)}); keep one",
        )
    if not _complete(table, form.columns, f"orientation ({form.form})"):
        raise DatasetError(
            table.path,
            f"dataset.yaml declares orientation form {form.form}: missing columns "
            f"{', '.join(form.columns)}",
        )
    check_units(table, form.columns, form.unit, "orientation.unit")
    angles = np.stack([table.numeric(name) for name in form.columns], axis=1)
    return frozen_array(quaternions(form, angles))


def _sigma_xyz(table: Table) -> np.ndarray | None:
    """Per-axis sigmas (N, 3) in mm of columns sigma_x_mm, sigma_y_mm, sigma_z_mm, or None."""
    if not _complete(table, SIGMA_XYZ, "uncertainty"):
        return None
    values = np.stack([table.numeric(name) for name in SIGMA_XYZ], axis=1)
    bad = np.argwhere(values <= 0)
    if bad.size:
        row, axis = bad[0]
        raise DatasetError(
            table.path,
            f"{table.where(row, SIGMA_XYZ[axis])}: {values[row, axis]:g} mm is not a 1-sigma "
            "uncertainty (a number above 0)",
        )
    return values


def channel_columns(path, channels: Channels, n: int) -> dict[str, np.ndarray]:
    """File columns of the channels present (temperature_c, qw..qz, the sigmas)."""
    out = {}
    widths = {
        "temperature": (n,),
        "orientation": (n, 4),
        "sigma_pos": (n,),
        "sigma_rot": (n,),
        "sigma_xyz": (n, 3),
    }
    for name, values in channels.as_dict().items():
        if values is None:
            continue
        values = np.asarray(values, dtype=float)
        if values.shape != widths[name] or not np.all(np.isfinite(values)):
            raise DatasetError(
                path, f"{name}: expected finite values of shape {widths[name]}, got {values.shape}"
            )
        if name == "orientation":
            out |= dict(zip(QUATERNION, values.T, strict=True))
        elif name == "temperature":
            out["temperature_c"] = values
        elif name == "sigma_pos":
            out["sigma_pos_mm"] = values * 1e3
        elif name == "sigma_xyz":
            out |= dict(zip(SIGMA_XYZ, values.T * 1e3, strict=True))
        else:
            out["sigma_rot_deg"] = np.degrees(values)
    return out


def with_default_sigmas(
    channels: Channels, n: int, sigma_pos_mm: float | None, sigma_rot_deg: float | None
) -> Channels:
    """The channels with constant sigma_pos / sigma_rot (given in mm, deg) where they are absent."""
    pos, rot = channels.sigma_pos, channels.sigma_rot
    if pos is None and sigma_pos_mm is not None:
        pos = frozen_array(np.full(n, sigma_pos_mm * 1e-3))
    if rot is None and sigma_rot_deg is not None:
        rot = frozen_array(np.full(n, np.radians(sigma_rot_deg)))
    return replace(channels, sigma_pos=pos, sigma_rot=rot)


def mean_by_group(channels: Channels, groups: np.ndarray, ids: np.ndarray) -> Channels:
    """Per-group means (a dwell averaged into one sample); quaternions averaged and renormalised.

    The quaternions of one dwell are taken to the hemisphere of its first one
    before averaging (q and -q are the same rotation).
    """
    out = {}
    for name, values in channels.as_dict().items():
        if values is None:
            out[name] = None
            continue
        rows = []
        for g in ids:
            part = values[groups == g]
            if name == "orientation":
                part = part * np.sign(part @ part[0])[:, None]
                mean = part.mean(axis=0)
                rows.append(mean / np.linalg.norm(mean))
            else:
                rows.append(part.mean(axis=0))
        out[name] = frozen_array(rows)
    return Channels(**out)


def _bounded(table: Table, column: str, low: float, high: float, unit: str, positive=False):
    if column not in table.columns:
        return None
    values = table.numeric(column)
    bad = np.flatnonzero((values <= low) if positive else (values < low)) if values.size else []
    bad = np.union1d(bad, np.flatnonzero(values > high)).astype(int)
    if bad.size:
        relation = f"above {low:g}" if positive else f"from {low:g}"
        raise DatasetError(
            table.path,
            f"{table.where(bad[0], column)}: {values[bad[0]]:g} {unit} is not a plausible "
            f"value ({relation} to {high:g} {unit})",
        )
    return frozen_array(values)


def _quaternions(table: Table) -> np.ndarray:
    quat = np.stack([table.numeric(name) for name in QUATERNION], axis=1)
    norm = np.linalg.norm(quat, axis=1)
    bad = np.flatnonzero(np.abs(norm - 1.0) > QUATERNION_NORM_TOL)
    if bad.size:
        raise DatasetError(
            table.path,
            f"line {table.lines[bad[0]]}: orientation qw, qx, qy, qz has norm "
            f"{norm[bad[0]]:.6g}, not a unit quaternion (within {QUATERNION_NORM_TOL:g})",
        )
    return frozen_array(quat / norm[:, None])
