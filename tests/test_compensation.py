"""Compensation reduces the positioning error that a simulated true robot actually reaches."""

import numpy as np
import pytest
from beyond_data import general_joints, measure, true_robot

from calib_lib.calibrate import compensation, models, planning
from calib_lib.evaluate import compensation as simulated_compensation
from calib_lib.robot import kinematics
from calib_lib.simulate import simulate


@pytest.fixture(scope="module")
def calibrated():
    robot, true_model = true_robot(seed=31, scale=3.0)
    samples = measure(true_model, general_joints(np.random.default_rng(32), 200))
    targets_q = planning.candidate_poses(robot, 150, seed=33, orientation="tool-down")
    targets = kinematics.fk(robot, targets_q) @ true_model.rotation.T + true_model.translation
    return robot, true_model, samples, targets


@pytest.mark.parametrize("method", ["geometric", "hybrid"])
def test_compensated_joints_reach_the_targets(calibrated, method):
    robot, true_model, samples, targets = calibrated
    model = models.fit(method, samples, robot)
    nominal = models.fit("nominal", samples, robot)
    study = simulated_compensation.simulation_study(model, nominal, true_model, targets)
    errors = study["errors"]
    assert errors["nominal"]["mean3d_um"] > 150
    assert errors["compensated"]["mean3d_um"] < 15  # single-measurement noise is 17 um (3D)
    assert errors["compensated"]["max_um"] < 0.2 * errors["nominal"]["mean3d_um"]
    assert np.abs(study["compensation"].model_residual).max() < 1e-9
    reached = true_model.predict(study["compensation"].q)
    np.testing.assert_allclose(reached, study["reached_compensated"])
    # minimum-norm corrections: the joints move by well under a degree
    assert np.abs(study["compensation"].q - study["compensation"].q_nominal).max() < 0.01


def test_compensation_on_the_paper_scenario():
    """The simulator's robot, calibrated from its tool-down program, on tool-down targets."""
    from calib_lib.evaluate import noise_floor
    from calib_lib.evaluate.pose_count import recording_samples

    rec = simulate("paper", seed=1)
    samples = recording_samples(rec)
    true_model = noise_floor.from_recording(rec)
    model = models.fit("geometric", samples, rec.robot)
    nominal = models.fit("nominal", samples, rec.robot)
    q = planning.candidate_poses(rec.robot, 100, seed=34, orientation="tool-down")
    targets = true_model.predict(q)
    study = simulated_compensation.simulation_study(model, nominal, true_model, targets)
    before, after = (study["errors"][k]["mean3d_um"] for k in ("nominal", "compensated"))
    assert after < 0.15 * before and after < 20
    result = compensation.compensate(model, targets, *model.base_transform())
    np.testing.assert_allclose(model.predict(result.q), targets, atol=1e-9)
