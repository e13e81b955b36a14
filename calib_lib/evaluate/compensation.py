"""Compensation judged on a simulated robot whose true model is known.

What the true robot (``noise_floor.TrueModel``) reaches with the nominal joints
(no calibration) and with the joints that a calibrated model compensates
(``calib_lib.calibrate.compensation``).
"""

from __future__ import annotations

from calib_lib.calibrate.compensation import Compensation, nominal_joints, solve_joints
from calib_lib.evaluate import metrics
from calib_lib.robot.workspace import HOME_Q


def simulated_errors(true_model, targets, q_nominal, q_compensated) -> dict:
    """Error statistics (um) of the true positions reached, without and with compensation."""
    return {
        "nominal": metrics.error_stats(true_model.predict(q_nominal), targets),
        "compensated": metrics.error_stats(true_model.predict(q_compensated), targets),
    }


def simulation_study(model, nominal_model, true_model, targets, q_seed=HOME_Q) -> dict:
    """Compensated vs nominal joints for targets, scored on a simulated true robot.

    The nominal joints come from the nominal model's registration (what the
    robot does without calibration); the compensated ones start from them.

    Returns:
        {"errors": ``simulated_errors``, "compensation": Compensation,
        "reached_nominal", "reached_compensated": true positions (N, 3) m}.
    """
    q0 = nominal_joints(
        nominal_model.robot, nominal_model.rotation, nominal_model.translation, targets, q_seed
    )
    q, residual = solve_joints(model, targets, q0)
    return {
        "errors": simulated_errors(true_model, targets, q0, q),
        "compensation": Compensation(q0, q, residual),
        "reached_nominal": true_model.predict(q0),
        "reached_compensated": true_model.predict(q),
    }
