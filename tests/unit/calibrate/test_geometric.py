"""The geometric and hybrid models against the simulator's truth and the real UR5 data."""

import json

import numpy as np
import pytest
from beyond_data import general_joints, measure, random_rotation, true_robot

from calib_lib import config, io
from calib_lib.calibrate import models, planning
from calib_lib.calibrate.models.geometric import GeometricModel
from calib_lib.evaluate import metrics, noise_floor, validation
from calib_lib.io import StaticSamples
from calib_lib.robot import kinematics
from calib_lib.robot.geometry import matrix_rotation_vector
from calib_lib.robot.regions import region_for
from calib_lib.simulate import simulate
from calib_lib.workbook.cli import main


@pytest.fixture(scope="module", params=["paper", "factory"])
def recording(request):
    """(recording, its static samples by the pipeline's synchronisation, true model)."""
    from calib_lib.evaluate.pose_count import recording_samples

    rec = simulate(request.param, seed=0)
    return rec, recording_samples(rec), noise_floor.from_recording(rec)


def test_heldout_error_within_noise_floor(recording):
    """Leave-one-waypoint-out MAE <= 1.25 x the true model's MAE on the same measurements."""
    rec, samples, true_model = recording
    folds = validation.folds_for(samples, "leave-one-group-out")
    predicted = validation.heldout_predictions("geometric", samples, rec.robot, folds)
    model_mae = metrics.error_stats(predicted, samples.xyz)["mae_um"]["mean"]
    floor = metrics.error_stats(true_model.predict(samples.q), samples.xyz)["mae_um"]["mean"]
    nominal = validation.heldout_predictions("nominal", samples, rec.robot, folds)
    assert 20 < floor < 32  # the simulator's noise: tracker, repeatability, encoders
    assert model_mae <= 1.25 * floor
    assert metrics.error_stats(nominal, samples.xyz)["mae_um"]["mean"] > 2.5 * floor


def test_positions_in_the_workspace_agree_with_the_truth(recording):
    """1000 random tool-down poses of the program's workspace: within the noise floor."""
    rec, samples, true_model = recording
    region = region_for(rec.robot)  # where the simulated program drew its waypoints
    q = planning.candidate_poses(rec.robot, 1000, seed=5, orientation="tool-down", region=region)
    model = models.fit("geometric", samples, rec.robot)
    difference = model.predict(q) - true_model.predict(q)
    floor = metrics.error_stats(true_model.predict(samples.q), samples.xyz)
    per_axis = np.abs(difference).mean(axis=0) * 1e6
    assert np.all(per_axis <= [floor["mae_um"][a] for a in "xyz"])
    assert np.linalg.norm(difference, axis=1).mean() * 1e6 <= floor["mean3d_um"]


def test_tool_down_program_fixes_what_it_cannot_see(recording):
    rec, samples, _ = recording
    model = models.fit("geometric", samples, rec.robot)
    fixed = {n for n, f in zip(model.names, model.free, strict=True) if not f}
    # fixed tool orientation: the reflector offset acts as a base translation
    assert {"t_x", "t_y", "t_z", "theta1", "d1", "theta6", "d2", "d3"} <= fixed
    assert int(model.free.sum()) == 17
    assert np.all(np.isfinite(model.std_errors[model.free]))
    assert np.all(np.isnan(model.std_errors[~model.free]))


def test_identifiable_combinations_match_the_truth():
    """General poses: lengths a2, a3 and the fitted frame agree with the truth within 4 sigma."""
    robot, true_model = true_robot(seed=3)
    samples = measure(true_model, general_joints(np.random.default_rng(4), 300))
    model = GeometricModel.fit(samples, robot)
    table = model.parameters()
    for name, index in (("a2", 7), ("a3", 12)):  # distances between parallel axes: physical
        error = table.loc[name, "value"] - true_model.params[index]
        assert abs(error) < 4 * table.loc[name, "std_error"], name
        assert table.loc[name, "std_error"] < 5e-6
    q = general_joints(np.random.default_rng(9), 1000)
    difference = np.linalg.norm(model.predict(q) - true_model.predict(q), axis=1)
    assert difference.mean() < 10e-6  # below the 10 um noise of a single measurement
    assert model.sigma_m == pytest.approx(10e-6, rel=0.1)
    # the base transform absorbs theta1 (a turn about the base z axis) and d1 (a shift along it)
    rotation, translation = model.base_transform()
    theta1, d1 = true_model.params[0], true_model.params[1] - robot.d[0]
    c, s = np.cos(theta1), np.sin(theta1)
    expected = true_model.rotation @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    assert np.abs(rotation - expected).max() < 2e-5 < np.abs(rotation - true_model.rotation).max()
    shift = true_model.translation + true_model.rotation[:, 2] * d1
    assert np.abs(translation - shift).max() < 20e-6


