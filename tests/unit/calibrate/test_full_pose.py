"""Full-pose calibration with a 6-DoF probe: orientation model, fit, identifiability, simulator."""

from dataclasses import replace

import numpy as np
import pytest
import yaml
from beyond_data import general_joints, true_robot

from calib_lib import io
from calib_lib.calibrate import exports, models, orientation, planning
from calib_lib.calibrate.measurement import MeasurementModel
from calib_lib.calibrate.models.geometric import GeometricModel
from calib_lib.calibrate.residuals import Residuals
from calib_lib.calibrate.terms import Terms
from calib_lib.errors import DatasetError
from calib_lib.evaluate import full_pose, metrics, noise_floor, validation
from calib_lib.evaluate.pose_count import recording_samples
from calib_lib.io import StaticSamples
from calib_lib.io.records import Channels
from calib_lib.robot import kinematics
from calib_lib.robot.geometry import (
    matrix_quaternions,
    matrix_rotation_vector,
    quaternion_matrices,
    rotation_vector_matrix,
)
from calib_lib.simulate import simulate, write_recording

SIGMA_POS = 15e-6
SIGMA_ROT = np.radians(0.01)


def _rot(axis, angle):
    c, s = np.cos(angle), np.sin(angle)
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    out = np.eye(4)
    out[i, i], out[i, j], out[j, i], out[j, j] = c, -s, s, c
    return out


def _chain_frames(q, params):
    """Independent reference: per-sample product of 4x4 Rz Tz Tx Rx Ry link matrices."""
    out = np.empty((len(q), 4, 4))
    for k, joints in enumerate(q):
        frame = np.eye(4)
        for i, angle in enumerate(joints):
            theta, d, a, alpha, beta = params[5 * i : 5 * i + 5]
            shift = np.eye(4)
            shift[:3, 3] = (a, 0.0, d)  # Tz(d) Tx(a) after Rz: both along the turned axes
            frame = frame @ _rot("z", angle + theta) @ shift @ _rot("x", alpha) @ _rot("y", beta)
        out[k] = frame
    return out


def _full_pose_samples(true_model, q, probe, seed=1):
    """Static samples of a true robot with a 6-DoF probe: positions and orientations with noise."""
    rng = np.random.default_rng(seed)
    rotations = (
        true_model.rotation @ kinematics.flange_rotation_params(q, true_model.params) @ probe
    )
    noise = np.stack([rotation_vector_matrix(v) for v in SIGMA_ROT * rng.normal(size=(len(q), 3))])
    xyz = true_model.predict(q) + SIGMA_POS * rng.standard_normal((len(q), 3))
    channels = Channels(orientation=matrix_quaternions(rotations @ noise))
    return StaticSamples(q, xyz, np.arange(len(q)), channels=channels)


@pytest.fixture(scope="module")
def general():
    """(robot, true model without a joint-6 offset error, true probe rotation, samples)."""
    robot, true_model = true_robot(seed=3)
    params = true_model.params.copy()
    params[25] = kinematics.param_vector(robot)[25]  # theta6 would turn the probe (see test)
    true_model = replace(true_model, params=params)
    probe = rotation_vector_matrix([0.4, -0.2, 1.0])
    q = general_joints(np.random.default_rng(4), 250)
    return robot, true_model, probe, _full_pose_samples(true_model, q, probe, seed=2)


def test_flange_rotation_matches_a_chain_of_4x4_matrices(rng):
    robot, _ = true_robot(seed=0)
    params = kinematics.param_vector(robot) + 0.01 * rng.normal(size=33)
    q = rng.uniform(-3, 3, (20, 6))
    frames = _chain_frames(q, params)
    np.testing.assert_allclose(
        kinematics.flange_rotation_params(q, params), frames[:, :3, :3], atol=1e-14
    )
    tool = frames @ np.append(params[-3:], 1.0)
    np.testing.assert_allclose(kinematics.fk_params(q, params), tool[:, :3], atol=1e-14)


def _full_pose_problem(model, samples, **conditions) -> Residuals:
    """The residuals of full-pose samples, stated sigmas 10 um and 0.1 mrad per axis."""
    n = len(samples)
    return Residuals(
        model=model,
        q=samples.q,
        xyz=samples.xyz,
        measured=orientation.measured_rotations(samples),
        sigma_pos=np.full(n, 1e-5),
        sigma_rot=np.full(n, 1e-4),
        **conditions,
    )


def _assert_central_differences(problem: Residuals, x, steps) -> None:
    """The analytic Jacobian at x equals central differences of steps (P,) to 1e-6 relative."""
    analytic = problem.jacobian(x)
    numeric = np.empty_like(analytic)
    for j, h in enumerate(steps):
        step = np.zeros_like(x)
        step[j] = h
        numeric[:, j] = (problem.vector(x + step) - problem.vector(x - step)) / (2 * h)
    scale = np.abs(analytic).max(axis=0)
    assert np.all(np.abs(analytic - numeric).max(axis=0) <= 1e-6 * np.maximum(scale, 1.0))


