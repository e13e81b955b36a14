"""General checks shared by all readers: units, time order, plausible ranges.

Rules (documented in data/README.md):

- time: more than 1% of consecutive steps going backwards (file order) means a
  corrupt file; otherwise rows are sorted by time and a row whose time equals
  the previous row's is dropped (counted).
- angles: after conversion to rad, any |q| > 7 rad (2 pi plus margin, a UR
  joint turns +-2 pi) is impossible: with angle_unit rad the file is in
  degrees. With angle_unit deg, every |value| <= 2 pi (so all joints within
  +-6.3 degrees) means the file is in rad.
- lengths: with length_unit mm, the largest side of the positions' bounding
  box is below 10 mm and every coordinate lies within 20 mm of the origin
  (metres read as mm: a robot's workspace, seen from a tracker up to 20 m
  away); with length_unit m, the box is above 100 m (the file is in mm).
  Checked when there are at least 2 positions. Points that all sit at one
  place far from the origin pass here; ``check_spread`` rejects them.
- range: a position more than 100 m from the origin (beyond any tracker's
  reach) or a time stamp beyond +-1e10 s (the year 2286 in Unix time) is a
  blunder of the file, named by its line.
- spread: static positions (of the robot's nominal FK, m) whose second
  largest RMS spread about their mean is below 1 mm lie at one place or on a
  line; no registration to the tracker can be fitted to them.
- units against the robot (``check_units``, at load time): a length unit
  declared wrongly (cm as mm) scales every position; angles in another unit
  than declared make the positions follow no pose of the robot. The measured
  positions' RMS spread about their mean over that of the nominal FK of the
  joint angles (a rigid motion keeps it) must lie within 1/``MAX_SCALE_FACTOR``
  and ``MAX_SCALE_FACTOR``; for static samples (positions and angles of the
  same instants) the residual of a rigid registration of the FK scaled by that
  ratio must stay below ``MAX_RESIDUAL_FRACTION`` of the spread.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from calib_lib.errors import DatasetError
from calib_lib.io.records import NO_CHANNELS, Channels, JointStream, TrackerStream, frozen_array
from calib_lib.robot.geometry import kabsch

ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}
LENGTH_UNITS = {"m": 1.0, "mm": 1e-3}
MAX_ANGLE_RAD = 7.0
MIN_SPAN_MM = 10.0
MAX_COORD_MM = 20.0
MAX_SPAN_M = 100.0
MAX_BACKWARD_FRACTION = 0.01
MIN_SPREAD_M = 1e-3
MAX_POSITION_M = 100.0
MAX_TIME_S = 1e10
#: measured spread over the nominal FK's: a rigid motion keeps it, errors of
#: the model change it by a few percent (the real UR5 data: 1.001); a length
#: unit mistaken is a factor of 10 (cm), 25.4 (inch) or 1000 (m vs mm)
MAX_SCALE_FACTOR = 2.0
#: residual RMS of the scaled rigid registration over the measured spread:
#: millimetres over hundreds (the real UR5 data: 0.0035); at 0.5 the
#: positions do not follow the joint angles (angle unit, robot, joint order)
MAX_RESIDUAL_FRACTION = 0.5
#: metres per unit that a length may have been recorded in
RECORDED_UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "inch": 0.0254, "um": 1e-6}
MAX_UNIT_POSES = 20_000  # joint samples the FK spread is computed from (evenly spaced)

Locate = Callable[[int, int], str]  # (row, column index) -> "line 5, column 'q2'"


def unit_factor(path: Path, unit: str, kind: str) -> float:
    """Factor from the file's unit to SI; kind is 'angle' or 'length'."""
    units = ANGLE_UNITS if kind == "angle" else LENGTH_UNITS
    if unit not in units:
        raise DatasetError(path, f"unknown {kind}_unit {unit!r}; expected {' or '.join(units)}")
    return units[unit]


def check_angles(path: Path, q_file: np.ndarray, unit: str, locate: Locate) -> np.ndarray:
    """Angles in the file's unit -> rad, after the range rules above."""
    q = q_file * unit_factor(path, unit, "angle")
    too_big = np.argwhere(np.abs(q) > MAX_ANGLE_RAD)
    if too_big.size:
        row, col = too_big[0]
        value = q_file[row, col]
        hint = "are the angles in degrees?" if unit == "rad" else "beyond any joint range"
        raise DatasetError(
            path,
            f"{locate(row, col)}: angle {value:g} {unit} exceeds "
            f"{MAX_ANGLE_RAD:g} rad; {hint} (declared angle_unit: {unit})",
        )
    if unit == "deg" and q_file.size and np.all(np.abs(q_file) <= 2 * math.pi):
        raise DatasetError(
            path,
            f"all angles lie within +-{2 * math.pi:.2f} deg; are they in "
            "rad? (declared angle_unit: deg)",
        )
    return q


