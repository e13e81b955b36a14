"""Re-registration of a fitted model to a later session's tracker frame (issue 29): session A
fitted, session B measured in a frame moved by 2 m and turned by 40 degrees
(``session_data``)."""

import dataclasses
import json

import numpy as np
import pytest
from beyond_data import true_robot
from session_data import (
    CENTRE,
    KERNEL,
    MOVED_R,
    MOVED_T,
    NOISE,
    samples,
    spread_rows,
    truth,
)

from calib_lib.calibrate import compensation, models, registration, selection
from calib_lib.calibrate.models.auto import AutoModel
from calib_lib.calibrate.registration import WARN_RATIO, apply, register
from calib_lib.calibrate.registration_plan import INTERIOR, farthest_points, reference_poses
from calib_lib.errors import DatasetError
from calib_lib.io import StaticSamples
from calib_lib.io.records import Channels
from calib_lib.robot import kinematics
from calib_lib.robot.geometry import matrix_quaternions, quaternion_matrices, rotation_vector_matrix
from calib_lib.workbook.cli import main

POOLS = 5  # independent registrations, each from its own pool of POOL poses of session B
POOL = 20


@pytest.fixture(scope="module")
def sessions():
    """Session A: 200 poses to fit, 400 held out; session B: POOLS x POOL poses to register
    with, 400 to check."""
    robot, true_model = truth()
    rng = np.random.default_rng(5)
    fit_a, test_a = samples(true_model, rng, 200), samples(true_model, rng, 400)
    b = samples(true_model, rng, POOLS * POOL + 400, MOVED_R, MOVED_T)
    return {
        "robot": robot,
        "true_model": true_model,
        "A": fit_a,
        "A_test": test_a,
        "B_pools": [b.subset(np.arange(k * POOL, (k + 1) * POOL)) for k in range(POOLS)],
        "B_register": _spread(b.subset(np.arange(POOL)), 6),
        "B_test": b.subset(np.arange(POOLS * POOL, len(b))),
    }


def _spread(data, k):
    """k well-spread poses of static samples (``spread_rows``)."""
    return data.subset(spread_rows(data.xyz, k))


@pytest.fixture(scope="module")
def fitted(sessions):
    robot, a = sessions["robot"], sessions["A"]
    return {
        "geometric": models.fit("geometric", a, robot),
        "hybrid": models.fit("hybrid", a, robot, **KERNEL),
    }


def _error(model, data) -> float:
    """Mean 3D error (m) of a model's predictions on data (static samples)."""
    return float(np.linalg.norm(data.xyz - model.predict(data.q), axis=1).mean())


@pytest.mark.parametrize("method", ["geometric", "hybrid"])
@pytest.mark.parametrize(("poses", "bound"), [(6, 1.35), (12, 1.2)])
def test_registered_model_predicts_the_new_session_nearly_as_well_as_the_old(
    sessions, fitted, method, poses, bound
):
    """The issue's Done-when: within 1.2 x the model's held-out error of session A.

    The rigid fit's own error adds about 2 / N of the residual variance at N poses
    (6 parameters from 3 N coordinates): sqrt(1 + 2/6) = 1.15 at 6 poses, 1.08 at 12,
    more where the model is worse at the well-spread (edge) poses. Measured here, as
    the mean of POOLS registrations: 6 poses 1.11 (geometric) and 1.28 (hybrid), 12
    poses 1.02 and 1.09; over truth seeds 5-11, 1.11-1.29 at 6 poses and 1.02-1.18 at 12.
    So 1.2 x holds from about 10 poses; 6 give about 1.3 x.
    """
    model = fitted[method]
    before = _error(model, sessions["A_test"])
    assert _error(model, sessions["B_test"]) > 1.0  # m: the unregistered model is metres off
    ratios = []
    for pool in sessions["B_pools"]:
        registered, report = register(model, _spread(pool, poses))
        ratios.append(_error(registered, sessions["B_test"]) / before)
        assert report.rotation_deg == pytest.approx(40.0, abs=0.02)
        assert report.translation_mm == pytest.approx(2000.0, abs=1.0)
        np.testing.assert_allclose(report.rotation, MOVED_R, atol=3e-4)
        assert report.warnings() == []
        assert len(report.distances_um) == poses and report.distances_um.max() < 200
    assert np.mean(ratios) <= bound


