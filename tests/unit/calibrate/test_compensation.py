"""Compensation reduces the positioning error that a simulated true robot actually reaches."""

import numpy as np
import pytest
from beyond_data import general_joints, measure, true_robot
from chain_data import ARM7, dh_poses

from calib_lib.calibrate import compensation, model_pose, models, planning
from calib_lib.calibrate.models.nominal import NominalModel
from calib_lib.errors import UsageError
from calib_lib.evaluate import compensation as simulated_compensation
from calib_lib.robot import ik, kinematics
from calib_lib.robot.geometry import matrix_rotation_vector, rotation_vector_matrix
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
    assert np.abs(study["compensation"].residual_m).max() < 1e-9
    reached = true_model.predict(study["compensation"].q)
    np.testing.assert_allclose(reached, study["reached_compensated"])
    # the tool stays pointing down as the calibrated model sees it
    assert np.abs(study["compensation"].orientation_residual_rad).max() < 1e-9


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
    rotation, translation = model.base_transform()
    result = compensation.compensate_targets(model, (targets - translation) @ rotation)
    np.testing.assert_allclose(model.predict(result.q), targets, atol=1e-9)


# --- compensate_targets: tool poses (position and commanded orientation) ---------------


@pytest.fixture(scope="module")
def held_out(calibrated):
    """A geometric model fitted to 200 noisy poses; its held-out errors (um) against 300
    measurements (noise 10 um per axis) and against the true positions, at poses of the
    targets' distribution; 400 general target poses (base frame of the model)."""
    robot, true_model, samples, _ = calibrated
    model = models.fit("geometric", samples, robot)
    q_test = planning.candidate_poses(robot, 300, seed=40, orientation="general")
    measured = measure(true_model, q_test, seed=43)
    held_out_um = {
        "measured": np.linalg.norm(model.predict(q_test) - measured.xyz, axis=1) * 1e6,
        "true": np.linalg.norm(model.predict(q_test) - true_model.predict(q_test), axis=1) * 1e6,
    }
    q_targets = planning.candidate_poses(robot, 400, seed=41, orientation="general")
    poses = kinematics.pose(robot, q_targets)
    vectors = np.array([matrix_rotation_vector(r) for r in poses[:, :3, :3]])
    return model, held_out_um, poses[:, :3, 3], vectors


def tracker_orientation(true_model, q):
    return true_model.rotation @ model_pose.chain_rotations(q, true_model.params)


def test_compensated_poses_land_within_the_held_out_error(calibrated, held_out):
    _, true_model, _, _ = calibrated
    model, held_out_um, targets, vectors = held_out
    result = compensation.compensate_targets(model, targets, vectors)
    ok = result.status == "ok"
    assert ok.sum() >= 390  # a few general poses lie near a singularity
    rotation, translation = model.base_transform()
    tracker = targets @ rotation.T + translation
    compensated_um = np.linalg.norm(true_model.predict(result.q[ok]) - tracker[ok], axis=1) * 1e6
    nominal_um = (
        np.linalg.norm(true_model.predict(result.q_nominal[ok]) - tracker[ok], axis=1) * 1e6
    )
    assert nominal_um.mean() > 1000  # scale-3 errors of the simulator: ~2 mm
    # within the held-out error that a user measures (model and tracker noise) ...
    measured = held_out_um["measured"]
    assert compensated_um.mean() < measured.mean()
    assert np.percentile(compensated_um, 95) < np.percentile(measured, 95)
    # ... and as large as the model's own error at such poses: what is left is the model's
    true = held_out_um["true"]
    assert compensated_um.mean() < 1.15 * true.mean()
    assert np.percentile(compensated_um, 95) < 1.15 * np.percentile(true, 95)
    # by the model: position and orientation as commanded, to the stated tolerances
    assert result.residual_m[ok].max() < model_pose.POSITION_TOL
    assert result.orientation_residual_rad[ok].max() < model_pose.ORIENTATION_TOL
    # the true tool orientation is nearer the commanded one than without compensation
    commanded = rotation @ np.array([rotation_vector_matrix(w) for w in vectors[ok]])
    for q, bound in ((result.q_nominal[ok], None), (result.q[ok], "compensated")):
        turn = tracker_orientation(true_model, q) @ np.swapaxes(commanded, 1, 2)
        angle = np.arccos(np.clip((np.trace(turn, axis1=1, axis2=2) - 1) / 2, -1, 1))
        if bound is None:
            before = angle.mean()
        else:
            assert angle.mean() < 0.8 * before


