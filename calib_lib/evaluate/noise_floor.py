"""The true model of a simulated dataset, and the noise floor it sets.

A simulated dataset ``DIR/<name>/`` has its truth in ``DIR/<name>.truth.yaml``
(true parameter vector of the parametric chain, the tracker transform, the
compliance). ``TrueModel.predict(q)`` is where the true robot puts the tool
for joint readings q, in the tracker frame, without the effects that no model
of q can predict (tracker noise, per-visit repeatability, encoder noise,
thermal growth over time). Its error on the measurements is the noise floor:
no calibration model can do better on average.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from calib_lib.robot import gravity, kinematics
from calib_lib.robot.robots import Robot, load_robot


def truth_file(dataset_folder) -> Path | None:
    """``<folder>.truth.yaml`` beside a dataset folder, or None when there is none."""
    folder = Path(dataset_folder).resolve()
    path = folder.parent / f"{folder.name}.truth.yaml"
    return path if path.is_file() else None


@dataclass(frozen=True, eq=False)
class TrueModel:
    """p = R fk_params(q + tau(q) / k, params) + t (m, tracker frame)."""

    robot: Robot
    params: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    stiffness: float = 0.0

    def base_positions(self, q) -> np.ndarray:
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if self.stiffness > 0:
            q = q + gravity.gravity_torque(self.robot, q) / self.stiffness
        return kinematics.fk_params(q, self.params)

    def predict(self, q) -> np.ndarray:
        return self.base_positions(q) @ self.rotation.T + self.translation


def load_truth(path) -> TrueModel:
    """The TrueModel of a truth.yaml written by ``calib_lib.simulate.write_recording``."""
    spec = yaml.safe_load(Path(path).read_text())
    robot_spec = spec["robot"]
    robot = load_robot(robot_spec["nominal"]).with_tool(robot_spec["tool_offset_m"])
    frame = spec["tracker"]["tracker_from_base"]
    compliance = robot_spec.get("compliance") or {}
    return TrueModel(
        robot,
        np.array(robot_spec["true_params"], dtype=float),
        np.array(frame["R"], dtype=float),
        np.array(frame["t"], dtype=float),
        float(compliance.get("stiffness_nm_per_rad", 0.0)),
    )


def from_recording(rec) -> TrueModel:
    """The TrueModel of an in-memory ``simulate.Recording``."""
    return TrueModel(
        rec.robot,
        np.asarray(rec.true_params, dtype=float),
        np.asarray(rec.tracker_rotation, dtype=float),
        np.asarray(rec.tracker_translation, dtype=float),
        float(rec.config.compliance),
    )
