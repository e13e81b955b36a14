"""Compensation judged on a simulated robot whose true model is known.

What the true robot (``noise_floor.TrueModel``) reaches with the nominal joints
(no calibration) and with the joints that a calibrated model compensates
(``calib_lib.calibrate.compensation``).
"""

from __future__ import annotations

import numpy as np

from calib_lib.calibrate.compensation import OK, base_frame, compensate_targets, nominal_joints
from calib_lib.evaluate import metrics
from calib_lib.robot.workspace import HOME_Q


def simulated_errors(true_model, targets, q_nominal, q_compensated) -> dict:
    """Error statistics (um) of the true positions reached, without and with compensation."""
    return {
        "nominal": metrics.error_stats(true_model.predict(q_nominal), targets),
        "compensated": metrics.error_stats(true_model.predict(q_compensated), targets),
    }


def simulation_study(model, nominal_model, true_model, targets, q_seed=HOME_Q) -> dict:
    """Compensated vs nominal joints for tracker-frame targets (N, 3) m, scored on a
    simulated true robot.

    The nominal joints come from the nominal model's registration (what the
    robot does without calibration); the compensated ones are
    ``compensate_targets`` of the calibrated model (tool down in its base frame),
    on the IK branch nearest to the nominal joints.

    Returns:
        {"errors": ``simulated_errors``, "compensation": CompensationResult,
        "reached_nominal", "reached_compensated": true positions (N, 3) m}.
    """
    q0 = nominal_joints(
        nominal_model.robot, nominal_model.rotation, nominal_model.translation, targets, q_seed
    )
    rotation, translation = base_frame(model)
    result = compensate_targets(model, (np.asarray(targets) - translation) @ rotation, q_seed=q0)
    if not np.all(result.status == OK):
        bad = int(np.sum(result.status != OK))
        raise ValueError(f"{bad} of {len(targets)} targets could not be compensated")
    return {
        "errors": simulated_errors(true_model, targets, q0, result.q),
        "compensation": result,
        "reached_nominal": true_model.predict(q0),
        "reached_compensated": true_model.predict(result.q),
    }