def test_commanded_pose_is_the_nominal_fk_that_the_model_says_reaches_the_target(held_out):
    model, _, targets, vectors = held_out
    result = compensation.compensate_targets(model, targets[:50], vectors[:50])
    ok = result.status == "ok"
    # a controller with the nominal kinematics runs IK of the commanded pose on the same
    # branch: the compensated joints, which the model puts at the target
    poses = np.zeros((ok.sum(), 4, 4))
    poses[:, 3, 3] = 1
    poses[:, :3, 3] = result.positions[ok]
    poses[:, :3, :3] = [rotation_vector_matrix(w) for w in result.rotation_vectors[ok]]
    q_controller = ik.ik(model.robot, poses, result.q[ok])
    np.testing.assert_allclose(q_controller, result.q[ok], atol=1e-9)
    rotation, translation = model.base_transform()
    np.testing.assert_allclose(
        model.predict(q_controller), targets[:50][ok] @ rotation.T + translation, atol=1e-9
    )
    # the commanded rotation vector keeps the spelling of the target's (no 2 pi flips)
    assert np.abs(result.rotation_vectors[ok] - vectors[:50][ok]).max() < 0.02


def test_chain_rotations_agree_with_positions_of_a_moved_tool_point(held_out):
    """Independent reference: the flange axes are differences of tool positions (fk_params)."""
    model, *_ = held_out
    q = general_joints(np.random.default_rng(42), 20)
    chain = model.chain.copy()
    rotations = model_pose.chain_rotations(q, chain)
    chain[-3:] = 0.0
    origin = kinematics.fk_params(q, chain)
    for axis in range(3):
        chain[-3:] = np.eye(3)[axis]
        np.testing.assert_allclose(
            kinematics.fk_params(q, chain) - origin, rotations[:, :, axis], atol=1e-12
        )


def test_nominal_model_commands_the_targets_themselves(calibrated, held_out):
    robot, _, samples, _ = calibrated
    _, _, targets, vectors = held_out
    nominal = models.fit("nominal", samples, robot)
    result = compensation.compensate_targets(nominal, targets[:40], vectors[:40])
    ok = result.status == "ok"
    np.testing.assert_allclose(result.positions[ok], targets[:40][ok], atol=1e-9)
    np.testing.assert_allclose(result.rotation_vectors[ok], vectors[:40][ok], atol=1e-8)


def test_unreachable_targets_are_flagged_never_moved(held_out):
    model, _, targets, vectors = held_out
    far = np.array([[3.0, 0.0, 0.2], [0.0, 0.0, 1.05], [0.2, 0.0, -1.1]])  # beyond the reach
    result = compensation.compensate_targets(
        model, np.vstack([targets[:3], far]), np.vstack([vectors[:3], vectors[:3]])
    )
    assert list(result.status[3:]) == ["unreachable"] * 3
    assert np.isnan(result.q[3:]).all() and np.isnan(result.positions[3:]).all()
    assert np.isnan(result.rotation_vectors[3:]).all()
    assert list(result.status[:3]) == ["ok"] * 3


def test_the_reach_limit_of_the_calibrated_robot_is_unreachable(held_out):
    """Along a straight arm: 0.1 mm inside the nominal reach the nominal IK exists but
    the calibrated robot's reach is shorter: flagged, never moved; 2 mm inside, near
    a singularity; 2 mm beyond, no nominal IK."""
    model, *_ = held_out
    q = np.array([[0.3, -0.5, 0.0, -1.0, 1.2, 0.4]])  # elbow straight: at the reach limit
    pose = kinematics.pose(model.robot, q)[0]
    direction = pose[:3, 3] - kinematics.pose(model.robot, q * [1, 1, 0, 0, 0, 0])[0, :3, 3]
    outward = np.array([-1e-4, -2e-3, 2e-3])[:, None] * direction / np.linalg.norm(direction)
    w = matrix_rotation_vector(pose[:3, :3])
    result = compensation.compensate_targets(model, pose[:3, 3] + outward, [w, w, w])
    assert list(result.status) == ["unreachable", "near a singularity", "unreachable"]
    assert np.isfinite(result.q_nominal[0]).all() and np.isnan(result.q_nominal[2]).all()
    assert result.residual_m[0] > 1e-5  # what the model says is left at the last iterate
    assert np.isnan(result.q[[0, 2]]).all() and np.isnan(result.positions[[0, 2]]).all()