def test_residual_jacobian_matches_central_differences(rng):
    """Analytic d(position, orientation residual)/dx, compliance included, away from the optimum."""
    robot, true_model = true_robot(seed=1)
    q = general_joints(rng, 12)
    samples = _full_pose_samples(true_model, q, rotation_vector_matrix([0.1, 2.0, -0.5]))
    model = MeasurementModel(
        robot=robot,
        rotation0=rotation_vector_matrix([0.3, -0.2, 0.1]),
        terms=Terms(compliance=True),
        probe_rotation0=np.eye(3),
    )
    x = model.initial(q, samples.xyz) + 0.02 * rng.normal(size=len(model.names))
    x[-5:-3] = [2e-6, -1e-6]  # compliances, rad/(N m)
    problem = _full_pose_problem(model, samples)
    assert np.abs(problem.per_sample(x)[:, 3:]).max() * 1e-4 > 0.01  # large residuals (rad)
    steps = np.full(len(x), 1e-6)
    steps[-5:-3] = 1e-8  # compliances are ~1e-6
    _assert_central_differences(problem, x, steps)


def test_residual_jacobian_with_every_error_term_matches_central_differences(rng):
    """Joint-periodic, thermal and drift terms beside the probe: the stacked Jacobian is exact."""
    robot, true_model = true_robot(seed=2)
    q = general_joints(rng, 10)
    samples = _full_pose_samples(true_model, q, rotation_vector_matrix([0.1, 2.0, -0.5]))
    model = MeasurementModel(
        robot=robot,
        rotation0=rotation_vector_matrix([0.3, -0.2, 0.1]),
        terms=Terms(compliance=True, temperature=True, drift=True, harmonics=((1, 3), (2, 7))),
        reference_temperature=20.0,
        reference_time=100.0,
        probe_rotation0=np.eye(3),
    )
    x = model.initial(q, samples.xyz) + 0.02 * rng.normal(size=len(model.names))
    blocks = model.blocks()
    x[blocks["compliance"]] = [2e-6, -1e-6]
    x[blocks["harmonics"]] = 1e-3 * rng.normal(size=4)
    x[blocks["thermal"]] = 2e-5
    x[blocks["drift"]] = 1e-3 * rng.normal(size=6)
    temperature, time = rng.uniform(18, 26, 10), rng.uniform(0, 7200, 10)
    problem = _full_pose_problem(model, samples, temperature=temperature, time=time)
    _assert_central_differences(problem, x, 1e-6 * np.maximum(np.abs(x), 1e-3))


def test_probe_rotation_recovered_within_two_standard_errors(general):
    """One draw within 2 SE (a fixed seed: each component misses with 5 % for a random one)."""
    robot, _, probe, samples = general
    model = GeometricModel.fit(samples, robot)
    reference = model.measurement.probe_rotation0
    assert reference is not None and model.names[-3:] == ["probe_rx", "probe_ry", "probe_rz"]
    truth = matrix_rotation_vector(probe @ reference.T)  # v of R_probe = exp(v) P0
    error = model.values[-3:] - truth
    assert np.all(np.abs(error) <= 2 * model.std_errors[-3:])
    assert np.all(model.std_errors[-3:] < 2e-5)  # well determined: 250 poses of 0.01 deg noise
    assert model.sigma_rad == pytest.approx(SIGMA_ROT, rel=0.1)
    assert model.sigma_m == pytest.approx(SIGMA_POS, rel=0.1)
    predicted = quaternion_matrices(model.predict_orientation(samples.q))
    measured = orientation.measured_rotations(samples)
    angle = np.linalg.norm(orientation.residuals(predicted, measured), axis=1)
    assert np.sqrt(np.mean(angle**2) / 3) == pytest.approx(SIGMA_ROT, rel=0.1)


def test_probe_standard_errors_match_the_scatter_of_repeated_fits(general):
    """40 noise draws on 60 poses: the errors in units of their SE have a spread of 1."""
    robot, true_model, probe, _ = general
    q = general_joints(np.random.default_rng(5), 60)
    z = []
    for seed in range(40):
        model = GeometricModel.fit(_full_pose_samples(true_model, q, probe, 100 + seed), robot)
        truth = matrix_rotation_vector(probe @ model.measurement.probe_rotation0.T)
        z.append((model.values[-3:] - truth) / model.std_errors[-3:])
    assert 0.8 < np.std(z) < 1.2 and abs(np.mean(z)) < 0.3


