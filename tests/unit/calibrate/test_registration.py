"""Re-registration of a fitted model to a later session's tracker frame (issue 29).

Truth: a UR5 with random geometric errors and joint-periodic errors that the
geometric model has no term for (the hybrid's kernel takes them up). Session
A is measured in one tracker frame and fitted; session B measures other poses
of the same robot in a frame moved by 2 m and turned by 40 degrees.
"""

import dataclasses

import numpy as np
import pytest
from beyond_data import true_robot

from calib_lib.calibrate import compensation, models, selection
from calib_lib.calibrate.models.auto import AutoModel
from calib_lib.calibrate.registration import WARN_RATIO, apply, register
from calib_lib.errors import DatasetError
from calib_lib.io import StaticSamples
from calib_lib.robot.geometry import rotation_vector_matrix

NOISE = 15e-6  # m per axis
HARMONICS = ((2, 2, 3e-4, 0.4), (3, 1, 3e-4, 1.0))  # (joint, order, rad, phase): ~60 um
CENTRE = np.array([0.0, -1.2, 1.2, -1.5, -1.57, 0.0])  # rad, the work volume's centre
AXIS = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
MOVED_R = rotation_vector_matrix(np.radians(40.0) * AXIS)
MOVED_T = np.array([1.2, 1.6, 0.0])  # m, |t| = 2 m
KERNEL = {"gamma": 8.0, "lam": 4.0, "p": 0.5}  # what the search chooses on these data


def _truth():
    robot, truth = true_robot(0)
    return robot, dataclasses.replace(truth, harmonics=HARMONICS)


def _samples(truth, rng, n, rotation=None, translation=None):
    """n poses about CENTRE measured with NOISE, then moved into another tracker frame
    (default: that of the truth)."""
    q = CENTRE + rng.uniform(-0.8, 0.8, (n, 6))
    xyz = truth.predict(q) + NOISE * rng.standard_normal((n, 3))
    if rotation is not None:
        xyz = xyz @ rotation.T + translation
    return StaticSamples(q, xyz, np.arange(n))


def _spread_rows(xyz, k):
    """k rows of xyz (N, 3), each the farthest from those chosen (the first: from the centre)."""
    rows = [int(np.argmax(np.linalg.norm(xyz - xyz.mean(axis=0), axis=1)))]
    while len(rows) < k:
        rows.append(int(np.argmax(np.min(np.linalg.norm(xyz[:, None] - xyz[rows], axis=2), 1))))
    return np.array(rows)


@pytest.fixture(scope="module")
def sessions():
    robot, truth = _truth()
    rng = np.random.default_rng(5)
    fit_a, test_a = _samples(truth, rng, 200), _samples(truth, rng, 100)
    b = _samples(truth, rng, 106, MOVED_R, MOVED_T)
    pool = np.arange(40)
    return {
        "robot": robot,
        "truth": truth,
        "A": fit_a,
        "A_test": test_a,
        "B_register": b.subset(pool[_spread_rows(b.xyz[pool], 6)]),
        "B_test": b.subset(np.arange(40, 106)),
    }


@pytest.fixture(scope="module")
def fitted(sessions):
    robot, a = sessions["robot"], sessions["A"]
    return {
        "geometric": models.fit("geometric", a, robot),
        "hybrid": models.fit("hybrid", a, robot, **KERNEL),
    }


def _error(model, samples) -> float:
    """Mean 3D error (m) of a model's predictions on samples."""
    return float(np.linalg.norm(samples.xyz - model.predict(samples.q), axis=1).mean())


@pytest.mark.parametrize("method", ["geometric", "hybrid"])
def test_registered_model_predicts_the_new_session_as_well_as_the_old(sessions, fitted, method):
    model = fitted[method]
    before = _error(model, sessions["A_test"])
    assert _error(model, sessions["B_test"]) > 1.0  # m: the unregistered model is metres off
    registered, report = register(model, sessions["B_register"])
    after = _error(registered, sessions["B_test"])
    assert after <= 1.2 * before  # the Done-when
    assert report.rotation_deg == pytest.approx(40.0, abs=0.01)
    assert report.translation_mm == pytest.approx(2000.0, abs=0.5)
    np.testing.assert_allclose(report.rotation, MOVED_R, atol=2e-4)
    assert report.warnings() == []
    assert len(report.distances_um) == 6 and report.distances_um.max() < 150


def test_the_hybrid_keeps_its_kernel_correction_turned_into_the_new_frame(sessions, fitted):
    hybrid = fitted["hybrid"]
    # the kernel residual is worth having here: without it the new session is worse
    assert _error(hybrid, sessions["A_test"]) < 0.7 * _error(
        fitted["geometric"], sessions["A_test"]
    )
    registered, _ = register(hybrid, sessions["B_register"])
    unturned = dataclasses.replace(registered, residual_rotation=None)
    assert _error(unturned, sessions["B_test"]) > 1.2 * _error(hybrid, sessions["A_test"])


