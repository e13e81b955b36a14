"""A calibrated model's tool pose in its base frame, its joint Jacobian, and Newton's method
to the joints that reach a target pose (``compensation``'s solver).

``model_pose``: tool positions (the model's prediction, mapped into its base frame) and
orientations (``model_rotations``: its calibrated chain at the arm's joints);
``pose_jacobian``: d (position, orientation) / d q by central differences; ``newton``:
Gauss-Newton steps (minimum norm) to ``POSITION_TOL`` and ``ORIENTATION_TOL``.
"""

from __future__ import annotations

import math

import numpy as np

from calib_lib.robot import kinematics

STEP = 1e-6  # rad, finite-difference step of the joint Jacobian
POSITION_TOL = 1e-9  # m, Newton's method stops below this position error
ORIENTATION_TOL = 1e-9  # rad, and below this orientation error
ITERATIONS = 20


def chain_rotations(q, chain) -> np.ndarray:
    """Flange orientations (N, 3, 3) of the parametric chain (``kinematics.param_names``).

    The product of Rz(q_i + theta_i) Rx(alpha_i) Ry(beta_i): the lengths do not rotate.
    """
    q = np.atleast_2d(q)
    out = np.broadcast_to(np.eye(3), (len(q), 3, 3))
    for i in range(q.shape[1]):
        theta, _, _, alpha, beta = chain[5 * i : 5 * i + 5]
        angle = q[:, i] + theta
        c, s = np.cos(angle), np.sin(angle)
        rz = np.zeros((len(q), 3, 3))
        rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1], rz[:, 2, 2] = c, -s, s, c, 1.0
        ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
        rx_ry = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]]) @ np.array(
            [[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]]
        )
        out = out @ rz @ rx_ry
    return out


def model_rotations(model, q) -> np.ndarray:
    """Tool orientations (N, 3, 3) in the model's base frame.

    Geometric: its calibrated chain (at the arm's joints: with the compliance
    deflection and the joint-periodic errors of its options); hybrid: its
    geometric part (the MLS-SVR corrects positions only); nominal: the
    nominal chain. Joint-periodic terms are held outside the measured ranges as in the
    model's positions (``calibrate.domain``).
    """
    q = np.atleast_2d(q)
    if model.method == "nominal":
        return kinematics.pose(model.robot, q)[:, :3, :3]
    geometric = getattr(model, "geometric", model)
    arm = geometric.measurement.joints(q, geometric.values, geometric.domain)
    return kinematics.base_turned(geometric.robot, chain_rotations(arm, geometric.chain))


def asym(e) -> np.ndarray:
    """vee((E - E') / 2) of rotations (..., 3, 3): sin(angle) axis, ~ the rotation vector."""
    return 0.5 * np.stack(
        [e[..., 2, 1] - e[..., 1, 2], e[..., 0, 2] - e[..., 2, 0], e[..., 1, 0] - e[..., 0, 1]],
        axis=-1,
    )


def rotation_angle(e) -> np.ndarray:
    """Rotation angles (N,) in rad of rotations (N, 3, 3), accurate near 0."""
    cos = (np.trace(e, axis1=-2, axis2=-1) - 1) / 2
    return np.arctan2(np.linalg.norm(asym(e), axis=-1), cos)


def model_pose(model, frame, q):
    """(tool positions (N, 3) m, orientations (N, 3, 3)) in the model's base frame."""
    rotation, translation = frame
    return (model.predict(q) - translation) @ rotation, model_rotations(model, q)


def pose_jacobian(model, frame, q) -> np.ndarray:
    """d (position, orientation) / d q, (N, 6, n) by central differences (m/rad, rad/rad)."""
    n, joints = q.shape
    steps = np.concatenate([np.eye(joints), -np.eye(joints)]) * STEP  # (2 n, n)
    p, r = model_pose(model, frame, (q[None] + steps[:, None]).reshape(-1, joints))
    p, r = p.reshape(2, joints, n, 3), r.reshape(2, joints, n, 3, 3)
    jac = np.empty((n, 6, joints))
    jac[:, :3] = np.transpose(p[0] - p[1], (1, 2, 0)) / (2 * STEP)
    turn = asym(r[0] @ np.swapaxes(r[1], -1, -2))  # (6, n, 3)
    jac[:, 3:] = np.transpose(turn, (1, 2, 0)) / (2 * STEP)
    return jac


def newton(model, frame, q, positions, rotations):
    """(q, position error (N,) m, orientation error (N,) rad) after Newton's method."""
    q = q.copy()
    active = np.arange(len(q))
    for _ in range(ITERATIONS + 1):
        p, r = model_pose(model, frame, q[active])
        e = np.concatenate(
            [positions[active] - p, asym(rotations[active] @ np.swapaxes(r, -1, -2))], axis=1
        )
        done = (np.linalg.norm(e[:, :3], axis=1) < POSITION_TOL) & (
            np.linalg.norm(e[:, 3:], axis=1) < ORIENTATION_TOL
        )
        active = active[~done]
        if not active.size:
            break
        jac = pose_jacobian(model, frame, q[active])
        jjt = jac @ np.swapaxes(jac, 1, 2) + 1e-14 * np.eye(6)
        step = np.linalg.solve(jjt, e[~done][..., None])
        q[active] += (np.swapaxes(jac, 1, 2) @ step)[..., 0]
    p, r = model_pose(model, frame, q)
    position_error = np.linalg.norm(positions - p, axis=1)
    return q, position_error, rotation_angle(rotations @ np.swapaxes(r, -1, -2))
