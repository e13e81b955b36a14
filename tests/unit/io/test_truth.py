"""Truth files of simulated datasets (calib_lib.io.truth) and the true model built from them."""

import numpy as np
import pytest
from conftest import robot_positions
from scipy.spatial.transform import Rotation

from calib_lib.errors import DatasetError
from calib_lib.evaluate import noise_floor
from calib_lib.io.truth import HEADER, is_truth_file, read_truth, truth_path, write_truth
from calib_lib.robot import kinematics
from calib_lib.robot.robots import load_robot

TOOL = [0.0, 0.0, 0.1]


def truth_content(rotation, translation, params, compliance=None) -> dict:
    """A truth as ``simulate.truth_dict`` writes it (the keys read back), plain Python."""
    return {
        "robot": {
            "nominal": "ur5",
            "tool_offset_m": TOOL,
            "true_params": params.tolist(),
            "compliance": compliance,
        },
        "tracker": {"tracker_from_base": {"R": rotation.tolist(), "t": list(translation)}},
        "clock": {"offset_s": -1.25, "drift_ppm": 40.0},
    }


@pytest.fixture
def frame():
    return Rotation.from_rotvec([0.3, -0.2, 1.1]).as_matrix(), [1.5, -0.25, 0.75]


def test_truth_path_is_beside_the_dataset_folder(tmp_path):
    assert truth_path(tmp_path / "raw" / "sim-x") == tmp_path / "raw" / "sim-x.truth.yaml"
    assert truth_path(tmp_path / "raw" / "sim-x" / ".." / "sim-y") == (
        tmp_path / "raw" / "sim-y.truth.yaml"
    )


def test_truth_round_trips_and_gives_the_true_model(tmp_path, frame, rng):
    rotation, translation = frame
    robot = load_robot("ur5").with_tool(TOOL)
    params = kinematics.param_vector(robot)
    folder = tmp_path / "sim-x"
    content = truth_content(rotation, translation, params, {"stiffness_nm_per_rad": 2e5})
    path = write_truth(folder, content)
    assert path == tmp_path / "sim-x.truth.yaml" and not folder.exists()
    assert path.read_text().startswith(HEADER + "clock:")  # the simulator's header, sorted keys
    assert is_truth_file(path)
    truth = read_truth(folder)
    assert truth.path == path and truth.spec == content
    assert truth.robot.name == "ur5" and truth.robot.tool == tuple(TOOL)
    np.testing.assert_array_equal(truth.params, params)  # shortest round-trip floats
    np.testing.assert_array_equal(truth.rotation, rotation)
    assert truth.translation.tolist() == translation and truth.stiffness == 2e5
    q = rng.uniform(-3, 3, (20, 6))
    write_truth(tmp_path / "sim-rigid", truth_content(rotation, translation, params))
    rigid = noise_floor.from_truth(read_truth(tmp_path / "sim-rigid"))
    assert rigid.stiffness == 0.0
    expected = robot_positions(robot, q) @ rotation.T + translation
    np.testing.assert_allclose(rigid.predict(q), expected, rtol=0, atol=1e-12)


def test_no_truth_file_means_measured_data(tmp_path):
    (tmp_path / "real").mkdir()
    assert read_truth(tmp_path / "real") is None


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("robot: [unclosed\n", r"not valid YAML \(line 2, column 1: expected ','"),
        ("!!python/object/apply:os.getcwd []\n", "could not determine a constructor"),
        ("- a list\n", "expected a mapping"),
        ("robot: {nominal: ur5}\n", "missing key 'robot.tool_offset_m'"),
        ("robot: {nominal: 5, tool_offset_m: [0, 0, 0]}\n", "robot.nominal: expected a robot"),
        (
            "robot: {nominal: ur5, tool_offset_m: [0, 0], true_params: [], compliance: null}\n",
            r"robot.tool_offset_m: expected finite numbers of shape \(3,\)",
        ),
        (
            "robot: {nominal: ur5, tool_offset_m: [0, 0, 0], true_params: [1, 2],"
            " compliance: null}\ntracker: {tracker_from_base: {R: 1, t: [0, 0, 0]}}\n",
            r"robot.true_params: expected finite numbers of shape \(33,\)",
        ),
    ],
)
def test_malformed_truth_names_the_file(tmp_path, text, message):
    path = tmp_path / "sim-x.truth.yaml"
    path.write_text(text)
    with pytest.raises(DatasetError, match=message) as info:
        read_truth(tmp_path / "sim-x")
    assert info.value.path == path
