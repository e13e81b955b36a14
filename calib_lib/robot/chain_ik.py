"""Inverse kinematics of any chain: the analytic IK of a UR-type arm, the numeric IK otherwise.

The callers that need joints for tool poses (compensation, planning) ask
here: a UR-type arm (``ik.ur_structure_problem``) keeps its analytic
solutions, exactly as before; any other chain is solved by
``numeric_ik`` from a seed.
"""

from __future__ import annotations

import numpy as np

from calib_lib.robot import ik, numeric_ik
from calib_lib.robot.robots import Robot
from calib_lib.robot.workspace import HOME_Q


def is_ur_type(robot: Robot) -> bool:
    """Whether the analytic IK of ``calib_lib.robot.ik`` solves the robot."""
    return ik.ur_structure_problem(robot) is None


def default_seed(robot: Robot) -> np.ndarray:
    """The seed (n,) rad when none is given: ``HOME_Q`` of a UR-type arm, zeros otherwise."""
    return HOME_Q if is_ur_type(robot) else np.zeros(robot.n_joints)


def as_seeds(robot: Robot, q_seed, n: int) -> np.ndarray:
    """Seeds (n, joints) rad from one (joints,) or one per target (n, joints), default
    ``default_seed``; ValueError for a wrong shape."""
    joints = robot.n_joints
    if q_seed is None:
        q_seed = default_seed(robot)
    q_seed = np.asarray(q_seed, dtype=float)
    if q_seed.shape not in ((joints,), (n, joints)):
        raise ValueError(
            f"q_seed: expected shape ({joints},) or ({n}, {joints}) in rad, got {q_seed.shape}"
        )
    if not np.all(np.isfinite(q_seed)):
        raise ValueError("q_seed: contains NaN or inf")
    return np.broadcast_to(q_seed, (n, joints))


def nominal_ik(robot: Robot, poses, seed) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(reachable (N,), own (N,), nominal IK (N, n) rad, NaN where not) of poses (N, 4, 4).

    A UR-type arm: its analytic IK on the valid branch nearest the seed;
    ``own`` says whether that is the seed's own branch (the nearest of all 8,
    valid or not: beyond the nominal reach, e.g. with a nearly straight
    elbow, it is invalid and the nearest valid one lies across a
    singularity). Another chain: the numeric IK from the seed (own where it
    converges).
    """
    q_nominal = np.full(seed.shape, np.nan)
    if is_ur_type(robot):
        solutions, valid = ik.ik_all(robot, poses)
        reachable = valid.any(axis=1)
        if reachable.any():
            q_nominal[reachable] = ik.ik(robot, poses[reachable], seed[reachable])
        distance = np.sum((ik.nearest_turn(solutions, seed[:, None]) - seed[:, None]) ** 2, axis=-1)
        own = valid[np.arange(len(seed)), np.argmin(distance, axis=1)]
        return reachable, own, q_nominal
    solved = numeric_ik.ik_robot(robot, poses, seed)
    q_nominal[solved.converged] = solved.q[solved.converged]
    return solved.converged, solved.converged, q_nominal
