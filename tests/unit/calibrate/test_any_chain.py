"""The geometric calibration of a 7-joint arm: the parameter vector sized to the chain, the
truth recovered to the noise floor, the identifiable rank that of the measurements."""

import json

import numpy as np
import pytest
from conftest import chain_positions

from calib_lib.calibrate import exports, measurement, model_pose
from calib_lib.calibrate.export_notes import export_notes
from calib_lib.calibrate.models.geometric import GeometricModel
from calib_lib.evaluate.noise_floor import TrueModel
from calib_lib.io import StaticSamples
from calib_lib.robot import kinematics
from calib_lib.robot.geometry import matrix_rotation_vector, rotation_vector_matrix
from calib_lib.robot.robots import Robot
from calib_lib.simulate.truth import ERROR_SIGMA

HALF_PI = np.pi / 2
#: a Panda-like 7-joint arm in standard DH (m, rad), tool 0.1 m along the flange z
ARM7 = Robot(
    "arm7",
    d=(0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.107),
    a=(0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088, 0.0),
    alpha=(-HALF_PI, HALF_PI, HALF_PI, -HALF_PI, HALF_PI, HALF_PI, 0.0),
    theta_offset=(0.0,) * 7,
    joint_names=tuple(f"joint{i}" for i in range(1, 8)),
    tool=(0.0, 0.0, 0.1),
)
NOISE_M = 20e-6  # tracker noise per axis


@pytest.fixture(scope="module")
def truth():
    rng = np.random.default_rng(7)
    deltas = np.zeros((7, 5))
    for k, name in enumerate(("theta", "d", "a", "alpha")):
        deltas[:, k] = ERROR_SIGMA[name] * rng.standard_normal(7)
    params = kinematics.param_vector(ARM7) + np.concatenate(
        [deltas.ravel(), ERROR_SIGMA["tool"] * rng.standard_normal(3)]
    )
    angle = 0.4
    rotation = np.array(
        [[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]]
    )
    return TrueModel(ARM7, params, rotation, np.array([1.5, -0.8, 0.3]))


def measured(true_model, n: int, seed: int) -> tuple[StaticSamples, np.ndarray]:
    rng = np.random.default_rng(seed)
    q = rng.uniform(-2.5, 2.5, (n, 7))
    exact = true_model.predict(q)
    return StaticSamples(q, exact + NOISE_M * rng.standard_normal((n, 3)), np.arange(n)), exact


def test_the_parameter_vector_is_sized_to_the_chain():
    names = measurement.names(ARM7)
    assert measurement.chain_size(7) == 38
    assert names[:5] == ["theta1", "d1", "a1", "alpha1", "beta1"]
    assert names[34:41] == ["beta7", "t_x", "t_y", "t_z", "base_rx", "base_ry", "base_rz"]
    assert len(names) == 38 + 6 and measurement.chain_size(6) == 33


@pytest.fixture(scope="module")
def fitted(truth):
    train, _ = measured(truth, 400, seed=1)
    return GeometricModel.fit(train, ARM7), train


def test_a_seven_joint_arm_is_calibrated_to_the_noise_floor(truth, fitted):
    model, train = fitted
    test, exact = measured(truth, 200, seed=2)
    assert len(model.values) == 44 and model.chain.shape == (38,)
    held_out = np.linalg.norm(model.predict(test.q) - test.xyz, axis=1).mean()
    floor = np.linalg.norm(exact - test.xyz, axis=1).mean()  # the truth's error on them
    assert held_out < 1.1 * floor, (held_out, floor)
    assert np.linalg.norm(model.predict(test.q) - exact, axis=1).mean() < 0.3 * floor  # to truth

    # the identified set: as many parameters as the measurements' Jacobian has directions
    # above identifiability's tolerance (1e-3 of the largest singular value of the scaled
    # columns), found here by central differences of the positions (not the model's own);
    # the spectrum has a gap: 29 values above 0.1, then 3e-4 and below
    x = model.values
    step = 1e-7
    columns = []
    for k in range(len(x)):
        dx = np.zeros_like(x)
        dx[k] = step
        plus = model.measurement.predict(train.q[:60], x + dx)
        minus = model.measurement.predict(train.q[:60], x - dx)
        columns.append(((plus - minus) / (2 * step)).ravel())
    jac = np.array(columns).T
    scaled = jac / np.linalg.norm(jac, axis=0)
    singular = np.linalg.svd(scaled, compute_uv=False)
    assert int(model.free.sum()) == int((singular > 1e-3 * singular[0]).sum()) == 29