def test_rank_rises_with_orientation():
    """30 = 4R + 2P + 6 for general poses (Everett et al. 1987), 22 for a tool-down program."""
    robot, _ = true_robot(seed=0)
    programs = {
        kind: planning.candidate_poses(robot, 40, 0, kind) for kind in ("general", "tool-down")
    }
    table = planning.program_table(robot, programs)
    assert table.loc["general", "rank"] == 25 and table.loc["general", "rank_full_pose"] == 30
    assert table.loc["tool-down", "rank"] == 17 and table.loc["tool-down", "rank_full_pose"] == 22
    assert set(table["parameters_full_pose"]) == {42}


def test_gain_reports_both_ranks_and_smaller_standard_errors(general):
    robot, _, _, samples = general
    gain = full_pose.gain(samples, robot)
    assert (gain.rank_positions, gain.n_positions) == (25, 39)
    assert (gain.rank_full_pose, gain.n_full_pose) == (30, 42)
    table = gain.table
    new = table.index[table["se_positions"].isna() & table["se_full_pose"].notna()]
    assert set(new) == {"a5", "alpha5", "probe_rx", "probe_ry", "probe_rz"}
    # theta5 and d5 now share their variance with a5 and alpha5; the others gain
    others = table.dropna().drop(["theta5", "d5"])
    assert len(others) == 23 and others["improvement"].min() > 1.0


def test_heldout_positions_not_worse_on_a_simulated_paper_recording():
    rec = simulate("paper", seed=0, probe="6dof")
    samples = recording_samples(rec)
    assert samples.channels.orientation.shape == (len(samples), 4)
    folds = validation.folds_for(samples, "group-kfold", k=10, seed=0)
    mean3d = {
        wanted: metrics.error_stats(
            validation.heldout_predictions(
                "geometric", samples, rec.robot, folds, orientation=wanted
            ),
            samples.xyz,
        )["mean3d_um"]
        for wanted in (False, True)
    }
    assert mean3d[True] <= mean3d[False]
    true_model = noise_floor.from_recording(rec)
    floor = metrics.error_stats(true_model.predict(samples.q), samples.xyz)["mean3d_um"]
    assert floor < mean3d[True] < 1.15 * floor  # the held-out level of the noise floor


def test_quaternion_sign_does_not_matter(general):
    robot, _, _, samples = general
    quat = np.array(samples.channels.orientation)
    flipped = quat * np.where(np.arange(len(quat)) % 3 == 0, -1.0, 1.0)[:, None]
    other = replace(samples, channels=Channels(orientation=flipped))
    a, b = GeometricModel.fit(samples, robot), GeometricModel.fit(other, robot)
    np.testing.assert_allclose(a.values, b.values, rtol=0, atol=1e-12)
    probes = a.measurement.probe_rotation0, b.measurement.probe_rotation0
    np.testing.assert_allclose(*probes, atol=1e-14)


def test_orientation_option_and_sigmas(general):
    robot, _, _, samples = general
    positions = GeometricModel.fit(samples, robot, orientation=False)
    assert positions.measurement.probe_rotation0 is None and len(positions.names) == 39
    assert np.isnan(positions.sigma_rad)
    with pytest.raises(ValueError, match="without orientation"):
        positions.predict_orientation(samples.q[:1])
    bare = StaticSamples(samples.q, samples.xyz, samples.group, path=None)
    with pytest.raises(DatasetError, match="carry no probe orientation"):
        GeometricModel.fit(bare, robot, orientation=True)
    # without sigma channels the fit uses the defaults
    stated = replace(
        samples,
        channels=replace(
            samples.channels,
            sigma_pos=np.full(len(samples), orientation.DEFAULT_SIGMA_POS),
            sigma_rot=np.full(len(samples), orientation.DEFAULT_SIGMA_ROT),
        ),
    )
    np.testing.assert_allclose(
        GeometricModel.fit(stated, robot).values, GeometricModel.fit(samples, robot).values
    )
    # a stated sigma_rot ten times too large is found out by the residuals' own scatter
    # (one variance component per kind): the same weights, fit and standard errors
    loose = replace(
        stated, channels=replace(stated.channels, sigma_rot=stated.channels.sigma_rot * 10)
    )
    fitted, reference = GeometricModel.fit(loose, robot), GeometricModel.fit(stated, robot)
    free = reference.free
    assert np.all(
        np.abs(fitted.values - reference.values)[free] < 0.01 * reference.std_errors[free]
    )
    np.testing.assert_allclose(fitted.std_errors, reference.std_errors, rtol=0.02)
    assert fitted.sigma_rad == pytest.approx(SIGMA_ROT, rel=0.1)


