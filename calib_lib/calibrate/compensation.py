"""Compensation: joint angles that a calibrated model says reach a target.

For target tool positions in the tracker frame, ``compensate`` starts from
the nominal analytic IK (``calib_lib.robot.ik``) of a tool-down pose at the target
mapped into the base frame by a registration (R, t), then corrects the
joints by minimum-norm Gauss-Newton steps on the calibrated model's position
error (dq = J' (J J' + mu I)^-1 r with the 3 x 6 Jacobian of the model's
``predict`` by central differences), which changes the joints as little as
possible, so the tool stays nearly pointing down. It works with any model
that has ``predict`` (geometric, hybrid, mlssvr).

``calib_lib.evaluate.compensation`` says what a simulated robot whose truth is
known actually reaches with the nominal and the compensated joints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calib_lib.robot import ik
from calib_lib.robot.robots import Robot
from calib_lib.robot.workspace import HOME_Q

STEP = 1e-6  # rad, finite-difference step of the joint Jacobian


def nominal_joints(robot: Robot, rotation, translation, targets, q_seed=HOME_Q) -> np.ndarray:
    """Nominal analytic IK (N, 6) of tool-down poses at tracker-frame targets.

    The targets are mapped into the base frame by p_base = R' (p - t).
    """
    base = (np.atleast_2d(targets) - translation) @ np.asarray(rotation)
    return ik.ik(robot, ik.tool_down_pose(base), q_seed)


def joint_jacobian(model, q) -> np.ndarray:
    """d predict / d q, (N, 3, 6) by central differences."""
    q = np.atleast_2d(q)
    out = np.empty((len(q), 3, q.shape[1]))
    for j in range(q.shape[1]):
        step = np.zeros(q.shape[1])
        step[j] = STEP
        out[:, :, j] = (model.predict(q + step) - model.predict(q - step)) / (2 * STEP)
    return out


def solve_joints(model, targets, q_start, iterations: int = 20, tol: float = 1e-10):
    """(q (N, 6), position residual (N, 3) m) with model.predict(q) ~= targets."""
    q = np.array(np.atleast_2d(q_start), dtype=float)
    targets = np.atleast_2d(targets)
    residual = targets - model.predict(q)
    for _ in range(iterations):
        if np.max(np.abs(residual)) < tol:
            break
        jac = joint_jacobian(model, q)
        jjt = jac @ np.swapaxes(jac, 1, 2) + 1e-12 * np.eye(3)
        step = np.einsum("nji,nj->ni", jac, np.linalg.solve(jjt, residual[..., None])[..., 0])
        q += step
        residual = targets - model.predict(q)
    return q, residual


@dataclass(frozen=True)
class Compensation:
    """Nominal and compensated joints of targets, and the model's residual."""

    q_nominal: np.ndarray
    q: np.ndarray
    model_residual: np.ndarray


def compensate(model, targets, rotation, translation, q_seed=HOME_Q) -> Compensation:
    """Joints (N, 6) that ``model`` says reach tracker-frame targets (N, 3) m.

    Args:
        model: a calibrated model (``predict(q)`` in the tracker frame).
        targets: (N, 3) tool positions in the tracker frame (m).
        rotation, translation: a base-to-tracker registration for the start
            (e.g. the nominal model's, or the geometric model's base transform).
        q_seed: configuration whose IK branch is used.
    """
    q0 = nominal_joints(model.robot, rotation, translation, targets, q_seed)
    q, residual = solve_joints(model, targets, q0)
    return Compensation(q0, q, residual)