def test_targets_the_true_seven_joint_arm_reached_are_all_compensated(truth, fitted):
    """Issue 27: 200 poses the true arm took, seeded with their own joints: none
    unreachable, and the true arm, sent to the compensated joints, lands on the targets
    within the model's held-out error (a mean 3D error; here about a tenth of it)."""
    from calib_lib.calibrate import compensation
    from calib_lib.robot.geometry import matrix_rotation_vector

    model, _ = fitted
    test, exact = measured(truth, 200, seed=3)
    held_out = np.linalg.norm(model.predict(test.q) - test.xyz, axis=1).mean()
    rotation, _ = model.base_transform()
    tool = rotation @ model_pose.model_rotations(model, test.q)
    vectors = [matrix_rotation_vector(r) for r in tool]
    targets, base_vectors = compensation.to_base_frame(model, exact, vectors)
    result = compensation.compensate_targets(model, targets, base_vectors, test.q)
    assert "unreachable" not in set(result.status)
    ok = result.status == "ok"
    assert set(result.status) <= {"ok", "near a singularity"}
    assert ok.sum() >= 180  # the others: near a singularity, flagged
    landed = np.linalg.norm(truth.predict(result.q[ok]) - exact[ok], axis=1)
    assert landed.mean() < 0.3 * held_out, (landed.mean(), held_out)
    assert landed.max() < held_out


def test_the_exports_of_a_seven_joint_arm_reproduce_its_fk(fitted, tmp_path):
    """The DH deltas (common normals of 7 axes) by the suite's own DH product; the ROS
    kinematics named by the joints; no UR controller file for an arm that is no UR."""
    model, train = fitted
    files = exports.write_all(model, tmp_path, export_notes(model))
    assert sorted(files) == ["kinematics.yaml", "parameters.json", "ur_deltas.json"]
    deltas = json.loads(files["ur_deltas.json"].read_text())
    assert len(deltas["delta_theta"]) == len(deltas["delta_d"]) == 7
    robot = exports.robot_from_deltas(ARM7, deltas)
    q = train.q[:50]
    frame = deltas["tracker_from_base"]
    args = (robot.d, robot.a, robot.alpha, robot.theta_offset, deltas["tool_point_m"], q)
    positions = chain_positions(*args) @ np.array(frame["R"]).T + frame["t_m"]
    assert np.abs(positions - model.predict(q)).max() < 1e-9
    ros = exports.ros_kinematics(model)
    assert list(ros["kinematics"])[:7] == list(ARM7.joint_names)
    assert "tool_point_in_joint7_m" in ros["calib_lib"]


def test_a_robot_with_a_base_transform_is_calibrated_in_its_base_frame(tmp_path):
    """The KUKA KR 6 R900's DH frame 0 is turned by pi about x from its base (A1 turns about
    the downward axis). Calibrated from tracker positions of the true arm: the model's base
    frame is the robot's (the registration recovered to the truth's), it predicts to the
    noise floor, its exports reproduce it, and it compensates base-frame targets."""
    from calib_lib.calibrate import compensation, exports, models
    from calib_lib.robot import numeric_ik
    from calib_lib.robot.robots import load_robot

    robot = load_robot("kr6-r900").with_tool([0.0, 0.0, 0.1])
    assert robot.has_base
    rng = np.random.default_rng(11)
    deltas = np.zeros((6, 5))
    for k, name in enumerate(("theta", "d", "a", "alpha")):
        deltas[:, k] = ERROR_SIGMA[name] * rng.standard_normal(6)
    deltas[1:3, 4] = ERROR_SIGMA["beta"] * rng.standard_normal(2)  # axes 2-3-4 parallel
    params = kinematics.param_vector(robot) + np.concatenate([deltas.ravel(), np.zeros(3)])
    angle = -0.7
    rotation = np.array(
        [[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]]
    )
    true = TrueModel(robot, params, rotation, np.array([2.0, 0.5, -0.4]))
    lower, upper = robot.limit_arrays()

    def measured_poses(n, seed):
        draw = np.random.default_rng(seed)
        q = draw.uniform(np.maximum(lower, -2.5), np.minimum(upper, 2.5), (n, 6))
        exact = true.predict(q)
        noisy = exact + NOISE_M * draw.standard_normal((n, 3))
        return StaticSamples(q, noisy, np.arange(n)), exact

    train, _ = measured_poses(300, 1)
    model = models.fit("geometric", train, robot)
    test, exact = measured_poses(200, 2)
    held_out = np.linalg.norm(model.predict(test.q) - test.xyz, axis=1).mean()
    floor = np.linalg.norm(exact - test.xyz, axis=1).mean()
    assert held_out < 1.1 * floor, (held_out, floor)
    fitted_rotation, fitted_translation = model.base_transform()  # base -> tracker
    np.testing.assert_allclose(fitted_rotation, rotation, atol=2e-4)
    np.testing.assert_allclose(fitted_translation, [2.0, 0.5, -0.4], atol=5e-4)
    # the exports reproduce the model (DH deltas on the nominal arm, its base included), to
    # 1e-9 m plus the rounding of the long common normals of the nearly parallel axes 2, 3
    deltas_json = exports.ur_deltas(model)
    reproduced = exports.fk_from_deltas(robot, deltas_json, test.q)
    tolerance = 1e-9 + 4e-12 * np.abs(deltas_json["delta_d"]).max()
    assert abs(deltas_json["delta_d"][1]) > 1.0  # a common normal metres away
    assert np.abs(reproduced - model.predict(test.q)).max() < tolerance
    # kinematics.yaml: joint 1's origin in the base frame, so its chain is the model's too
    ros = exports.ros_kinematics(model)
    chain = np.tile(np.eye(4), (len(test.q), 1, 1))
    for name, angle in zip(robot.joint_names, test.q.T, strict=True):
        e = ros["kinematics"][name]
        origin = np.eye(4)
        origin[:3, :3] = (
            rotation_vector_matrix([0, 0, e["yaw"]])
            @ rotation_vector_matrix([0, e["pitch"], 0])
            @ rotation_vector_matrix([e["roll"], 0, 0])
        )
        origin[:3, 3] = (e["x"], e["y"], e["z"])
        turn = np.array([rotation_vector_matrix([0, 0, a]) for a in angle])
        chain = chain @ origin
        chain[:, :3, :3] = chain[:, :3, :3] @ turn
    tool = np.append(ros["calib_lib"]["tool_point_in_A6_m"], 1.0)
    frame = ros["calib_lib"]["tracker_from_base"]
    yaml_positions = (chain @ tool)[:, :3] @ np.array(frame["R"]).T + frame["t_m"]
    assert np.abs(yaml_positions - model.predict(test.q)).max() < 1e-9
    # base-frame targets (position and the model's tool orientation) reached by the model
    q = test.q[:30]
    base = (model.predict(q) - fitted_translation) @ fitted_rotation
    turns = model_pose.model_rotations(model, q)
    vectors = np.array([matrix_rotation_vector(r) for r in turns])
    result = compensation.compensate_targets(model, base, vectors, q + 0.01)
    ok = result.status == "ok"
    assert ok.sum() >= 20 and "unreachable" not in set(result.status)  # others: near a singularity
    reached = (model.predict(result.q[ok]) - fitted_translation) @ fitted_rotation
    assert np.abs(reached - base[ok]).max() < 1e-9
    # the nominal numeric IK takes poses in the base frame, like the FK
    poses = kinematics.pose(robot, q)
    solved = numeric_ik.ik_robot(robot, poses, q + 0.02)
    assert solved.converged.all()
    assert np.abs(kinematics.pose(robot, solved.q) - poses).max() < 1e-9