@pytest.mark.parametrize("name", ["ur3e", "ur10e", "ur5e"])
def test_other_robots_of_the_ur_family(name):
    """Another arm and tool, an arbitrary tracker frame: new poses predicted within the noise."""
    robot, true_model = true_robot(seed=15, tool=(0.01, -0.02, 0.12), name=name, scale=2.0)
    samples = measure(true_model, general_joints(np.random.default_rng(16), 150))
    model = models.fit("geometric", samples, robot)
    assert int(model.free.sum()) == 27
    q = general_joints(np.random.default_rng(17), 500)
    nominal = models.fit("nominal", samples, robot)
    error = np.linalg.norm(model.predict(q) - true_model.predict(q), axis=1).mean()
    assert (
        error
        < 10e-6
        < 0.1 * np.linalg.norm(nominal.predict(q) - true_model.predict(q), axis=1).mean()
    )


def test_standard_errors_match_the_scatter_of_repeated_fits():
    """sigma^2 (J'J)^-1 against 40 fits of the same poses with fresh noise."""
    robot, true_model = true_robot(seed=6)
    q = general_joints(np.random.default_rng(7), 80)
    fits = [GeometricModel.fit(measure(true_model, q, seed=s), robot) for s in range(40)]
    values = np.array([f.values for f in fits])
    # w of each fit is relative to its own start rotation R0: compare the rotations themselves
    reference = fits[0].base_transform()[0]
    values[:, 33:36] = [matrix_rotation_vector(f.base_transform()[0] @ reference.T) for f in fits]
    free = fits[0].free
    reported = np.mean([f.std_errors for f in fits], axis=0)[free]
    scatter = values.std(axis=0, ddof=1)[free]
    ratio = scatter / reported
    assert np.median(ratio) == pytest.approx(1.0, abs=0.2)
    assert np.all((ratio > 0.6) & (ratio < 1.5))


def test_robust_fit_flags_tracker_blunders():
    robot, true_model = true_robot(seed=8)
    samples = measure(true_model, general_joints(np.random.default_rng(2), 200))
    blunders = np.array([5, 50, 99, 150, 180])
    xyz = samples.xyz.copy()
    xyz[blunders] += np.random.default_rng(3).normal(0, 2e-3, (5, 3))
    spoiled = StaticSamples(samples.q, xyz, samples.group)
    robust = GeometricModel.fit(spoiled, robot, robust=True)
    plain = GeometricModel.fit(spoiled, robot)
    huber = GeometricModel.fit(spoiled, robot, robust="huber")
    np.testing.assert_array_equal(robust.outliers, blunders)
    np.testing.assert_array_equal(huber.outliers, blunders)
    q = general_joints(np.random.default_rng(4), 500)
    truth_p = true_model.predict(q)
    robust_err = np.linalg.norm(robust.predict(q) - truth_p, axis=1).mean()
    plain_err = np.linalg.norm(plain.predict(q) - truth_p, axis=1).mean()
    assert robust_err < 10e-6 < plain_err
    assert robust.n_fitted == 195 and robust.robust == "soft_l1"


def test_compliance_option_recovers_the_joint_stiffness():
    """Joints 2 and 3 deflect under gravity (k = 2e5 N m/rad): c2, c3 = 1/k within 3 sigma."""
    robot, true_model = true_robot(seed=10, stiffness=2e5)
    samples = measure(true_model, general_joints(np.random.default_rng(11), 300))
    model = GeometricModel.fit(samples, robot, compliance=True)
    errors = model.std_errors[-2:]
    assert np.all(np.abs(model.compliances - 5e-6) < 3 * errors)
    assert np.all(errors < 0.5e-6)
    rigid = GeometricModel.fit(samples, robot)
    assert rigid.sigma_m > 1.5 * model.sigma_m


