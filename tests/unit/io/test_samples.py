"""The one static-sample record (calib_lib.io.StaticSamples) and the spread check."""

import numpy as np
import pytest

from calib_lib import io
from calib_lib.calibrate import models
from calib_lib.errors import DatasetError
from calib_lib.io.validate import check_spread
from calib_lib.robot import kinematics
from calib_lib.robot.robots import load_robot

ROBOT = load_robot("ur5")


def test_subset_keeps_every_column_and_the_file(rng, tmp_path):
    q = rng.uniform(-3, 3, (6, 6))
    xyz = rng.uniform(-0.8, 0.8, (6, 3))
    split = np.array(["train", "test"] * 3)
    samples = io.StaticSamples(q, xyz, np.arange(6) // 2, split, np.arange(6.0), tmp_path / "p.csv")
    part = samples.subset(np.array([True, False, False, True, True, False]))
    assert len(part) == 3 and part.path == tmp_path / "p.csv"
    np.testing.assert_array_equal(part.q, q[[0, 3, 4]])
    np.testing.assert_array_equal(part.xyz, xyz[[0, 3, 4]])
    assert part.group.tolist() == [0, 1, 2] and part.split.tolist() == ["train", "test", "train"]
    assert part.time.tolist() == [0.0, 3.0, 4.0]
    assert io.StaticSamples(q, xyz, np.arange(6)).subset([1]).split is None


@pytest.mark.parametrize("column", ["xyz", "group", "split", "time"])
def test_columns_of_other_lengths_are_refused(rng, column):
    columns = {
        "q": rng.uniform(-3, 3, (5, 6)),
        "xyz": np.zeros((5, 3)),
        "group": np.arange(5),
        "split": np.array(["train"] * 5),
        "time": np.zeros(5),
    }
    columns[column] = columns[column][:4]
    with pytest.raises(ValueError, match="do not describe the same N samples"):
        io.StaticSamples(**columns)


def test_check_spread_rejects_a_line_and_accepts_a_plane():
    t = np.linspace(0, 0.5, 20)
    with pytest.raises(DatasetError, match="lie at one place or on a line") as info:
        check_spread(np.column_stack([t, 2 * t, np.zeros(20)]) + 0.3, "here.csv")
    assert str(info.value.path) == "here.csv"
    u, v = np.meshgrid(np.linspace(0, 0.01, 5), np.linspace(0, 0.01, 5))
    check_spread(np.column_stack([u.ravel(), v.ravel(), np.zeros(25)]))  # 3.5 mm RMS each way


def write_static(folder, q, xyz):
    io.write_poses(folder / "poses.csv", q, xyz)
    io.write_dataset_yaml(
        folder,
        {
            "name": "hand",
            "kind": "static",
            "robot": "ur5",
            "poses": {"file": "poses.csv", "angle_unit": "rad", "length_unit": "mm"},
            "source": "measured",
        },
    )
    return io.load_dataset(folder)


def test_poses_of_a_dataset_are_samples_whose_errors_name_the_file(tmp_path, rng):
    q = np.tile([0.1, -1.2, 1.0, -1.4, -1.6, 0.2], (8, 1))
    dataset = write_static(tmp_path, q, kinematics.fk(ROBOT, q) + rng.normal(0, 1e-5, (8, 3)))
    samples = dataset.poses
    assert isinstance(samples, io.StaticSamples) and samples.group.tolist() == list(range(8))
    for method in ("nominal", "geometric"):
        with pytest.raises(DatasetError, match="lie at one place") as info:
            models.fit(method, samples, dataset.robot)
        assert info.value.path == tmp_path / "poses.csv"
    with pytest.raises(DatasetError, match="at least 3 static samples") as info:
        models.fit("mlssvr", samples.subset([0, 1]), dataset.robot)
    assert info.value.path == tmp_path / "poses.csv"
