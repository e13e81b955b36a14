"""A 7-joint arm for the tests of chains that are not UR-type: a KUKA-iiwa-like standard DH
table (redundant) with small link offsets and a tool point."""

import math

import numpy as np

from calib_lib.robot.robots import Robot

D7 = (0.34, 0.0, 0.4, 0.0, 0.4, 0.0, 0.126)
A7 = (0.0, 0.01, 0.0, -0.01, 0.0, 0.02, 0.0)
ALPHA7 = (-math.pi / 2, math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, math.pi / 2, 0.0)
THETA7 = (0.0, 0.1, 0.0, -0.2, 0.0, 0.0, 0.3)
TOOL7 = (0.01, -0.02, 0.1)
ARM7 = Robot("arm7", D7, A7, ALPHA7, THETA7, tuple(f"joint_{i}" for i in range(1, 8)), TOOL7)


def params7() -> np.ndarray:
    """The arm's parametric chain (``kinematics.param_names(7)``), written out here."""
    rows = np.column_stack([THETA7, D7, A7, ALPHA7, np.zeros(7)])
    return np.concatenate([rows.ravel(), TOOL7])


def dh_poses(q, theta=THETA7, d=D7, a=A7, alpha=ALPHA7, tool=TOOL7) -> np.ndarray:
    """Independent reference: tool poses (N, 4, 4) as a per-sample product of 4x4 DH matrices."""
    q = np.atleast_2d(q)
    out = np.empty((len(q), 4, 4))
    for k, joints in enumerate(q):
        chain = np.eye(4)
        for i, qi in enumerate(joints):
            ct, st = math.cos(qi + theta[i]), math.sin(qi + theta[i])
            ca, sa = math.cos(alpha[i]), math.sin(alpha[i])
            chain = chain @ np.array(
                [
                    [ct, -st * ca, st * sa, a[i] * ct],
                    [st, ct * ca, -ct * sa, a[i] * st],
                    [0.0, sa, ca, d[i]],
                    [0.0, 0.0, 0.0, 1.0],
                ]
            )
        out[k] = chain
        out[k, :3, 3] = (chain @ np.append(tool, 1.0))[:3]
    return out
