"""The SymPy expressions of the generated kinematics functions (``calib_lib.robot.kinematics``).

Built only when the generated code is not cached (``calib_lib.robot.codegen``):

- ``robot_exprs``: a robot's tool position, pose and regressors from its
  derivation (``symbolic.derive``), in the joint angles q1..qn, the DH
  offsets theta1..thetan and the length symbols of ``structure.length_values``;
- ``parametric_exprs``: the position and Jacobian of the parametric chain
  (theta, d, a, alpha, Hayati's beta per joint, then the tool point) of n joints.
"""

from __future__ import annotations

import sympy as sp

from calib_lib.robot import symbolic
from calib_lib.robot.robots import Robot
from calib_lib.robot.structure import AXES


def robot_exprs(robot: Robot, which: str) -> list:
    """The robot's ``"position"`` (3), ``"pose"`` (the 3 x 4 upper rows, row by row) or
    ``"regressors"`` (Phi's columns) as expressions of q, theta and the lengths."""
    deriv = symbolic.derive(robot)
    n = robot.n_joints
    q = sp.symbols(f"q1:{n + 1}", real=True)
    theta = sp.symbols(f"theta1:{n + 1}", real=True)
    trig = {deriv.c[i]: sp.cos(q[i] + theta[i]) for i in range(n)}
    trig |= {deriv.s[i]: sp.sin(q[i] + theta[i]) for i in range(n)}
    if which == "position":
        exprs = [deriv.pose[i, 3] for i in range(3)]
    elif which == "pose":
        exprs = [deriv.pose[i, j] for i in range(3) for j in range(4)]
    else:
        exprs = [m for axis in AXES for m in deriv.regressors[axis]]
    return [sp.sympify(e).xreplace(trig) for e in exprs]


def _hayati_transform(q, theta, d, a, alpha, beta) -> sp.Matrix:
    """Rz(q + theta) Tz(d) Tx(a) Rx(alpha) Ry(beta)."""
    ry = sp.Matrix(
        [
            [sp.cos(beta), 0, sp.sin(beta), 0],
            [0, 1, 0, 0],
            [-sp.sin(beta), 0, sp.cos(beta), 0],
            [0, 0, 0, 1],
        ]
    )
    return (
        symbolic.link_transform(
            sp.cos(q + theta), sp.sin(q + theta), d, a, sp.cos(alpha), sp.sin(alpha)
        )
        * ry
    )


def parametric_exprs(n: int, names: list[str]) -> tuple[list, list]:
    """(position (3), Jacobian (3 x P, row by row)) of the n-joint parametric chain whose
    P parameters are named ``names`` (``kinematics.param_names``).

    The Jacobian uses the product rule on the chain: d p / d theta_i =
    (A_1 ... dA_i ... A_n t)[:3], with prefix and suffix products shared, far
    faster than differentiating the expanded product.
    """
    q_syms = sp.symbols(f"q1:{n + 1}", real=True)
    p_syms = sp.symbols(names, real=True)
    links = [_hayati_transform(q_syms[i], *p_syms[5 * i : 5 * i + 5]) for i in range(n)]
    tool = sp.Matrix([*p_syms[5 * n :], 1])
    prefix = [sp.eye(4)]
    for link in links:
        prefix.append(prefix[-1] * link)
    suffix = [tool]
    for link in reversed(links):
        suffix.insert(0, link * suffix[0])
    position = list(suffix[0])[:3]
    columns = []
    for i, link in enumerate(links):
        for p in p_syms[5 * i : 5 * i + 5]:
            columns.append(list(prefix[i] * link.diff(p) * suffix[i + 1])[:3])
    for k in range(3):
        columns.append(list(prefix[n][:3, k]))
    jacobian = [columns[j][r] for r in range(3) for j in range(len(columns))]
    return position, jacobian