def check_lengths(
    path: Path, xyz_file: np.ndarray, unit: str, locate_row: Callable[[int], str]
) -> np.ndarray:
    """Positions in the file's unit -> m, after the range and span rules above."""
    xyz = xyz_file * unit_factor(path, unit, "length")
    far = np.flatnonzero(np.abs(xyz).max(axis=1, initial=0.0) > MAX_POSITION_M)
    if far.size and (far.size <= len(xyz) / 2 or len(xyz) < 2):  # blunders, not the unit
        _too_far(path, xyz_file, unit, locate_row, far[0])
    if len(xyz) < 2:
        return xyz
    span = float(np.ptp(xyz, axis=0).max())
    if unit == "mm" and span < MIN_SPAN_MM * 1e-3 and np.abs(xyz).max() < MAX_COORD_MM * 1e-3:
        raise DatasetError(
            path,
            f"positions span only {span * 1e3:.3g} mm; are they in m? (declared length_unit: mm)",
        )
    if unit == "m" and span > MAX_SPAN_M:
        raise DatasetError(
            path, f"positions span {span:.3g} m; are they in mm? (declared length_unit: m)"
        )
    if far.size:
        _too_far(path, xyz_file, unit, locate_row, far[0])
    return xyz


def _too_far(path: Path, xyz_file: np.ndarray, unit: str, locate_row, row: int):
    raise DatasetError(
        path,
        f"{locate_row(row)}: position {xyz_file[row].tolist()} {unit} lies more than "
        f"{MAX_POSITION_M:g} m from the origin, beyond any tracker's reach",
    )


def check_spread(positions: np.ndarray, path=None) -> None:
    """DatasetError naming ``path`` when positions (N, 3) m lie at one place or on a line."""
    centred = positions - positions.mean(axis=0)
    spread = np.linalg.svd(centred, compute_uv=False) / np.sqrt(len(positions))
    if len(spread) < 2 or spread[1] < MIN_SPREAD_M:
        raise DatasetError(
            path,
            f"the static points lie at one place or on a line (spread "
            f"{1e3 * spread[:2].round(6)} mm); a registration to the tracker "
            "needs poses spread in space",
        )


def check_units(path, robot, q, xyz, length_unit: str, paired: bool = True) -> None:
    """DatasetError naming ``path`` when positions xyz (N, 3) m and joint angles
    q (M, n) rad disagree with the nominal robot's size (rules in the module doc).

    paired: row k of q and of xyz are the same instant (static samples); else
    two streams of one motion (a recording), compared by their spread only.
    length_unit: the unit dataset.yaml declares for the positions (m or mm).
    """
    from calib_lib.robot import kinematics  # here: it imports SymPy, the readers need none

    xyz = np.asarray(xyz, dtype=float)
    q = np.asarray(q, dtype=float)
    if not paired:
        xyz = xyz[np.isfinite(xyz).all(axis=1)]
        q = q[np.isfinite(q).all(axis=1)]
        q = q[np.linspace(0, len(q) - 1, min(len(q), MAX_UNIT_POSES)).astype(int)]
    if len(q) < 3 or len(xyz) < 3:
        return
    nominal = kinematics.fk(robot, q)
    spread_fk, spread = _spread(nominal), _spread(xyz)
    if spread_fk < MIN_SPREAD_M or spread == 0:
        return
    scale = spread / spread_fk
    if paired:
        rotation, shift = kabsch(scale * nominal, xyz)
        moved = scale * nominal @ rotation.T + shift
        residual = math.sqrt(np.mean(np.sum((xyz - moved) ** 2, axis=1)))
        if residual > MAX_RESIDUAL_FRACTION * spread:
            raise DatasetError(
                path,
                f"the positions do not follow {robot.name}'s nominal FK of the joint angles "
                f"(registration residual {residual * 1e3:.0f} mm, {residual / spread:.0%} of "
                "their spread): angles in another unit than declared, another robot, or "
                "joints in another order?",
            )
    if 1 / MAX_SCALE_FACTOR <= scale <= MAX_SCALE_FACTOR:
        return
    size = f"{scale:.3g}x too large" if scale > 1 else f"{1 / scale:.3g}x too small"
    where = "at the same joint angles" if paired else "of the joint stream"
    raise DatasetError(
        path,
        f"positions look {size} for {robot.name} (their spread is {scale:.3g} of the "
        f"nominal FK's {where}): {_likely_unit(length_unit, scale)}",
    )


