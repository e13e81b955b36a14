"""Can the laser tracker see the reflector? The rule that planning applies to every pose.

A pose is visible when the reflector faces the tracker head within the
reflector's acceptance angle and lies within the tracker's range. The
reflector's axis is the tool frame's z axis (the flange normal: an SMR in a
nest on the flange looks along it). Typical acceptance half-angles: +-30 deg
for a standard 1.5 in SMR, about +-60 deg for a wide-angle (break-resistant)
SMR, wider for a 6-DoF probe; 180 deg is a 360-degree reflector (always
facing). Occlusion of the beam by the robot's own links is not checked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from calib_lib.errors import UsageError
from calib_lib.robot import kinematics
from calib_lib.robot.robots import Robot

DEFAULT_ACCEPTANCE_DEG = 30.0
DEFAULT_RANGE_M = 40.0


@dataclass(frozen=True)
class LineOfSight:
    """The tracker head (3,) m in the robot base frame, the reflector's acceptance
    half-angle (deg) and the tracker's range (m)."""

    tracker: tuple[float, float, float]
    acceptance_deg: float = DEFAULT_ACCEPTANCE_DEG
    range_m: float = DEFAULT_RANGE_M

    def __post_init__(self):
        tracker = tuple(float(v) for v in self.tracker)
        if len(tracker) != 3 or not all(map(math.isfinite, tracker)):
            raise UsageError(f"--tracker-position: 3 finite numbers (m), got {self.tracker}")
        if not 0 < self.acceptance_deg <= 180:
            raise UsageError(
                f"--acceptance-deg {self.acceptance_deg:g}: give a half-angle in (0, 180] deg"
            )
        if not (math.isfinite(self.range_m) and self.range_m > 0):
            raise UsageError(f"--tracker-range-m {self.range_m:g}: give a positive range (m)")
        object.__setattr__(self, "tracker", tracker)


@dataclass(frozen=True)
class SightCheck:
    """Per pose (N,): angle (deg) between the reflector axis and the direction to the
    tracker, distance (m) to it, and the verdicts."""

    angle_deg: np.ndarray
    distance_m: np.ndarray
    facing_away: np.ndarray
    out_of_range: np.ndarray

    @property
    def visible(self) -> np.ndarray:
        return ~(self.facing_away | self.out_of_range)

    def summary(self, sight: LineOfSight) -> dict:
        """Counts of the checked, visible and rejected poses, and why (for plan.json)."""
        return {
            "tracker_position_m": list(sight.tracker),
            "acceptance_deg": sight.acceptance_deg,
            "range_m": sight.range_m,
            "checked": len(self.angle_deg),
            "visible": int(self.visible.sum()),
            "rejected": int((~self.visible).sum()),
            "rejected_facing_away": int(self.facing_away.sum()),
            "rejected_out_of_range": int(self.out_of_range.sum()),
        }

    def describe(self, sight: LineOfSight) -> str:
        """One line: how many poses were rejected and why."""
        s = self.summary(sight)
        return (
            f"line of sight: {s['rejected']} of {s['checked']} poses rejected "
            f"({s['rejected_facing_away']} facing away beyond +-{sight.acceptance_deg:g} deg, "
            f"{s['rejected_out_of_range']} beyond {sight.range_m:g} m)"
        )


def check_poses(poses, sight: LineOfSight) -> SightCheck:
    """The rule for tool poses (N, 4, 4) in the base frame (m)."""
    poses = np.asarray(poses, dtype=float).reshape(-1, 4, 4)
    to_tracker = np.asarray(sight.tracker) - poses[:, :3, 3]
    distance = np.linalg.norm(to_tracker, axis=1)
    cosine = np.einsum("nk,nk->n", poses[:, :3, 2], to_tracker) / np.maximum(distance, 1e-12)
    angle = np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))
    return SightCheck(angle, distance, angle > sight.acceptance_deg, distance > sight.range_m)


def check(robot: Robot, q, sight: LineOfSight) -> SightCheck:
    """The rule for joint configurations q (N, 6) rad of the robot (nominal FK)."""
    return check_poses(kinematics.pose(robot, np.atleast_2d(q)), sight)


def keep_visible(robot: Robot, q, sight: LineOfSight) -> tuple[np.ndarray, SightCheck]:
    """(the visible configurations of q (N, 6), the check of all N)."""
    q = np.atleast_2d(q)
    result = check(robot, q, sight)
    return q[result.visible], result


def aim_rotation(direction, turn: float = 0.0) -> np.ndarray:
    """A rotation (3, 3) whose z axis points along ``direction``, turned by ``turn`` rad about it.

    At turn 0 the x axis is the base z axis projected onto the plane normal to
    the direction (the base x axis when the direction is vertical).
    """
    z = np.asarray(direction, dtype=float)
    z = z / np.linalg.norm(z)
    up = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
    x = up - (up @ z) * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    c, s = math.cos(turn), math.sin(turn)
    return np.column_stack([c * x + s * y, -s * x + c * y, z])
