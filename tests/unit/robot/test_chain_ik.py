"""IK of any chain: analytic for a UR-type arm (and whether it is on the seed's branch)."""

import numpy as np
import pytest
from chain_data import ARM7, THETA7

from calib_lib.robot import chain_ik, ik, kinematics
from calib_lib.robot.robots import load_robot
from calib_lib.robot.workspace import HOME_Q


def test_a_ur_pose_just_beyond_the_reach_of_the_seeds_branch_is_not_its_own():
    """The straight arm's pose stretched 20 um outward: the seed's elbow branches (q3 = 0.5
    degrees) have no solution, another branch has; inside, the seed's branch is the IK."""
    robot = load_robot("ur5").with_tool((0.0, 0.0, 0.1695))
    q = np.array([[0.6, -1.0, np.radians(0.5), 2.3, -1.6, 0.7]] * 2)
    poses = kinematics.pose(robot, q)
    poses[1] = kinematics.pose(robot, q[1] * [1, 1, 0, 1, 1, 1])
    outward = poses[1, :3, 3] - kinematics.pose(robot, q[1] * [1, 1, 0, 0, 0, 0])[:3, 3]
    poses[1, :3, 3] += 2e-5 * outward / np.linalg.norm(outward)
    reachable, own, q_nominal = chain_ik.nominal_ik(robot, poses, q)
    assert list(reachable) == [True, True] and list(own) == [True, False]
    np.testing.assert_allclose(q_nominal[0], q[0], atol=1e-6)
    assert np.abs(ik.nearest_turn(q_nominal[1], q[1]) - q[1]).max() > 1.0  # across a singularity


def test_seeds():
    ur5, other = load_robot("ur5"), load_robot("ur5").with_deltas(delta_alpha=[0, 0, 0, 0.1, 0, 0])
    np.testing.assert_array_equal(chain_ik.as_seeds(ur5, None, 2), [HOME_Q, HOME_Q])
    np.testing.assert_array_equal(chain_ik.as_seeds(other, None, 1), np.zeros((1, 6)))
    with pytest.raises(ValueError, match=r"q_seed: expected shape \(6,\) or \(3, 6\)"):
        chain_ik.as_seeds(ur5, np.zeros((2, 6)), 3)
    with pytest.raises(ValueError, match="NaN"):
        chain_ik.as_seeds(ur5, [np.nan] * 6, 3)


def test_sigma_min_is_zero_where_joint_axes_line_up():
    """The 7-joint arm stretched straight up (q = 0, but for the theta offsets of joints 2
    and 4: their small bends) has axes 1, 3, 5, 7 nearly aligned: two directions are lost."""
    straight = -np.array(THETA7)
    assert chain_ik.sigma_min(ARM7, straight)[0] < 1e-3
    assert chain_ik.sigma_min(ARM7, [0.3, 0.8, -0.4, -1.2, 0.5, 1.0, 0.2])[0] > 0.05
