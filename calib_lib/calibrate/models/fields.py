"""Checked values of a model file: shapes, finite numbers in range, proper rotations.

A model file may be edited by hand or damaged; every value a model is rebuilt
from passes one of these checks, which raise ``ModelFileError`` naming the key
(``models.load`` turns it into a DatasetError naming the file).
"""

from __future__ import annotations

import reprlib

import numpy as np

from calib_lib.calibrate.domain import CONDITIONS, Domain
from calib_lib.calibrate.terms import Terms
from calib_lib.robot.robots import Robot, robot_from_dict

MAX_POSITION_M = 100.0  # a translation or length of a model (m): the tracker's reach
MAX_ANGLE_RAD = 100.0  # a joint reading of a model file (rad): some 16 turns
ROTATION_TOLERANCE = 1e-9  # |R'R - I| and |det R - 1| of a proper rotation
KERNEL_SCALE = 1e3  # the kernel residual is fitted in mm (its files: residual_unit "mm"):
# the search's MSE in mm^2, alpha and b in mm; the fit is linear in the residuals, so the
# hyperparameters chosen do not depend on it


class ModelFileError(ValueError):
    """A model file's content is not what its model needs; the message names the key."""


def value(spec, key: str):
    """spec[key]; ModelFileError when spec is not an object or lacks the key."""
    if not isinstance(spec, dict):
        raise ModelFileError(f"expected an object with key {key!r}, got {type(spec).__name__}")
    if key not in spec:
        raise ModelFileError(f"missing key {key!r}")
    return spec[key]


def array(spec, key: str, shape: tuple, limit: float = np.inf) -> np.ndarray:
    """Finite floats of ``shape`` (None: any length) at spec[key], each within +-limit."""
    raw = value(spec, key)
    try:
        values = np.array(raw)
    except ValueError:  # ragged lists
        values = None
    wrong = (
        values is None
        or values.dtype.kind not in "iuf"
        or values.ndim != len(shape)
        or any(
            want is not None and want != got for want, got in zip(shape, values.shape, strict=True)
        )
    )
    if wrong:
        text = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise ModelFileError(f"{key}: expected numbers of shape {text}, got {reprlib.repr(raw)}")
    values = values.astype(float)
    if not np.all(np.isfinite(values)):
        raise ModelFileError(f"{key}: holds a value that is not finite")
    if values.size and np.abs(values).max() > limit:
        raise ModelFileError(f"{key}: {np.abs(values).max():g} lies beyond +-{limit:g}")
    return values


def number(spec, key: str, low: float, high: float) -> float:
    """A finite number in [low, high] at spec[key]."""
    result = float(array(spec, key, ()))
    if not low <= result <= high:
        raise ModelFileError(f"{key}: {result:g} is not within [{low:g}, {high:g}]")
    return result


def integers(spec, key: str, shape: tuple, low: int, high: int) -> np.ndarray:
    """Whole numbers in [low, high] of ``shape`` at spec[key], as int64."""
    values = array(spec, key, shape)
    if np.any(values != np.round(values)) or np.any((values < low) | (values > high)):
        raise ModelFileError(f"{key}: expected whole numbers in [{low}, {high}]")
    return values.astype(np.int64)


def flag(spec, key: str) -> bool:
    """true or false at spec[key]."""
    raw = value(spec, key)
    if not isinstance(raw, bool):
        raise ModelFileError(f"{key}: expected true or false, got {reprlib.repr(raw)}")
    return raw


def flags(spec, key: str, n: int) -> np.ndarray:
    """n true/false values at spec[key]."""
    raw = value(spec, key)
    if not isinstance(raw, list) or len(raw) != n or not all(isinstance(v, bool) for v in raw):
        raise ModelFileError(f"{key}: expected {n} true/false values")
    return np.array(raw, dtype=bool)


def choice(spec, key: str, allowed) -> str:
    """One of ``allowed`` at spec[key]."""
    raw = value(spec, key)
    if raw not in allowed:
        raise ModelFileError(f"{key}: {raw!r} is not one of {', '.join(map(repr, allowed))}")
    return raw


def rotation(spec, key: str) -> np.ndarray:
    """A proper rotation (3, 3) at spec[key]: orthonormal with det +1, to 1e-9."""
    matrix = array(spec, key, (3, 3), limit=2.0)
    error, det = np.abs(matrix.T @ matrix - np.eye(3)).max(), np.linalg.det(matrix)
    if error > ROTATION_TOLERANCE or abs(det - 1.0) > ROTATION_TOLERANCE:
        raise ModelFileError(
            f"{key}: not a proper rotation (|R'R - I| = {error:.2g}, det {det:.6g})"
        )
    return matrix


def robot(spec, key: str = "robot") -> Robot:
    """The robot of ``robots.robot_to_dict`` at spec[key], its values checked."""
    try:
        return robot_from_dict(value(spec, key))
    except ModelFileError:
        raise
    except (ValueError, TypeError) as err:
        raise ModelFileError(str(err)) from None


def terms(spec, key: str, n_joints: int) -> Terms:
    """The error terms of ``Terms.to_dict`` at spec[key], joints counted up to n_joints."""
    try:
        return Terms.from_dict(value(spec, key), n_joints)
    except ModelFileError:
        raise
    except ValueError as err:
        raise ModelFileError(str(err)) from None


def domain(spec, key: str, n_joints: int) -> Domain | None:
    """The ``Domain.to_dict`` at spec[key] (None when the file has none: written before it)."""
    if spec.get(key) is None:
        return None
    raw = value(spec, key)
    known = {"joint_low_rad", "joint_high_rad", *(f"{c}_range" for c in CONDITIONS)}
    if not isinstance(raw, dict) or not set(raw) <= known:
        raise ModelFileError(f"{key}: expected an object with keys {', '.join(sorted(known))}")
    try:
        low = array(raw, "joint_low_rad", (n_joints,), MAX_ANGLE_RAD)
        high = array(raw, "joint_high_rad", (n_joints,), MAX_ANGLE_RAD)
        ranges = {
            c: array(raw, f"{c}_range", (2,), 1e12) for c in CONDITIONS if f"{c}_range" in raw
        }
    except ModelFileError as err:
        raise ModelFileError(f"{key}: {err}") from None
    if np.any(low > high) or any(r[0] > r[1] for r in ranges.values()):
        raise ModelFileError(f"{key}: a range's low end lies above its high end")
    return Domain(low, high, {c: (float(r[0]), float(r[1])) for c, r in ranges.items()})