def test_singular_and_joint_limit_statuses(held_out):
    model, *_ = held_out
    q = np.array(
        [
            [-1.5, -1.5, -1.5, -1.5, 1.5, 0.1],  # regular
            [-1.5, -1.5, -1.5, -1.5, 1e-3, 0.1],  # wrist singularity, sin q5 ~ 0
            [-1.5, -1.5, 1e-3, -1.5, 1.5, 0.1],  # elbow singularity
        ]
    )
    pose = kinematics.pose(model.robot, q)
    vectors = np.array([matrix_rotation_vector(r) for r in pose[:, :3, :3]])
    seed = q.copy()
    result = compensation.compensate_targets(model, pose[:, :3, 3], vectors, seed)
    assert result.status[0] == "ok"
    assert result.sigma_min[0] > 10 * compensation.SINGULAR
    assert set(result.status[1:]) <= {"near a singularity", "unreachable"}
    # a seed at the end of joint 6's range: the nearest turn lies beyond +2 pi
    seed = q[:1].copy()
    seed[0, 5] = 2 * np.pi - 0.05
    limited = compensation.compensate_targets(model, pose[0, :3, 3], vectors[0], seed)
    assert limited.status[0] == "joint limit"
    assert limited.q[0, 5] > 2 * np.pi


def test_the_branch_nearest_the_seed_is_kept(held_out):
    model, _, targets, vectors = held_out
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = rotation_vector_matrix(vectors[0]), targets[0]
    branches, valid = ik.ik_all(model.robot, pose)
    for k in np.flatnonzero(valid):
        result = compensation.compensate_targets(model, targets[0], vectors[0], branches[k])
        if result.status[0] != "ok":
            continue
        assert np.abs(result.q_nominal[0] - branches[k]).max() < 1e-9
        assert np.abs(result.q[0] - branches[k]).max() < 0.05  # a small correction


def test_vectorised_equals_one_target_at_a_time_and_the_tracker_frame(held_out):
    model, _, targets, vectors = held_out
    together = compensation.compensate_targets(model, targets[:20], vectors[:20])
    for k in range(20):
        alone = compensation.compensate_targets(model, targets[k], vectors[k])
        np.testing.assert_allclose(alone.q[0], together.q[k], atol=1e-10)
        assert alone.status[0] == together.status[k]
    rotation, translation = model.base_transform()
    tracker_vectors = [
        matrix_rotation_vector(rotation @ rotation_vector_matrix(w)) for w in vectors
    ]
    base, base_vectors = compensation.to_base_frame(
        model, targets @ rotation.T + translation, tracker_vectors
    )
    np.testing.assert_allclose(base, targets, atol=1e-12)
    mapped = compensation.compensate_targets(model, base[:20], base_vectors[:20])
    np.testing.assert_allclose(mapped.q, together.q, atol=1e-9)


def test_models_without_a_base_frame_are_refused(calibrated):
    robot, _, samples, _ = calibrated
    mlssvr = models.fit("mlssvr", samples, robot, search="given", gamma=1.0, lam=1.0)
    with pytest.raises(UsageError, match="no base frame"):
        compensation.compensate_targets(mlssvr, [[0.1, -0.5, 0.2]])


def test_rotation_vectors_near_pi_keep_the_targets_spelling(held_out):
    """(-pi, 0, 0) and (pi, 0, 0) are one rotation; the command's spelling stays the target's,
    though its angle (a few mrad from the target's) may cross pi."""
    model, *_ = held_out
    target = [0.1, -0.5, 0.2]
    for angle in (np.pi, -np.pi, 3.1415, -3.1415):
        w = [angle, 0.0, 0.0]
        result = compensation.compensate_targets(model, target, w)
        assert result.status[0] == "ok"
        assert np.abs(result.rotation_vectors[0] - w).max() < 0.01
        np.testing.assert_allclose(
            rotation_vector_matrix(result.rotation_vectors[0]),
            kinematics.pose(model.robot, result.q)[0, :3, :3],
            atol=1e-12,
        )


