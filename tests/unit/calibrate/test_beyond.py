"""Measurement planning, the truth of simulated data and the pose-count study."""

import numpy as np
import pytest
from beyond_data import TOOL

from calib_lib import config, io
from calib_lib.calibrate import identifiability, planning
from calib_lib.evaluate import noise_floor, pose_count
from calib_lib.io.truth import read_truth
from calib_lib.robot.robots import load_robot
from calib_lib.simulate import simulate, write_recording

ROBOT = load_robot("ur5").with_tool(TOOL)


def test_a_planned_program_identifies_more_than_a_tool_down_one():
    tool_down = planning.candidate_poses(ROBOT, 300, seed=0, orientation="tool-down")
    general = planning.candidate_poses(ROBOT, 300, seed=0, orientation="general")
    planned_down = planning.plan(ROBOT, tool_down, 30)
    planned = planning.plan(ROBOT, general, 30)
    assert planned_down.rank == 17 and planned.rank == 25
    table = planning.program_table(
        ROBOT, {"random general": general[:30], "planned general": planned.q}
    )
    assert table.loc["planned general", "rank"] == table.loc["random general", "rank"] == 25
    for index in ("O1", "O3", "O4"):
        assert table.loc["planned general", index] > table.loc["random general", index]
    assert table.loc["planned general", "O1"] == pytest.approx(planned.observability["O1"])
    # the chosen poses are candidates, each once, reachable and away from the wrist singularity
    assert len(set(planned.index.tolist())) == 30
    np.testing.assert_array_equal(planned.q, general[planned.index])
    assert np.all(np.abs(np.sin(planned.q[:, 4])) > 0.1)


def test_candidate_poses_hold_their_orientation_and_region():
    from calib_lib.robot import kinematics

    q = planning.candidate_poses(ROBOT, 100, seed=1, orientation="tool-down")
    poses = kinematics.pose(ROBOT, q)
    np.testing.assert_allclose(poses[:, :3, 2], np.tile([0, 0, -1.0], (100, 1)), atol=1e-9)
    r = np.hypot(poses[:, 0, 3], poses[:, 1, 3])
    assert np.all((r > 0.35 - 1e-9) & (r < 0.65 + 1e-9))
    general = kinematics.pose(ROBOT, planning.candidate_poses(ROBOT, 100, seed=1))
    tilt = np.degrees(np.arccos(-general[:, 2, 2]))
    assert tilt.max() <= 45 + 1e-6 and tilt.mean() > 15


def test_program_exports(tmp_path):
    q = planning.candidate_poses(ROBOT, 5, seed=2, orientation="general")
    path = tmp_path / "program.csv"
    path.write_text(planning.joint_csv(q))
    np.testing.assert_allclose(io.read_joint_angles(path), q, atol=1e-9)
    script = planning.urscript(ROBOT, q)
    lines = script.splitlines()
    assert lines[0] == "def calib_program():" and lines[-1] == "calib_program()"
    assert sum(line.strip().startswith("movel(p[") for line in lines) == 4
    assert sum(line.strip().startswith("movej([") for line in lines) == 1
    assert sum("sleep(" in line for line in lines) == 5
    assert "set_tcp(p[0.000000, 0.000000, 0.169500, 0, 0, 0])" in script
    # the movel poses: position and rotation vector of the nominal TCP
    from calib_lib.robot import kinematics
    from calib_lib.robot.geometry import rotation_vector_matrix

    pose = kinematics.pose(ROBOT, q[1:2])[0]
    values = [float(v) for v in lines[5].split("p[")[1].split("]")[0].split(",")]
    np.testing.assert_allclose(values[:3], pose[:3, 3], atol=1e-6)
    np.testing.assert_allclose(rotation_vector_matrix(values[3:]), pose[:3, :3], atol=1e-5)
    movej = planning.urscript(ROBOT, q, style="movej")
    assert sum(line.strip().startswith("movej([") for line in movej.splitlines()) == 5


def test_truth_yaml_gives_the_recordings_true_model(tmp_path):
    rec = simulate("quick", seed=3, compliance=2e5)
    folder = write_recording(rec, tmp_path)
    truth = read_truth(folder)
    assert truth.path == tmp_path / f"{rec.name}.truth.yaml"
    from_file, direct = noise_floor.from_truth(truth), noise_floor.from_recording(rec)
    q = rec.tracker_q[::50]
    np.testing.assert_allclose(from_file.predict(q), direct.predict(q), atol=1e-12)
    assert from_file.stiffness == 2e5
    # the true model reproduces the simulated tracker within its noise at static samples
    static = rec.static_mask()
    error = np.linalg.norm(direct.predict(rec.tracker_q[static]) - rec.tracker_xyz[static], axis=1)
    assert error.mean() < 40e-6
    assert read_truth(tmp_path / "elsewhere") is None


def test_pose_count_study_has_a_floor_and_converges():
    frame = pose_count.study((12, 30), labels=("nominal", "geometric"), k=5)
    assert set(frame["model"]) == {"nominal", "geometric", "noise_floor"}
    assert sorted(set(frame["waypoints"])) == [12, 30]
    by = frame.set_index(["waypoints", "model"])["mae_um"]
    for count in (12, 30):
        assert by[(count, "noise_floor")] < by[(count, "geometric")] < by[(count, "nominal")]
    assert by[(30, "geometric")] < 1.3 * by[(30, "noise_floor")]
    assert by[(30, "geometric")] < by[(12, "geometric")]


def test_identifiability_threshold_is_documented():
    assert identifiability.DEFAULT_TOL == 1e-3
    assert config.NOTEBOOKS_DIR.joinpath("04_beyond_the_paper.ipynb").is_file()