def test_the_hybrid_keeps_its_kernel_correction_turned_into_the_new_frame(sessions, fitted):
    hybrid, a_test = fitted["hybrid"], sessions["A_test"]
    # the kernel residual is worth having here: without it the new session is worse
    assert _error(hybrid, a_test) < 0.7 * _error(fitted["geometric"], a_test)
    registered, _ = register(hybrid, _spread(sessions["B_pools"][0], 12))
    unturned = dataclasses.replace(registered, residual_rotation=None)
    turned_error = _error(registered, sessions["B_test"])
    assert _error(unturned, sessions["B_test"]) > 1.15 * turned_error  # measured: 1.24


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
    robot, true_model = sessions["robot"], sessions["true_model"]
    targets = np.array([0.35, 0.0, 0.3]) + np.outer(np.linspace(0, 0.3, 4), [0.0, 1.0, 0.2])
    q = compensation.nominal_joints(robot, np.eye(3), np.zeros(3), targets, CENTRE)
    assert np.isfinite(q).all()
    line = StaticSamples(
        q, true_model.predict(q), np.arange(4), path=tmp_path / "line" / "poses.csv"
    )
    with pytest.raises(DatasetError, match=r"line.poses\.csv: the poses lie \(nearly\) on a line"):
        register(fitted["geometric"], line)


def test_fewer_than_four_poses_are_refused(sessions, fitted):
    three = sessions["B_register"].subset(np.arange(3))
    with pytest.raises(DatasetError, match="at least 4 static poses, got 3"):
        register(fitted["geometric"], three)


def test_a_changed_tool_is_warned_about(sessions, fitted):
    """A reflector moved by 1 mm on the flange: no rigid transform explains the new poses."""
    true_model = sessions["true_model"]
    params = true_model.params.copy()
    params[-3:] += [1e-3, 0.0, 0.0]  # the tool point t_x, t_y, t_z
    changed = dataclasses.replace(true_model, params=params)
    rng = np.random.default_rng(9)
    b = samples(changed, rng, 40, MOVED_R, MOVED_T)
    _, report = register(fitted["geometric"], b.subset(spread_rows(b.xyz, 8)))
    assert report.ratio > WARN_RATIO
    (line,) = report.warnings()
    assert "the robot, the tool or the mounting changed: recalibrate" in line
    # the model file's registration entry says the same (calib iso9283 evaluate reads it)
    assert registration.stored_warning(report.to_dict()) == [line.removeprefix("warning: ")]
    assert registration.stored_warning(None) == []


def test_the_residual_per_coordinate_is_that_of_the_noise_on_average():
    """A perfect model: with the 6 fitted parameters taken out, E[sigma^2] = noise^2 (on 4
    poses, 6 of their 12 coordinates are left; the plain mean square would be half)."""
    robot, true_model = true_robot(3)
    perfect = models.NominalModel(robot, true_model.rotation, true_model.translation)
    rng = np.random.default_rng(11)
    squares = []
    for _ in range(400):
        q = CENTRE + rng.uniform(-0.8, 0.8, (4, 6))
        xyz = perfect.predict(q) + NOISE * rng.standard_normal((4, 3))
        squares.append(register(perfect, StaticSamples(q, xyz, np.arange(4)))[1].sigma_m ** 2)
    assert np.mean(squares) == pytest.approx(NOISE**2, rel=0.1)


def test_a_full_pose_model_turns_its_probe_orientations_too(sessions):
    """A 6-DoF probe's predicted orientations follow the new frame: R_new = R R_old."""
    robot, true_model, a = sessions["robot"], sessions["true_model"], sessions["A"]
    probe = rotation_vector_matrix([0.1, -0.2, 0.3])
    flange = kinematics.base_turned(
        robot, kinematics.flange_rotation_params(a.q, true_model.params)
    )
    measured = matrix_quaternions(true_model.rotation @ flange @ probe)
    oriented = dataclasses.replace(a, channels=Channels(orientation=measured))
    model = models.fit("geometric", oriented, robot)
    assert model.measurement.probe_rotation0 is not None
    moved = models.from_dict(apply(model, MOVED_R, MOVED_T).to_dict())
    q = a.q[:10]
    expected = MOVED_R @ quaternion_matrices(model.predict_orientation(q))
    np.testing.assert_allclose(
        quaternion_matrices(moved.predict_orientation(q)), expected, atol=1e-12
    )


