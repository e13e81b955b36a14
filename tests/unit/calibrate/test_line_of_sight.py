"""The line-of-sight rule and its use by calib plan."""

import json
import math

import numpy as np
import pytest

from calib_lib.calibrate import line_of_sight, planning
from calib_lib.calibrate.line_of_sight import LineOfSight
from calib_lib.errors import UsageError
from calib_lib.robot import kinematics
from calib_lib.robot.robots import load_robot
from calib_lib.workbook import cli

ROBOT = load_robot("ur5").with_tool((0.0, 0.0, 0.1695))


def pose_at(position, z_axis):
    pose = np.eye(4)
    pose[:3, :3] = line_of_sight.aim_rotation(z_axis, 0.3)
    pose[:3, 3] = position
    return pose


def test_acceptance_angle_and_range_on_known_poses():
    sight = LineOfSight((3.0, 0.0, 0.0), acceptance_deg=30.0, range_m=5.0)
    z_axes = [
        np.array([1.0, 0, 0]),
        *([math.cos(math.radians(a)), math.sin(math.radians(a)), 0.0] for a in (29.0, 31.0, 90.0)),
    ]
    poses = [pose_at((0, 0, 0), z) for z in z_axes] + [pose_at((-2.5, 0, 0), (1, 0, 0))]
    check = line_of_sight.check_poses(np.array(poses), sight)
    assert np.allclose(check.angle_deg, [0, 29, 31, 90, 0], atol=1e-9)
    assert np.allclose(check.distance_m, [3, 3, 3, 3, 5.5])
    assert check.facing_away.tolist() == [False, False, True, True, False]
    assert check.out_of_range.tolist() == [False, False, False, False, True]
    assert check.summary(sight)["rejected"] == 3
    assert "3 of 5 poses rejected (2 facing away beyond +-30 deg, 1 beyond 5 m)" in check.describe(
        sight
    )


@pytest.mark.parametrize(
    "args", [((0, 0), 30, 40), ((0, 0, math.nan), 30, 40), ((0, 0, 1), 0, 40), ((0, 0, 1), 30, -1)]
)
def test_bad_settings_are_usage_errors(args):
    with pytest.raises(UsageError):
        LineOfSight(*args)


def test_aimed_candidates_pass_and_the_rest_are_counted():
    tracker = (0.5, -3.0, 0.2)
    sight = LineOfSight(tracker, 30.0, 40.0)
    q = planning.candidate_poses(ROBOT, 200, 1, "general", math.radians(45), aim=tracker)
    kept, check = line_of_sight.keep_visible(ROBOT, q, sight)
    assert 0 < len(kept) < len(q)  # tilts up to 45 deg: some beyond the 30 deg acceptance
    poses = kinematics.pose(ROBOT, kept)
    to_tracker = np.asarray(tracker) - poses[:, :3, 3]
    cosine = np.sum(poses[:, :3, 2] * to_tracker, axis=1) / np.linalg.norm(to_tracker, axis=1)
    assert np.all(np.degrees(np.arccos(cosine)) <= 30.0)
    assert check.summary(sight)["rejected_facing_away"] == len(q) - len(kept)


def test_calib_plan_with_a_tracker_position(tmp_path, capsys):
    out = tmp_path / "plan"
    base = ["plan", "--n", "20", "--candidates", "200", "--tracker-position", "0", "-3", "0.3"]
    assert cli.main([*base, "--out", str(out)]) == 0
    summary = json.loads((out / "plan.json").read_text())["line_of_sight"]
    assert summary["checked"] == 200 and summary["visible"] + summary["rejected"] == 200
    q = np.loadtxt(out / "program.csv", delimiter=",", skiprows=1)
    check = line_of_sight.check(load_robot("ur5"), q, LineOfSight((0, -3, 0.3)))
    assert check.visible.all()
    # tool down, the SMR faces the floor: nothing is visible, and the error says why
    assert cli.main([*base, "--orientation", "tool-down", "--out", str(tmp_path / "x")]) == 2
    assert "200 of 200 poses rejected (200 facing away" in capsys.readouterr().err
