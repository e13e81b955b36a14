"""Independent reference kinematics for the robot tests: plain NumPy products of 4x4 matrices."""

import numpy as np


def rot(axis, angle):
    """Rotation (4, 4) by angle (rad) about a unit axis (Rodrigues' formula)."""
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    out = np.eye(4)
    out[:3, :3] = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k
    return out


def trans(xyz):
    out = np.eye(4)
    out[:3, 3] = xyz
    return out


X, Y, Z = np.eye(3)


def craig_pose(a, alpha, d, theta, flange_d, q):
    """Modified DH: prod Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i + q_i) Tz(d_i), Tz(flange_d)."""
    T = np.eye(4)
    for i, qi in enumerate(q):
        T = T @ rot(X, alpha[i]) @ trans(a[i] * X) @ rot(Z, theta[i] + qi) @ trans(d[i] * Z)
    return T @ trans(flange_d * Z)


def urdf_pose(joints, q):
    """URDF chain: per joint Trans(xyz) Rz(yaw) Ry(pitch) Rx(roll), then Rot(axis, q) if it moves.

    joints: (xyz, rpy, axis or None for a fixed joint).
    """
    T, k = np.eye(4), 0
    for xyz, (r, p, y), axis in joints:
        T = T @ trans(xyz) @ rot(Z, y) @ rot(Y, p) @ rot(X, r)
        if axis is not None:
            T = T @ rot(axis, q[k])
            k += 1
    return T