def _spread(points: np.ndarray) -> float:
    """RMS distance (m) of points (N, 3) from their mean."""
    return math.sqrt(np.mean(np.sum((points - points.mean(axis=0)) ** 2, axis=1)))


def _likely_unit(declared: str, scale: float) -> str:
    """The unit the positions were likely recorded in, as a question."""
    metres = RECORDED_UNITS[declared] / scale  # per unit of the file
    for name, value in RECORDED_UNITS.items():
        if abs(math.log(metres / value)) < math.log(1.25) and name != declared:
            return f"recorded in {name} but declared {declared}?"
    return f"a wrong length_unit (declared {declared}) or robot model?"


def check_times(path: Path, t: np.ndarray, locate_row: Callable[[int], str]) -> None:
    """DatasetError naming the first row whose time stamp t (s) lies beyond +-MAX_TIME_S."""
    absurd = np.flatnonzero(np.abs(t) > MAX_TIME_S)
    if absurd.size:
        raise DatasetError(
            path,
            f"{locate_row(absurd[0])}: time {t[absurd[0]]:g} s lies beyond +-{MAX_TIME_S:g} s "
            "(the year 2286 in Unix time); no clock gives it",
        )


def time_order(path: Path, t: np.ndarray, locate_row: Callable[[int], str]):
    """Row order that sorts t and drops repeated times: (index, dropped count, notes)."""
    if len(t) < 2:
        raise DatasetError(path, f"a stream needs at least 2 samples, this one has {len(t)}")
    check_times(path, t, locate_row)
    backward = np.flatnonzero(np.diff(t) < 0)
    steps = len(t) - 1
    if backward.size > MAX_BACKWARD_FRACTION * steps:
        raise DatasetError(
            path,
            f"time runs backwards in {backward.size} of {steps} steps "
            f"({100 * backward.size / steps:.1f}% > 1%), first at "
            f"{locate_row(backward[0] + 1)}; the file is corrupt",
        )
    notes = []
    order = np.argsort(t, kind="stable")
    if backward.size:
        notes.append(f"sorted by time: {backward.size} of {steps} steps went backwards")
    repeated = np.concatenate([[False], t[order][1:] == t[order][:-1]])
    dropped = int(repeated.sum())
    if dropped:
        notes.append(f"dropped {dropped} rows whose time repeats the previous row")
    if len(t) - dropped < 2:
        raise DatasetError(path, f"all {len(t)} samples have the same time {t[0]:g} s")
    return order[~repeated], dropped, tuple(notes)


def writer_arrays(path: Path, t, values, width: int, name: str):
    """Writer input as finite float arrays t (N,) and values (N, width)."""
    t = np.asarray(t, dtype=float)
    values = np.asarray(values, dtype=float)
    if t.ndim != 1:
        raise DatasetError(path, f"t: expected shape (N,), got {t.shape}")
    if values.shape != (len(t), width):
        raise DatasetError(
            path, f"{name}: expected shape ({len(t)}, {width}) to match t, got {values.shape}"
        )
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(values))):
        raise DatasetError(path, f"t or {name}: contains NaN or inf")
    return t, values


def joint_stream(
    path: Path,
    t: np.ndarray,
    q_file: np.ndarray,
    unit: str,
    locate: Locate,
    locate_row: Callable[[int], str],
    notes=(),
) -> JointStream:
    """A JointStream from file values, checked, converted to rad and sorted by time."""
    q = check_angles(path, q_file, unit, locate)
    order, dropped, time_notes = time_order(path, t, locate_row)
    return JointStream(
        frozen_array(t[order]), frozen_array(q[order]), Path(path), dropped, (*notes, *time_notes)
    )


def tracker_stream(
    path: Path,
    t: np.ndarray,
    xyz_file: np.ndarray,
    unit: str,
    locate_row: Callable[[int], str],
    notes=(),
    channels: Channels = NO_CHANNELS,
) -> TrackerStream:
    """A TrackerStream from file values, checked, converted to m and sorted by time."""
    xyz = check_lengths(path, xyz_file, unit, locate_row)
    order, dropped, time_notes = time_order(path, t, locate_row)
    return TrackerStream(
        frozen_array(t[order]),
        frozen_array(xyz[order]),
        Path(path),
        dropped,
        (*notes, *time_notes),
        channels.subset(order),
    )
