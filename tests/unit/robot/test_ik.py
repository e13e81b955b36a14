"""Analytic inverse kinematics of UR-type arms."""

import math

import numpy as np
import pytest

from calib_lib.robot import ik, kinematics
from calib_lib.robot.robots import load_robot

ROBOTS = ["ur3", "ur5", "ur10", "ur3e", "ur5e", "ur10e", "ur5-paper"]


def _random_q(rng, n):
    q = rng.uniform(-math.pi, math.pi, (n, 6))
    theta5 = q[:, 4]
    keep = np.abs(np.sin(theta5)) > 0.05  # away from the wrist singularity
    return q[keep]


@pytest.mark.parametrize("name", ROBOTS)
def test_every_solution_reproduces_the_pose(name, rng):
    robot = load_robot(name).with_tool([0.01, -0.02, 0.1695])
    q = _random_q(rng, 300)
    target = kinematics.pose(robot, q)
    solutions, valid = ik.ik_all(robot, target)
    assert solutions.shape == (len(q), 8, 6) and valid.shape == (len(q), 8)
    assert valid.any(axis=1).all()
    reached = kinematics.pose(robot, solutions[valid])
    owners = np.nonzero(valid)[0]
    np.testing.assert_allclose(reached, target[owners], rtol=0, atol=1e-10)
    # the configuration that made the pose is among the solutions
    gap = np.abs(ik.nearest_turn(solutions, q[:, None]) - q[:, None]).max(axis=2)
    assert np.all(np.where(valid, gap, np.inf).min(axis=1) < 1e-8)


def test_generic_pose_has_8_distinct_solutions():
    robot = load_robot("ur5").with_tool([0, 0, 0.1695])
    target = ik.tool_down_pose([0.1, -0.5, 0.3])[0]
    solutions, valid = ik.ik_all(robot, target)
    assert valid.all()
    distinct = {tuple(np.round(s, 6)) for s in solutions}
    assert len(distinct) == 8
    np.testing.assert_allclose(
        kinematics.pose(robot, solutions), np.broadcast_to(target, (8, 4, 4)), atol=1e-10
    )


def test_nearest_solution_to_a_seed(rng):
    robot = load_robot("ur5").with_tool([0, 0, 0.1695])
    q = _random_q(rng, 200)
    q = q[np.abs(np.sin(q[:, 2])) > 0.2]  # elbow branches far apart
    seed = q + rng.normal(0, 0.05, q.shape)
    np.testing.assert_allclose(ik.ik(robot, kinematics.pose(robot, q), seed), q, atol=1e-8)
    # whole turns follow the seed (UR joints turn +-2 pi)
    turned = q[0] + np.array([2 * math.pi, 0, 0, 0, 0, -2 * math.pi])
    one = ik.ik(robot, kinematics.pose(robot, q[0]), turned)
    assert one.shape == (6,)
    np.testing.assert_allclose(one, turned, atol=1e-8)


def test_theta_offsets_and_side_offsets_are_handled(rng):
    base = load_robot("ur5")
    robot = base.with_deltas(
        delta_theta=[0.01, -0.02, 0.03, 0.0, -0.01, 0.02],
        delta_d=[0.001, 0.002, -0.001, 0.0, 0.0, 0.0],
    )
    q = _random_q(rng, 100)
    target = kinematics.pose(robot, q)
    np.testing.assert_allclose(kinematics.pose(robot, ik.ik(robot, target, q)), target, atol=1e-10)


def test_out_of_reach_and_wrong_structure():
    robot = load_robot("ur5")
    far = ik.tool_down_pose([2.0, 0.0, 0.3])[0]
    _, valid = ik.ik_all(robot, far)
    assert not valid.any()
    with pytest.raises(ValueError, match="out of reach"):
        ik.ik(robot, far)
    bent = robot.with_deltas(delta_alpha=[0.001, 0, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="alpha"):
        ik.ik_all(bent, far)
    with pytest.raises(ValueError, match="shape"):
        ik.ik_all(robot, np.eye(3))


def test_tool_down_pose_is_the_papers_orientation():
    pose = ik.tool_down_pose([[0.4, -0.3, 0.2]])
    np.testing.assert_allclose(pose[0, :3, :3], np.diag([1.0, -1.0, -1.0]), atol=1e-15)
    np.testing.assert_allclose(pose[0, :3, 3], [0.4, -0.3, 0.2])
