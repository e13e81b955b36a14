"""Truth files of simulated datasets: ``DIR/<name>.truth.yaml`` beside ``DIR/<name>/``.

The truth holds what the dataset does not tell (true parameters, tracker
pose, clock, noise, waypoint times), outside the dataset folder so that no
stage reads it by accident. ``calib_lib.simulate.writer.truth_dict`` builds
its content; ``write_truth`` writes it with sorted keys and Python's shortest
round-trip floats (the same seed gives the same bytes), after the comment line
``HEADER`` that marks it as the simulator's; ``check_truth_output`` lets a
writer replace only such a file; ``read_truth`` reads it back, with
``calib_lib.reading.load_yaml``.
"""

from __future__ import annotations

import reprlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from calib_lib.errors import DatasetError
from calib_lib.files import check_file_output, write_text
from calib_lib.reading import load_yaml
from calib_lib.robot.robots import Robot, load_robot

SUFFIX = ".truth.yaml"
HEADER = "# truth of a dataset simulated by calib_lib.simulate (calib simulate)\n"
LEGACY_START = b"clock: {convention: tracker_time = robot_time"  # the first line before HEADER


@dataclass(frozen=True, eq=False)
class Truth:
    """A simulated dataset's truth in SI units.

    robot: the nominal robot with the simulated tool offset; params: the true
    parameter vector (5n + 3,) of ``kinematics.param_names`` (rad, m);
    rotation (3, 3) and translation (3,) m: p_tracker = R p_base + t;
    stiffness: joint stiffness (N m/rad) of the gravity compliance, 0 when
    off; spec: the whole parsed file (clock, noise, program, counts, ...);
    path: the file; harmonics: the joint-periodic errors (joint, order,
    amplitude rad, phase rad), empty when off.
    """

    robot: Robot
    params: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    stiffness: float
    spec: dict
    path: Path
    harmonics: tuple = ()


def truth_path(dataset_folder) -> Path:
    """``<folder>.truth.yaml`` beside a dataset folder (whether it exists or not)."""
    folder = Path(dataset_folder).resolve()
    return folder.with_name(folder.name + SUFFIX)


def is_truth_file(path) -> bool:
    """Whether the file ``path`` is a truth of ``write_truth``: it starts with ``HEADER``, or
    (written before the header) with ``LEGACY_START`` and names the simulator's fingerprint."""
    with open(path, "rb") as lines:
        first = lines.readline(len(HEADER) + 1)
        if first == HEADER.encode():
            return True
        rest = lines.read(1 << 20)
        return first.startswith(LEGACY_START) and b"\nsimulator_fingerprint: " in rest


def check_truth_output(dataset_folder) -> None:
    """UsageError when the dataset folder's truth file exists and is not ``write_truth``'s
    (a user's file there is never replaced)."""
    check_file_output(truth_path(dataset_folder), "a truth file of calib simulate", is_truth_file)


def write_truth(dataset_folder, truth: dict) -> Path:
    """Write the truth (plain Python values, SI units) of a dataset folder; returns its path."""
    text = yaml.safe_dump(truth, sort_keys=True, default_flow_style=None, width=100)
    return write_text(truth_path(dataset_folder), HEADER + text)


def read_truth(dataset_folder) -> Truth | None:
    """The truth beside a dataset folder, or None when there is none (measured data).

    Raises:
        DatasetError: the file is not valid YAML or lacks what a truth holds.
    """
    path = truth_path(dataset_folder)
    if not path.exists():
        return None
    spec = load_yaml(path, "truth file")
    if not isinstance(spec, dict):
        raise DatasetError(path, "expected a mapping of keys (robot, tracker, clock, ...)")
    name = _value(path, spec, "robot.nominal")
    if not isinstance(name, str):
        raise DatasetError(path, f"robot.nominal: expected a robot name, got {name!r}")
    robot = load_robot(name).with_tool(_array(path, spec, "robot.tool_offset_m", (3,)))
    compliance = _value(path, spec, "robot.compliance")
    stiffness = 0.0
    if compliance is not None:
        stiffness = float(_array(path, spec, "robot.compliance.stiffness_nm_per_rad", ()))
    harmonics = ()
    if _value(path, spec, "robot").get("joint_harmonics") is not None:
        key = "robot.joint_harmonics.entries"
        entries = _value(path, spec, key)
        rows = _array(path, spec, key, (len(entries) if isinstance(entries, list) else 0, 4))
        harmonics = tuple((int(j), int(k), float(a), float(p)) for j, k, a, p in rows)
    return Truth(
        robot,
        _array(path, spec, "robot.true_params", (5 * robot.n_joints + 3,)),
        _array(path, spec, "tracker.tracker_from_base.R", (3, 3)),
        _array(path, spec, "tracker.tracker_from_base.t", (3,)),
        stiffness,
        spec,
        path,
        harmonics,
    )


def _value(path: Path, spec: dict, key: str):
    """The value at a dotted key (``tracker.tracker_from_base.R``); DatasetError when missing."""
    value = spec
    for part in key.split("."):
        if not isinstance(value, dict) or part not in value:
            raise DatasetError(path, f"missing key {key!r}")
        value = value[part]
    return value


def _array(path: Path, spec: dict, key: str, shape: tuple[int, ...]) -> np.ndarray:
    """Finite floats of a given shape at a dotted key."""
    value = _value(path, spec, key)
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        array = None
    if array is None or array.shape != shape or not np.all(np.isfinite(array)):
        raise DatasetError(
            path, f"{key}: expected finite numbers of shape {shape}, got {reprlib.repr(value)}"
        )
    return array