def test_model_files_round_trip(tmp_path):
    robot, true_model = true_robot(seed=12)
    samples = measure(true_model, general_joints(np.random.default_rng(13), 120))
    q = general_joints(np.random.default_rng(14), 50)
    for method, options in (("geometric", {"compliance": True}), ("hybrid", {})):
        model = models.fit(method, samples, robot, **options)
        path = models.save(model, tmp_path / f"{method}.json")
        again = models.load(path)
        assert again.method == method
        np.testing.assert_array_equal(again.predict(q), model.predict(q))
    spec = json.loads((tmp_path / "geometric.json").read_text())
    assert spec["version"] == 2 and spec["structure"]["terms"]["compliance"]
    assert spec["fit"]["names"][-2:] == ["c2", "c3"] and len(spec["fit"]["values"]) == 41


@pytest.fixture(scope="module")
def real():
    """The committed real UR5 dataset: (folder, dataset, its static samples)."""
    dataset = io.load_dataset(config.REAL_UR5_DIR)
    return config.REAL_UR5_DIR, dataset, dataset.poses


def test_real_ur5_heldout_error(real):
    """10 random folds (seed 0): geometric near 0.10 mm, the best model at most 0.10 mm.

    No independent reference exists for these numbers: the dataset's authors report
    0.1549 mm for another method (MDH plus a graph network, no registration), so the
    bands come from this code's run and guard against regressions only. The independent
    checks of the real-data pipeline are in tests/e2e/test_pipeline_runs.py (the uncalibrated
    model by a second FK and registration, every statistic by plain numpy)."""
    _, dataset, samples = real
    folds = validation.folds_for(samples, "group-kfold", 10, 0)
    result = {}
    for label, method, options in (
        ("geometric", "geometric", {}),
        ("compliance", "geometric", {"compliance": True}),
        ("hybrid", "hybrid", {"compliance": True}),
    ):
        predicted = validation.heldout_predictions(method, samples, dataset.robot, folds, **options)
        result[label] = metrics.error_stats(predicted, samples.xyz)["mean3d_um"]
    assert 95 < result["geometric"] < 110
    assert result["compliance"] < result["geometric"]
    assert min(result.values()) <= 100
    assert result["hybrid"] < 90


def test_calib_fit_and_predict_on_held_back_joints(real, tmp_path, capsys):
    """calib fit on 900 measured poses (train rows), calib predict on the 100 held back."""
    folder, dataset, samples = real
    split = np.where(np.arange(len(samples)) % 10 == 3, "test", "train")
    static = tmp_path / "split"
    poses = io.write_poses(
        static / "poses.csv", samples.q, samples.xyz, split=split, angle_unit="deg"
    )
    spec = dict(dataset.spec)
    spec["poses"] = {"file": poses.name, "angle_unit": "deg", "length_unit": "mm"}
    io.write_dataset_yaml(static, spec)
    model_file = tmp_path / "geometric.json"
    assert (
        main(["fit", str(static), "--method", "geometric", "--robust", "--out", str(model_file)])
        == 0
    )
    assert (
        main(
            [
                "fit",
                str(static),
                "--method",
                "hybrid",
                "--out",
                str(tmp_path / "h.json"),
                "--exports",
                str(tmp_path / "exports"),
            ]
        )
        == 0
    )
    test = split == "test"
    joints = tmp_path / "joints.csv"
    joints.write_text(planning.joint_csv(samples.q[test]))
    out = tmp_path / "pred.csv"
    assert main(["predict", str(model_file), "--joints", str(joints), "--out", str(out)]) == 0
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    predicted = table[:, :3] / 1e3
    error = np.linalg.norm(predicted - samples.xyz[test], axis=1).mean()
    assert error < 0.12e-3
    # every held-back row is inside the 900 poses' ranges but those beyond them
    measured = models.load(model_file).domain
    np.testing.assert_array_equal(table[:, 3], ~measured.outside(samples.q[test]))
    text = capsys.readouterr().out
    assert "parameters identified; fixed: theta1, d1" in text and "outliers flagged" in text
    assert (tmp_path / "exports" / "calibration.conf").is_file()


