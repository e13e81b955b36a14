"""Gravity torques of a UR-type arm from a lumped-mass model (N m).

Shared physics of the simulator (the true robot's joint compliance) and of
the calibration models (compliance parameters). Lumped masses: the upper arm
at the middle of a2, the forearm at the middle of a3, the wrist (links 4-6
and the tool) at the wrist-1 centre; the base stands upright (gravity along
-z of the base frame). The gravity potential is U = g sum m z with
z_elbow = d1 + a2 sin(theta2), z_wrist = z_elbow + a3 sin(theta2 + theta3),
and the torque on the joints is tau = -dU/dq. Only joints 2 and 3 carry
torque in this model (joint 1 is vertical; the wrist is a point mass).
"""

from __future__ import annotations

import numpy as np

from calib_lib.robot.robots import Robot

#: UR5 link masses (kg) of the published dynamics: upper arm, forearm; the
#: wrist (links 4-6) plus the 170 g reflector lumped at the wrist centre
LINK_MASS = {"upper_arm": 8.393, "forearm": 2.275, "wrist": 1.219 + 1.219 + 0.1879 + 0.170}
GRAVITY = 9.80665


def gravity_torque(robot: Robot, q, link_mass: dict | None = None) -> np.ndarray:
    """Gravity torques (N, 6) in N m on the joints, nonzero for joints 2 and 3.

    Args:
        robot: UR-type structure (a2, a3 and the theta offsets are used).
        q: joint angles (N, 6) or (6,) in rad.
        link_mass: masses as ``LINK_MASS`` (default).
    """
    mass = LINK_MASS if link_mass is None else link_mass
    q = np.atleast_2d(np.asarray(q, dtype=float))
    out = np.zeros_like(q)
    a2, a3 = robot.a[1], robot.a[2]
    th2 = q[:, 1] + robot.theta_offset[1]
    th23 = th2 + q[:, 2] + robot.theta_offset[2]
    m2, m3, mw = mass["upper_arm"], mass["forearm"], mass["wrist"]
    du3 = GRAVITY * (0.5 * m3 + mw) * a3 * np.cos(th23)
    du2 = GRAVITY * (0.5 * m2 + m3 + mw) * a2 * np.cos(th2) + du3
    out[:, 1] = -du2
    out[:, 2] = -du3
    return out