def _drifting(robot, samples):
    """A geometric model with compliance, harmonics and drift, fitted to samples with a time."""
    timed = dataclasses.replace(samples, time=np.linspace(0.0, 7200.0, len(samples)))
    return models.fit(
        "geometric", timed, robot, compliance=True, harmonics=((2, 2),), drift=True
    ), timed


def test_every_method_registered_is_the_old_model_followed_by_the_transform(sessions, fitted):
    robot, a = sessions["robot"], sessions["A"]
    drifting, timed = _drifting(robot, a)
    every = [
        *fitted.values(),
        drifting,
        models.fit("nominal", a, robot),
        models.fit("mlssvr", a, robot, search="given", gamma=1.0, lam=1.0),
        AutoModel(selection.Selection(fitted["hybrid"].terms, []), fitted["hybrid"]),
    ]
    q, times = timed.q[:20], timed.time[:20]
    for model in every:
        moved = apply(model, MOVED_R, MOVED_T)
        again = models.from_dict(moved.to_dict())  # the file loads with the existing loaders
        assert again.method == model.method
        old = models.predict_at(model, q, time=times)
        for new in (moved, again):
            expected = old @ MOVED_R.T + MOVED_T
            np.testing.assert_allclose(models.predict_at(new, q, time=times), expected, atol=1e-11)


def test_compensation_is_the_same_in_the_base_frame_and_uses_the_new_tracker_frame(fitted):
    hybrid = fitted["hybrid"]
    moved = apply(hybrid, MOVED_R, MOVED_T)
    old_r, old_t = compensation.base_frame(hybrid)
    new_r, new_t = compensation.base_frame(moved)
    np.testing.assert_allclose(new_r, MOVED_R @ old_r, atol=1e-12)
    np.testing.assert_allclose(new_t, MOVED_R @ old_t + MOVED_T, atol=1e-12)
    base = np.array([[0.4, 0.1, 0.3], [-0.2, 0.45, 0.25]])  # m, targets in the base frame
    tracker_old = base @ old_r.T + old_t
    mapped, _ = compensation.to_base_frame(moved, tracker_old @ MOVED_R.T + MOVED_T)
    np.testing.assert_allclose(mapped, base, atol=1e-12)
    before = compensation.compensate_targets(hybrid, base, progress=False)
    after = compensation.compensate_targets(moved, base, progress=False)
    np.testing.assert_allclose(after.q, before.q, atol=1e-9)
    np.testing.assert_allclose(after.residual_m, before.residual_m, atol=1e-9)


def test_collinear_poses_are_refused_with_the_dataset_named(sessions, fitted, tmp_path):
    robot, truth = sessions["robot"], sessions["truth"]
    targets = np.array([0.35, 0.0, 0.3]) + np.outer(np.linspace(0, 0.3, 4), [0.0, 1.0, 0.2])
    q = compensation.nominal_joints(robot, np.eye(3), np.zeros(3), targets, CENTRE)
    assert np.isfinite(q).all()
    line = StaticSamples(q, truth.predict(q), np.arange(4), path=tmp_path / "line" / "poses.csv")
    with pytest.raises(DatasetError, match=r"line.poses\.csv: the poses lie \(nearly\) on a line"):
        register(fitted["geometric"], line)


def test_fewer_than_four_poses_are_refused(sessions, fitted):
    three = sessions["B_register"].subset(np.arange(3))
    with pytest.raises(DatasetError, match="at least 4 static poses, got 3"):
        register(fitted["geometric"], three)


def test_a_changed_tool_is_warned_about(sessions, fitted):
    """A reflector moved by 1 mm on the flange: no rigid transform explains the new poses."""
    truth = sessions["truth"]
    params = truth.params.copy()
    params[-3:] += [1e-3, 0.0, 0.0]  # the tool point t_x, t_y, t_z
    changed = dataclasses.replace(truth, params=params)
    rng = np.random.default_rng(9)
    b = _samples(changed, rng, 40, MOVED_R, MOVED_T)
    _, report = register(fitted["geometric"], b.subset(_spread_rows(b.xyz, 8)))
    assert report.ratio > WARN_RATIO
    (line,) = report.warnings()
    assert "the robot, the tool or the mounting changed: recalibrate" in line


def test_the_residual_per_coordinate_is_that_of_the_noise_on_average():
    """A perfect model: with the 6 fitted parameters taken out, E[sigma^2] = noise^2 (on 4
    poses, 6 of their 12 coordinates are left; the plain mean square would be half)."""
    robot, truth = true_robot(3)
    perfect = models.NominalModel(robot, truth.rotation, truth.translation)
    rng = np.random.default_rng(11)
    squares = []
    for _ in range(400):
        q = CENTRE + rng.uniform(-0.8, 0.8, (4, 6))
        xyz = perfect.predict(q) + NOISE * rng.standard_normal((4, 3))
        squares.append(register(perfect, StaticSamples(q, xyz, np.arange(4)))[1].sigma_m ** 2)
    assert np.mean(squares) == pytest.approx(NOISE**2, rel=0.1)