def test_calib_compensate_solves_a_seven_joint_arms_targets(fitted, tmp_path, capsys):
    """Targets the calibrated 7-joint model reaches (its own poses at known joints, in the
    base frame), seeded near those joints: all ok, q1..q7 written, each target reached
    by the model to 1e-6 mm; a URScript program is refused for an arm that is no UR."""
    import pandas as pd

    from calib_lib.calibrate import compensation, models
    from calib_lib.robot.geometry import matrix_rotation_vector
    from calib_lib.workbook.cli import main

    model, train = fitted
    q = train.q[:20]
    rotation, translation = compensation.base_frame(model)
    base = (model.predict(q) - translation) @ rotation
    vectors = np.array([matrix_rotation_vector(r) for r in model_pose.model_rotations(model, q)])
    targets = pd.DataFrame(base * 1e3, columns=["x", "y", "z"])
    targets[["rx", "ry", "rz"]] = vectors
    targets.to_csv(tmp_path / "targets.csv", index=False)
    seeds = pd.DataFrame(q + 0.01, columns=[f"q{i}" for i in range(1, 8)])
    seeds.to_csv(tmp_path / "seeds.csv", index=False)
    models.save(model, tmp_path / "model.json")
    args = ["compensate", str(tmp_path / "model.json"), "--targets", str(tmp_path / "targets.csv")]
    args += ["--seed-joints", str(tmp_path / "seeds.csv"), "--out", str(tmp_path / "out.csv")]
    for _ in range(2):  # the second run replaces its own output
        assert main(args) == 0
    out = pd.read_csv(tmp_path / "out.csv")
    joints = [f"q{i}" for i in range(1, 8)]
    assert list(out.columns[:8]) == [*joints, "x_cmd"]
    assert set(out["status"]) <= {"ok", "near a singularity"} and (out["status"] == "ok").sum() > 15
    reached = (model.predict(out[joints].to_numpy()) - translation) @ rotation
    assert np.abs(reached - base).max() < 1e-9
    cell = tmp_path / "cell.script"
    cell.write_text("def cell():\n  movel(p[0.5, 0.1, 0.4, 3.1, 0, 0])\nend\n")
    program = ["compensate", str(tmp_path / "model.json"), "--program", str(cell)]
    capsys.readouterr()
    assert main([*program, "--out", str(tmp_path / "new.script")]) == 2
    assert "URScript runs on UR-type arms; 'arm7': it has 7 joints" in capsys.readouterr().err