def test_outlier_cut_at_its_edge():
    """Blunders of 0.8 and 1.1 times the cut (outlier_k = 5 robust sigma, 3D): only the
    outer ones are flagged. The noise is +-10 um per axis, so the robust sigma is known:
    1.4826 x 10 um before the fit (a little less after it absorbs some of the noise)."""
    robot, true_model = true_robot(seed=8)
    q = general_joints(np.random.default_rng(2), 200)
    rng = np.random.default_rng(3)
    xyz = true_model.predict(q) + 10e-6 * rng.choice([-1.0, 1.0], (200, 3))
    cut = 5 * 1.4826 * 10e-6
    inside, outside = np.array([10, 60, 110]), np.array([30, 90, 170])
    for rows, factor in ((inside, 0.8), (outside, 1.1)):
        direction = rng.standard_normal((len(rows), 3))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        xyz[rows] = true_model.predict(q[rows]) + factor * cut * direction
    model = GeometricModel.fit(StaticSamples(q, xyz, np.arange(200)), robot, robust=True)
    np.testing.assert_array_equal(model.outliers, outside)
    assert model.n_fitted == 197
    tighter = GeometricModel.fit(
        StaticSamples(q, xyz, np.arange(200)), robot, robust=True, outlier_k=3.5
    )
    np.testing.assert_array_equal(tighter.outliers, np.sort(np.concatenate([inside, outside])))


def test_robust_fit_needs_a_third_of_the_free_parameters_plus_three_samples():
    """The robust fit refuses when fewer than P // 3 + 3 samples survive the outlier cut
    (P free parameters): 30 poses identify all 25, which need 11. A tight cut (outlier_k
    1.3 robust sigma) keeps 11 of them, a tighter one (1.25) 9."""
    robot, true_model = true_robot(seed=8)
    q = general_joints(np.random.default_rng(4), 30)
    xyz = true_model.predict(q) + 10e-6 * np.random.default_rng(5).standard_normal((30, 3))
    samples = StaticSamples(q, xyz, np.arange(30))
    model = GeometricModel.fit(samples, robot, robust=True, outlier_k=1.3)
    assert model.free.sum() == 25 and model.n_fitted == 11
    with pytest.raises(io.DatasetError, match=r"outliers \(9; 25 free parameters need 11\)"):
        GeometricModel.fit(samples, robot, robust=True, outlier_k=1.25)


def test_robust_model_file_keeps_its_outliers_and_fixed_parameters(tmp_path):
    """Blunders in the first and the last sample are flagged, saved and read back
    (outliers index the n_fitted + len(outliers) fitting samples); fixed parameters read
    back with NaN standard errors, free ones with theirs; a position-only model has no
    orientation."""
    robot, true_model = true_robot(seed=8)
    q = general_joints(np.random.default_rng(2), 60)
    xyz = true_model.predict(q) + 10e-6 * np.random.default_rng(3).standard_normal((60, 3))
    xyz[[0, 59]] += [0.01, 0.0, 0.0]  # the first and the last index
    model = GeometricModel.fit(StaticSamples(q, xyz, np.arange(60)), robot, robust=True)
    assert model.outliers.tolist() == [0, 59] and model.n_fitted == 58
    again = models.load(models.save(model, tmp_path / "robust.json"))
    assert again.outliers.tolist() == [0, 59] and again.robust == "soft_l1"
    assert again.reasons == model.reasons and len(model.reasons) == np.count_nonzero(~model.free)
    np.testing.assert_array_equal(np.isnan(again.std_errors), ~model.free)
    np.testing.assert_array_equal(again.std_errors[model.free], model.std_errors[model.free])
    assert np.isnan(again.sigma_rad)
    without = "the model was fitted without orientation$"
    with pytest.raises(ValueError, match=f"^predict_orientation: {without}"):
        again.predict_orientation(q[:2])
    with pytest.raises(ValueError, match=f"^probe_rotation: {without}"):
        again.probe_rotation()


