"""Numeric IK of any revolute chain: against the analytic UR IK and an independent DH product.

The 7-joint chain is ``chain_data``'s (a redundant arm); its parametric functions are
generated once per session (about 6 s the first time, then cached).
"""

import math

import numpy as np
import pytest
from chain_data import dh_poses, params7

from calib_lib.robot import ik, kinematics, numeric_ik
from calib_lib.robot.robots import load_robot


def pose_gap(a, b) -> tuple[float, float]:
    """(largest position gap m, largest rotation angle rad) between poses (N, 4, 4)."""
    position = np.linalg.norm(a[:, :3, 3] - b[:, :3, 3], axis=1).max()
    turn = a[:, :3, :3] @ np.swapaxes(b[:, :3, :3], 1, 2)
    cos = np.clip((np.trace(turn, axis1=1, axis2=2) - 1) / 2, -1, 1)
    sin = np.linalg.norm(turn - np.swapaxes(turn, 1, 2), axis=(1, 2)) / (2 * math.sqrt(2))
    return position, np.arctan2(sin, cos).max()


def straight_elbow_joints(rng, n) -> np.ndarray:
    """UR joints (N, 6) with the elbow nearly straight, 0.5 to 3 degrees (either sign)."""
    q = rng.uniform(-math.pi, math.pi, (n, 6))
    q[:, 2] = rng.choice([-1, 1], n) * np.radians(rng.uniform(0.5, 3.0, n))
    q[:, 4] = rng.choice([-1, 1], n) * rng.uniform(0.3, 2.8, n)  # away from the wrist singularity
    return q


def test_ur5_matches_the_analytic_ik_near_the_straight_elbow(rng):
    robot = load_robot("ur5").with_tool((0.01, -0.02, 0.1695))
    q = straight_elbow_joints(rng, 300)
    q[150:] = rng.uniform(-math.pi, math.pi, (150, 6))  # and general poses
    poses = kinematics.pose(robot, q)
    seed = q + 2e-3 * rng.standard_normal(q.shape)
    result = numeric_ik.ik_robot(robot, poses, seed)
    assert result.converged.all()
    analytic = ik.ik(robot, poses, seed)  # the branch nearest the seed
    np.testing.assert_allclose(result.q, analytic, rtol=0, atol=1e-8)
    position, turn = pose_gap(kinematics.pose(robot, result.q), poses)
    assert position < 1e-9 and turn < 1e-9
    assert result.position_error_m.max() < numeric_ik.POSITION_TOL
    assert result.orientation_error_rad.max() < numeric_ik.ORIENTATION_TOL


def test_a_far_seed_still_lands_on_a_solution_and_misses_are_reported(rng):
    robot = load_robot("ur5").with_tool((0.0, 0.0, 0.1695))
    q = rng.uniform(-math.pi, math.pi, (100, 6))
    poses = kinematics.pose(robot, q)
    poses[:5, :3, 3] *= 3.0  # beyond the reach
    result = numeric_ik.ik_robot(robot, poses, q + 0.3 * rng.standard_normal(q.shape))
    assert not result.converged[:5].any() and (result.position_error_m[:5] > 0.1).all()
    assert result.converged[5:].mean() > 0.97
    position, turn = pose_gap(
        kinematics.pose(robot, result.q[result.converged]), poses[result.converged]
    )
    assert position < 1e-9 and turn < 1e-9


@pytest.fixture(scope="module")
def redundant():
    rng = np.random.default_rng(7)
    q = rng.uniform(-2.5, 2.5, (400, 7))
    return q, dh_poses(q)


def test_7_joint_round_trip_to_1e_9(redundant, rng):
    q, poses = redundant
    seed = q + 0.1 * rng.standard_normal(q.shape)
    result = numeric_ik.ik_params(params7(), poses, seed)
    assert result.converged.all()
    position, turn = pose_gap(dh_poses(result.q), poses)
    assert position < 1e-9 and turn < 1e-9


def test_7_joints_stay_nearest_the_seed(redundant, rng):
    """At the solution seed - q has no component along the self-motion (the null space of the
    6 x 7 Jacobian, here by central differences of the independent DH product), and it is
    nearer the seed than the configuration that made the pose."""
    q, poses = redundant
    q, poses = q[:40], poses[:40]
    seed = q + 0.1 * rng.standard_normal(q.shape)
    result = numeric_ik.ik_params(params7(), poses, seed)
    assert result.converged.all()
    for k in range(len(q)):
        jac = np.empty((6, 7))
        for j in range(7):
            step = np.zeros(7)
            step[j] = 1e-6
            plus, minus = dh_poses(result.q[k] + step)[0], dh_poses(result.q[k] - step)[0]
            jac[:3, j] = (plus[:3, 3] - minus[:3, 3]) / 2e-6
            turn = plus[:3, :3] @ minus[:3, :3].T
            jac[3:, j] = (
                np.array(
                    [turn[2, 1] - turn[1, 2], turn[0, 2] - turn[2, 0], turn[1, 0] - turn[0, 1]]
                )
                / 4e-6
            )
        null = np.linalg.svd(jac)[2][-1]
        assert abs(null @ (seed[k] - result.q[k])) < 1e-6
    assert np.all(
        np.linalg.norm(result.q - seed, axis=1) <= np.linalg.norm(q - seed, axis=1) + 1e-9
    )


def test_joint_limits_are_kept(redundant, rng):
    q, poses = redundant
    limits = (-2.6, 2.6)
    result = numeric_ik.ik_params(params7(), poses[:100], q[:100] + 0.05, limits)
    assert np.all((result.q >= -2.6) & (result.q <= 2.6))
    assert result.converged.mean() > 0.9
    # a pose whose only nearby solution needs joint 1 beyond its limit is not solved
    tight = numeric_ik.ik_params(params7(), poses[:1], q[:1], (q[0] - 0.01, q[0] + 0.01))
    assert tight.converged[0]
    blocked = q[0] + [0.2, 0, 0, 0, 0, 0, 0]
    beyond = numeric_ik.ik_params(
        params7(), dh_poses(blocked[None]), q[0], (q[0] - 0.05, q[0] + 0.05)
    )
    assert np.all(np.abs(beyond.q[0] - q[0]) <= 0.05 + 1e-12) and not beyond.converged[0]


def test_bad_input_is_a_clear_error():
    with pytest.raises(ValueError, match="lower < upper"):
        numeric_ik.ik_params(params7(), np.eye(4), np.zeros(7), (1.0, -1.0))
    with pytest.raises(ValueError, match="poses"):
        numeric_ik.ik_params(params7(), np.full((4, 4), np.nan), np.zeros(7))
    with pytest.raises(ValueError, match="seed: contains NaN"):
        numeric_ik.ik_params(params7(), np.eye(4), np.full(7, np.nan))
    with pytest.raises(ValueError, match=r"seeds \(2, 7\)"):
        numeric_ik.ik_params(params7(), np.stack([np.eye(4)] * 3), np.zeros((2, 7)))
