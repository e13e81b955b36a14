"""The uncalibrated model: nominal FK plus the best-fit rigid transform to the tracker."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calib_lib.calibrate.domain import Domain
from calib_lib.calibrate.models import fields
from calib_lib.calibrate.models.base import require_samples
from calib_lib.io import StaticSamples
from calib_lib.io.validate import check_spread
from calib_lib.robot import kinematics
from calib_lib.robot.geometry import kabsch
from calib_lib.robot.robots import Robot, robot_to_dict


@dataclass(frozen=True, eq=False)
class NominalModel:
    """Nominal FK of ``robot`` mapped to the tracker frame: p = R fk(q) + t (m); domain: the
    registered samples' joint ranges (``calibrate.domain``; None for an older file)."""

    robot: Robot
    rotation: np.ndarray
    translation: np.ndarray
    domain: Domain | None = None
    method = "nominal"

    @classmethod
    def fit(cls, samples: StaticSamples, robot: Robot) -> NominalModel:
        """Register the nominal FK to the measured positions (Kabsch)."""
        require_samples(samples, 3, "a rigid registration")
        positions = kinematics.fk(robot, samples.q)
        check_spread(positions, samples.path)
        rotation, translation = kabsch(positions, samples.xyz)
        return cls(robot, rotation, translation, Domain.of(samples.q))

    def predict(self, q) -> np.ndarray:
        """Tool positions (N, 3) in m in the tracker frame for q (N, n) in rad."""
        return kinematics.fk(self.robot, q) @ self.rotation.T + self.translation

    def to_dict(self) -> dict:
        return {
            "method": self.method,
            "robot": robot_to_dict(self.robot),
            "rotation": self.rotation.tolist(),
            "translation_m": self.translation.tolist(),
            **({} if self.domain is None else {"domain": self.domain.to_dict()}),
        }

    @classmethod
    def from_dict(cls, spec: dict) -> NominalModel:
        """The model of ``to_dict``; ModelFileError for a value it cannot be."""
        robot = fields.robot(spec)
        return cls(
            robot,
            fields.rotation(spec, "rotation"),
            fields.array(spec, "translation_m", (3,), fields.MAX_POSITION_M),
            fields.domain(spec, "domain", robot.n_joints),
        )