def test_parameter_table_layout_and_the_robust_option_names_its_losses():
    """The table of ``parameters()`` (its docstring's columns, a "parameter" index), the
    reasons of fixed parameters in "note", and the robust option's error."""
    robot, true_model = true_robot(seed=12)
    samples = measure(true_model, general_joints(np.random.default_rng(13), 60))
    model = GeometricModel.fit(samples, robot)
    table = model.parameters()
    assert table.index.name == "parameter" and list(table.index) == list(model.names)
    assert list(table.columns) == [
        "value", "nominal", "delta", "std_error", "unit", "identified", "note", "flag",
    ]  # fmt: skip
    fixed = table.loc[~table["identified"]]
    assert len(fixed) and all(fixed["note"] == [model.reasons[n] for n in fixed.index])
    assert all(table.loc[table["identified"], "note"] == "")
    bending = GeometricModel.fit(samples, robot, compliance=True).parameters()
    chain = kinematics.param_vector(robot)  # 33 nominal values; compliance has none
    np.testing.assert_array_equal(bending["nominal"].to_numpy()[:33], chain)
    assert len(bending) > 33 and bending["nominal"].iloc[33:].isna().all()
    with pytest.raises(ValueError, match=r"^robust: expected True, False or one of soft_l1, huber"):
        GeometricModel.fit(samples, robot, robust="cauchy")


def test_a_noise_free_fit_floors_the_robust_sigma_at_a_tenth_of_a_micrometre():
    """Positions of the nominal robot itself (the model fits them to 1e-16 m): the robust
    sigma is floored at 0.1 um, so the cut (5 sigma) is 0.5 um: blunders of 0.7 um are
    flagged, of 0.3 um kept."""
    robot, _ = true_robot(seed=8)
    q = general_joints(np.random.default_rng(2), 100)
    xyz = kinematics.fk(robot, q) + [1.0, 2.0, 0.5]
    direction = np.random.default_rng(9).standard_normal((4, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    xyz[[10, 20]] += 0.3e-6 * direction[:2]
    xyz[[30, 40]] += 0.7e-6 * direction[2:]
    model = GeometricModel.fit(StaticSamples(q, xyz, np.arange(100)), robot, robust=True)
    assert model.outliers.tolist() == [30, 40]


def test_a_geometric_calibration_needs_three_samples():
    """Two samples are an error that says how many are needed; three fit (9 parameters)."""
    robot, true_model = true_robot(seed=8)
    q = general_joints(np.random.default_rng(2), 3)
    samples = StaticSamples(q, true_model.predict(q), np.arange(3))
    assert GeometricModel.fit(samples, robot).free.sum() == 9
    message = r"a geometric calibration needs at least 3 static samples, got 2$"
    with pytest.raises(io.DatasetError, match=message):
        GeometricModel.fit(samples.subset(np.arange(2)), robot)


def test_the_nominal_model_registers_the_nominal_robot_exactly():
    """Positions of the nominal robot in a known tracker frame (p = R fk(q) + t): the
    nominal model finds R and t and predicts them to 1e-12 m from 3 samples, and so does
    the model read back from its file; 2 are an error that says how many are needed."""
    robot, _ = true_robot(seed=8)
    rng = np.random.default_rng(21)
    rotation, translation = random_rotation(rng), np.array([1.5, -2.0, 0.7])
    q = general_joints(rng, 3)
    xyz = kinematics.fk(robot, q) @ rotation.T + translation
    model = models.fit("nominal", StaticSamples(q, xyz, np.arange(3)), robot)
    np.testing.assert_allclose(model.rotation, rotation, atol=1e-12)
    np.testing.assert_allclose(model.translation, translation, atol=1e-12)
    other = general_joints(rng, 5)
    expected = kinematics.fk(robot, other) @ rotation.T + translation
    np.testing.assert_allclose(model.predict(other), expected, atol=1e-12)
    again = models.from_dict(json.loads(json.dumps(model.to_dict())))  # its file, read back
    np.testing.assert_array_equal(again.predict(other), model.predict(other))
    with pytest.raises(io.DatasetError, match=r"a rigid registration needs at least 3 static"):
        models.fit("nominal", StaticSamples(q[:2], xyz[:2], np.arange(2)), robot)
