"""Step 00: the symbolic FK and regressors of a robot, and their numeric check."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from calib_lib.robot import kinematics, symbolic
from calib_lib.robot.robots import Robot, load_robot

CHECK_POSES = 2000  # random poses of the numeric check
CHECK_TOL_M = 1e-12


@dataclass(frozen=True)
class Derivation:
    """What notebook 00 shows. Errors in m over ``CHECK_POSES`` random poses."""

    robot: Robot
    derivation: symbolic.Derivation
    dh_table: pd.DataFrame
    regressor_table: pd.DataFrame
    errata_table: pd.DataFrame
    fk_error_m: float
    phi_error_m: float
    phi_shape: tuple[int, int]
    n_poses: int = CHECK_POSES


def derive(robot: str) -> Derivation:
    """Derive the FK of a built-in robot or robot YAML and check the generated functions
    against an independent chain of 4x4 products (AssertionError beyond 1e-12 m)."""
    model = load_robot(robot)
    deriv = symbolic.derive(model)
    dh = pd.DataFrame(
        {
            "theta offset (rad)": model.theta_offset,
            "d (m)": model.d,
            "a (m)": model.a,
            "alpha (rad)": model.alpha,
        },
        index=pd.Index(range(1, model.n_joints + 1), name="link"),
    )
    rows = [
        (axis, str(m), str(c))
        for axis in symbolic.AXES
        for m, c in zip(deriv.regressors[axis], deriv.coefficients[axis], strict=True)
    ]
    regressors = pd.DataFrame(rows, columns=["axis", "regressor", "coefficient"])
    errata = pd.DataFrame([vars(e) for e in symbolic.errata()])
    q = np.random.default_rng(0).uniform(-np.pi, np.pi, (CHECK_POSES, model.n_joints))
    reference = kinematics.fk_reference(model, q)
    fk_error = float(np.abs(kinematics.fk(model, q) - reference).max())
    phi = kinematics.regressor_matrix(model, q)
    phi_error = float(np.abs(phi @ kinematics.coefficient_matrix(model) - reference).max())
    if not (fk_error < CHECK_TOL_M and phi_error < CHECK_TOL_M):
        raise AssertionError(f"generated kinematics of {model.name} disagree with the chain")
    return Derivation(model, deriv, dh, regressors, errata, fk_error, phi_error, phi.shape)