def test_targets_beyond_the_nominal_reach_that_the_model_reaches_are_compensated(
    calibrated, held_out
):
    """Issue 27: 200 poses the true robot took (its own joints as seeds), 40 with the elbow
    within 1.5-3 degrees of straight. The targets are its measured positions with the
    orientation the model gives those joints (the model keeps its own orientation). Some
    lie beyond the nominal arm's reach, where the analytic IK has no solution on the seed's
    branch: the model's numeric IK from the seed reaches every one, near its own joints."""
    _, true_model, _, _ = calibrated
    model = held_out[0]
    rng = np.random.default_rng(50)
    q = general_joints(rng, 200)
    q[:40, 2] = rng.choice([-1, 1], 40) * np.radians(rng.uniform(1.5, 3.0, 40))
    measured = true_model.predict(q)
    rotation, _ = model.base_transform()
    vectors = [matrix_rotation_vector(r) for r in rotation @ model_pose.model_rotations(model, q)]
    targets, base_vectors = compensation.to_base_frame(model, measured, vectors)
    result = compensation.compensate_targets(model, targets, base_vectors, q)
    poses = np.tile(np.eye(4), (len(q), 1, 1))
    poses[:, :3, :3] = [rotation_vector_matrix(w) for w in base_vectors]
    poses[:, :3, 3] = targets
    no_ik = ~ik.ik_all(model.robot, poses)[1].any(axis=1)
    assert no_ik[:40].sum() >= 5  # no nominal IK at all: refused as unreachable before
    assert np.isnan(result.q_nominal[no_ik]).all()
    assert "unreachable" not in set(result.status)
    assert set(result.status[:40]) <= {"ok", "near a singularity"}
    np.testing.assert_allclose(model.predict(result.q), measured, rtol=0, atol=1e-9)
    assert result.orientation_residual_rad.max() < model_pose.ORIENTATION_TOL
    assert np.abs(ik.nearest_turn(result.q, q) - q).max() < 0.01  # on the seed's own branch
    # the true robot goes where it went, within the model's error (~5 um, 3D)
    assert np.linalg.norm(true_model.predict(result.q) - measured, axis=1).max() < 50e-6


def test_a_chain_that_is_not_ur_type_is_compensated_by_the_numeric_ik():
    """A 7-joint arm (standard DH, a redundant chain): its nominal model commands the targets
    themselves, at joints near the seeds that an independent DH product puts there."""
    robot = ARM7
    rng = np.random.default_rng(3)
    q = rng.uniform(-2.5, 2.5, (60, 7))
    poses = kinematics.pose(robot, q)
    vectors = np.array([matrix_rotation_vector(r) for r in poses[:, :3, :3]])
    seed = q + 0.05 * rng.standard_normal(q.shape)
    model = NominalModel(robot, np.eye(3), np.zeros(3))
    result = compensation.compensate_targets(model, poses[:, :3, 3], vectors, seed)
    assert result.q.shape == (60, 7) and "unreachable" not in set(result.status)
    np.testing.assert_allclose(dh_poses(result.q)[:, :3, 3], poses[:, :3, 3], atol=1e-9)
    np.testing.assert_allclose(result.positions, poses[:, :3, 3], atol=1e-9)
    assert np.abs(result.q - seed).max() < 0.5
    with pytest.raises(ValueError, match=r"q_seed: expected shape \(7,\)"):
        compensation.compensate_targets(model, poses[0, :3, 3], vectors[0], np.zeros(6))


def test_a_target_at_a_singularity_is_singular_not_unreachable(held_out):
    """Issue 30: the UR home pose (wrist singular, elbow straight) from the default seed
    was 'unreachable'; it is 'singular', with the smallest singular value of the nominal
    IK it started from and the joints of its null direction. A wrist singularity that is
    reached names q4 and q6."""
    model, *_ = held_out
    home = np.array([[-np.pi, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0]])
    q = np.vstack([home, [-1.5, -1.5, -1.5, -1.5, 1e-3, 0.1]])
    pose = kinematics.pose(model.robot, q)
    vectors = np.array([matrix_rotation_vector(r) for r in pose[:, :3, :3]])
    result = compensation.compensate_targets(model, pose[:, :3, 3], vectors)
    assert list(result.status) == ["singular", "near a singularity"]
    assert np.isnan(result.q[0]).all() and np.isnan(result.positions[0]).all()
    default_seed = compensation.chain_ik.as_seeds(model.robot, None, 1)
    start = compensation.chain_ik.nominal_ik(model.robot, pose[:1], default_seed)[2]
    frame = compensation.base_frame(model)
    sigma = np.linalg.svd(model_pose.pose_jacobian(model, frame, start), compute_uv=False)
    assert result.sigma_min[0] == pytest.approx(sigma[0, -1], rel=1e-6)
    assert result.sigma_min[0] < compensation.SINGULAR
    assert result.singular_joints[1] == "q4 q6"  # q4 and q6 on one axis: the wrist
    assert "q4" in result.singular_joints[0]
    assert "smallest singular value" in compensation.explained(result, 0)
