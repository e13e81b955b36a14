"""calib register: a hybrid model fitted in session A, re-registered to session B's tracker
frame, then predict and compensate with the registered file; bad input."""

import dataclasses
import json
import re

import numpy as np
import pandas as pd
import pytest
from beyond_data import TOOL
from session_data import KERNEL, MOVED_R, MOVED_T, samples, spread_rows, truth

from calib_lib import io
from calib_lib.calibrate import compensation, models, registration
from calib_lib.robot.geometry import matrix_rotation_vector, rotation_vector_matrix
from calib_lib.workbook.cli import main


def _dataset(folder, data, split=None):
    """A static dataset folder of static samples (q rad, xyz m) with the truth's tool."""
    io.write_poses(folder / "poses.csv", data.q, data.xyz, split=split)
    io.write_dataset_yaml(
        folder,
        {
            "name": folder.name,
            "kind": "static",
            "robot": "ur5",
            "tool_offset_m": list(TOOL),
            "poses": {"file": "poses.csv", "angle_unit": "rad", "length_unit": "mm"},
            "source": "simulated",
        },
    )
    return folder


@pytest.fixture(scope="module")
def cell(tmp_path_factory):
    """Session A's model file (hybrid, kernel given) and session B's dataset: 6 well-spread
    train rows to register with, 60 test rows."""
    root = tmp_path_factory.mktemp("register")
    _, true_model = truth()
    rng = np.random.default_rng(21)
    a = samples(true_model, rng, 200)
    a_test = samples(true_model, rng, 60)
    b = samples(true_model, rng, 66, MOVED_R, MOVED_T)
    split = np.full(len(b), "test", dtype=object)
    split[spread_rows(b.xyz, 6)] = "train"
    _dataset(root / "A", a)
    _dataset(root / "B", b, split)
    data = io.load_dataset(root / "A")
    model = models.fit("hybrid", data.poses, data.robot, **KERNEL)
    models.save(model, root / "hybrid.json")
    return root, model, a_test, b.subset(np.flatnonzero(split == "test"))


def _predicted(tmp_path, model_file, q):
    joints = tmp_path / "j.csv"
    pd.DataFrame(q, columns=[f"q{i}" for i in range(1, 7)]).to_csv(joints, index=False)
    out = tmp_path / "p.csv"
    assert main(["predict", str(model_file), "--joints", str(joints), "--out", str(out)]) == 0
    return pd.read_csv(out)[["x", "y", "z"]].to_numpy() / 1e3


def test_register_then_predict_and_compensate_in_the_new_frame(cell, tmp_path, capsys):
    root, model, a_test, b_test = cell
    out = tmp_path / "registered.json"
    assert main(["register", str(root / "hybrid.json"), str(root / "B"), "--out", str(out)]) == 0
    printed = capsys.readouterr()
    assert printed.err == ""
    assert "registered to 6 poses of" in printed.out
    found = re.search(r"a rotation of ([\d.]+) deg and a translation of ([\d.]+) mm", printed.out)
    assert float(found[1]) == pytest.approx(40.0, abs=0.01)
    assert float(found[2]) == pytest.approx(2000.0, abs=0.5)
    spec = json.loads(out.read_text())
    assert spec["method"] == "hybrid" and len(spec["registration"]["residuals_um"]) == 6
    # calib predict with the file: the library's registration to the train rows
    train = io.load_dataset(root / "B").poses
    expected, _ = registration.register(model, train.subset(train.split == "train"))
    predicted = _predicted(tmp_path, out, b_test.q)
    np.testing.assert_allclose(predicted, expected.predict(b_test.q), atol=1e-9)  # m (in mm)
    before = np.linalg.norm(a_test.xyz - model.predict(a_test.q), axis=1).mean()
    assert np.linalg.norm(b_test.xyz - predicted, axis=1).mean() <= 1.5 * before
    # compensation: tool-down targets in each session's tracker frame give the same joints
    base = np.array([[0.4, 0.1, 0.3], [-0.2, 0.45, 0.25]])  # m, in the base frame
    rotation, translation = compensation.base_frame(model)
    down = rotation @ rotation_vector_matrix(compensation.TOOL_DOWN)
    joints = []
    for name, turn, shift, model_file in [
        ("a", np.eye(3), np.zeros(3), root / "hybrid.json"),
        ("b", MOVED_R, MOVED_T, out),
    ]:
        frame = pd.DataFrame(((base @ rotation.T + translation) @ turn.T + shift) * 1e3)
        frame.columns = ["x", "y", "z"]
        frame[["rx", "ry", "rz"]] = matrix_rotation_vector(turn @ down)
        frame.to_csv(tmp_path / f"t{name}.csv", index=False)
        argv = [str(model_file), "--targets", str(tmp_path / f"t{name}.csv"), "--frame"]
        result = tmp_path / f"c{name}.csv"
        assert main(["compensate", *argv, "tracker", "--out", str(result)]) == 0
        joints.append(pd.read_csv(result)[[f"q{i}" for i in range(1, 7)]].to_numpy())
    # rad: the 6-pose registration's own error moves them by up to 0.2 mrad (a wrong frame: metres)
    np.testing.assert_allclose(joints[1], joints[0], atol=1e-3)


def test_too_few_or_collinear_poses_exit_2_naming_the_dataset(cell, tmp_path, capsys):
    root, *_ = cell
    poses = io.load_dataset(root / "B").poses
    _dataset(tmp_path / "few", poses.subset(np.arange(3)))
    out = tmp_path / "r.json"
    assert (
        main(["register", str(root / "hybrid.json"), str(tmp_path / "few"), "--out", str(out)]) == 2
    )
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("error: ") and "few/poses.csv" in line and "at least 4" in line
    assert not out.exists()


def test_a_changed_tool_is_warned_about_on_stderr(cell, tmp_path, capsys):
    root, *_ = cell
    _, true_model = truth()
    params = true_model.params.copy()
    params[-3:] += [1e-3, 0.0, 0.0]  # the reflector moved by 1 mm on the flange
    changed = dataclasses.replace(true_model, params=params)
    b = samples(changed, np.random.default_rng(4), 30, MOVED_R, MOVED_T)
    _dataset(tmp_path / "moved-tool", b.subset(spread_rows(b.xyz, 8)))
    out = tmp_path / "r.json"
    argv = [str(root / "hybrid.json"), str(tmp_path / "moved-tool"), "--out", str(out)]
    assert main(["register", *argv]) == 0
    printed = capsys.readouterr()
    (line,) = printed.err.splitlines()
    assert line.startswith("warning: ") and "moved-tool/poses.csv" in line
    assert line.endswith("the robot, the tool or the mounting changed: recalibrate")
    assert "registered to 8 poses" in printed.out and out.exists()