def test_save_load_round_trip(general, tmp_path):
    robot, _, _, samples = general
    model = GeometricModel.fit(samples, robot)
    back = models.load(models.save(model, tmp_path / "model.json"))
    np.testing.assert_array_equal(
        back.measurement.probe_rotation0, model.measurement.probe_rotation0
    )
    np.testing.assert_array_equal(back.values, model.values)
    assert back.sigma_rad == model.sigma_rad
    exported = exports.parameters_json(model)
    np.testing.assert_array_equal(exported["flange_from_probe"], model.probe_rotation())
    assert exported["parameters"]["probe_rz"]["unit"] == "rad"
    np.testing.assert_allclose(
        back.predict_orientation(samples.q), model.predict_orientation(samples.q), atol=1e-15
    )
    old = models.load(
        models.save(GeometricModel.fit(samples, robot, orientation=False), tmp_path / "p.json")
    )
    assert old.measurement.probe_rotation0 is None and np.isnan(old.sigma_rad)


def _static_dataset(tmp_path, samples, poses_entry):
    folder = tmp_path / "ds"
    folder.mkdir(parents=True)
    io.write_poses(folder / "poses.csv", samples.q, samples.xyz, channels=samples.channels)
    spec = {"name": "ds", "kind": "static", "robot": "ur5", "source": "simulated"}
    spec["poses"] = {"file": "poses.csv", "angle_unit": "rad", "length_unit": "mm"} | poses_entry
    (folder / "dataset.yaml").write_text(yaml.safe_dump(spec))
    return folder


def test_dataset_yaml_sigmas_fill_absent_columns(general, tmp_path):
    _, _, _, samples = general
    data = io.load_dataset(
        _static_dataset(tmp_path, samples, {"sigma_pos_mm": 0.02, "sigma_rot_deg": 0.005})
    )
    np.testing.assert_allclose(data.poses.channels.sigma_pos, 2e-5)
    np.testing.assert_allclose(data.poses.channels.sigma_rot, np.radians(0.005))
    stated = replace(
        samples, channels=replace(samples.channels, sigma_pos=np.full(len(samples), 3e-5))
    )
    data = io.load_dataset(_static_dataset(tmp_path / "b", stated, {"sigma_pos_mm": 0.02}))
    np.testing.assert_allclose(data.poses.channels.sigma_pos, 3e-5)  # the file's column wins
    assert data.poses.channels.sigma_rot is None


@pytest.mark.parametrize(
    ("entry", "problem"),
    [
        ({"sigma_pos_mm": 0}, "poses.sigma_pos_mm: 0 is not a 1-sigma uncertainty"),
        ({"sigma_rot_deg": -0.01}, "poses.sigma_rot_deg: -0.01 is not"),
        ({"sigma_pos_mm": "0.015"}, "poses.sigma_pos_mm: '0.015' is not"),
        ({"sigma_rot_deg": 45}, "at most 10"),
        ({"sigma_pos_mm": True}, "poses.sigma_pos_mm: True is not"),
    ],
)
def test_bad_dataset_yaml_sigmas(general, tmp_path, entry, problem):
    _, _, _, samples = general
    folder = _static_dataset(tmp_path, samples.subset(np.arange(5)), entry)
    with pytest.raises(DatasetError) as err:
        io.load_dataset(folder)
    text = str(err.value)
    assert "\n" not in text and "dataset.yaml" in text and problem in text


def test_simulated_probe_orientation_is_the_truth_with_noise(tmp_path):
    rec = simulate("quick", seed=2, probe="6dof")
    plain = simulate("quick", seed=2)
    np.testing.assert_array_equal(rec.tracker_xyz, plain.tracker_xyz)  # other draws unchanged
    assert plain.tracker_orientation is None and plain.probe_rotation is None
    flange = kinematics.flange_rotation_params(rec.tracker_q, rec.true_params)
    truth = rec.tracker_rotation @ flange @ rec.probe_rotation
    turns = orientation.residuals(truth, quaternion_matrices(rec.tracker_orientation))
    assert np.std(turns) == pytest.approx(np.radians(0.01), rel=0.05)
    assert np.abs(np.mean(turns, axis=0)).max() < 4 * np.radians(0.01) / np.sqrt(len(turns))
    mounting = matrix_rotation_vector(rec.probe_rotation)
    assert 1e-5 < np.linalg.norm(mounting) < 5e-3  # a small error of the nominal mounting
    folder = write_recording(rec, tmp_path)
    data = io.load_dataset(folder)
    np.testing.assert_allclose(
        data.tracker.channels.orientation, rec.tracker_orientation, atol=1e-12
    )
    np.testing.assert_allclose(data.tracker.channels.sigma_rot, np.radians(0.01))
    assert data.spec["tracker"]["sigma_pos_mm"] == pytest.approx(0.014, abs=0.003)