def test_a_tampered_residual_rotation_names_the_file(fitted, tmp_path):
    spec = apply(fitted["hybrid"], MOVED_R, MOVED_T).to_dict()
    spec["residual_rotation"][0][0] += 0.01
    path = tmp_path / "registered.json"
    path.write_text(json.dumps(spec))
    with pytest.raises(DatasetError, match=r"registered\.json: .*residual_rotation: not a proper"):
        models.load(path)


@pytest.mark.parametrize("method", ["geometric", "hybrid"])
def test_six_planned_reference_poses_register_within_1_2_times_the_old_error(
    sessions, fitted, method
):
    """The issue's Done-when with the poses ``calib plan --register 6`` suggests: in the middle
    of the measured ranges, spread apart. Measured (mean of POOLS plans and measurements):
    1.04 (geometric) and 1.19 (hybrid; one plan 1.44); over 7 draws of the sessions,
    1.02-1.09 and 1.12-1.21 (docs/models.md)."""
    model, true_model = fitted[method], sessions["true_model"]
    before = _error(model, sessions["A_test"])
    ratios = []
    for seed in range(POOLS):
        q = reference_poses(model, 6, seed)
        rng = np.random.default_rng(100 + seed)
        xyz = true_model.predict(q) + NOISE * rng.standard_normal((6, 3))
        registered, _ = register(model, StaticSamples(q, xyz @ MOVED_R.T + MOVED_T, np.arange(6)))
        ratios.append(_error(registered, sessions["B_test"]) / before)
    assert np.mean(ratios) <= 1.2


def test_planned_reference_poses_lie_in_the_middle_of_the_ranges_and_spread(fitted):
    model = fitted["geometric"]
    q = reference_poses(model, 8, seed=3)
    measured = model.domain
    centre, half = (measured.low + measured.high) / 2, measured.span / 2
    assert np.all(np.abs(q - centre) <= INTERIOR * half + 1e-12)
    points = model.predict(q)
    gaps = np.linalg.norm(points[:, None] - points[None], axis=2)[np.triu_indices(8, 1)]
    # farther apart than 8 of the same candidates drawn at random (the first 8)
    rng = np.random.default_rng(3)
    random_q = centre + INTERIOR * half * rng.uniform(-1.0, 1.0, (8, 6))
    random_points = model.predict(random_q)
    random_gaps = np.linalg.norm(random_points[:, None] - random_points[None], axis=2)
    assert gaps.min() > 2 * random_gaps[np.triu_indices(8, 1)].min()


def test_farthest_points_takes_the_extremes_first():
    points = np.array([[0.0, 0, 0], [1, 0, 0], [0.1, 0, 0], [-3, 0, 0], [0, 2, 0]])
    np.testing.assert_array_equal(farthest_points(points, 3), [3, 1, 4])


def test_calib_plan_register_writes_the_poses_and_refuses_what_it_cannot(fitted, tmp_path, capsys):
    model_file = models.save(fitted["geometric"], tmp_path / "model.json")
    out = tmp_path / "reference"
    args = ["plan", "--register", "6", "--model", str(model_file), "--out", str(out)]
    assert main(args) == 0
    assert "6 reference poses for calib register" in capsys.readouterr().out
    q = np.loadtxt(out / "program.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(q, reference_poses(fitted["geometric"], 6, 0), atol=1e-9)
    assert (out / "program.script").read_text().count("movej(") == 6
    assert json.loads((out / "plan.json").read_text())["poses"] == 6
    spec = json.loads(model_file.read_text())
    del spec["domain"]
    old = tmp_path / "old.json"
    old.write_text(json.dumps(spec))
    with pytest.raises(SystemExit, match="2"):  # argparse's own one-line error
        main(["plan", "--register", "3", "--model", str(model_file), "--out", str(out)])
    assert "expected a whole number from 4 to 1000, got 3" in capsys.readouterr().err
    for argv, message in (
        (["--register", "6"], "--register: name the model to re-register with --model"),
        (["--model", str(model_file)], "--model: only with --register N"),
        (["--register", "6", "--model", str(old)], "stores no measured joint ranges"),
    ):
        assert main(["plan", *argv, "--out", str(tmp_path / "x")]) == 2
        assert message in capsys.readouterr().err
