"""A probe's orientation as euler angles or a rotation vector, declared in dataset.yaml,
against scipy's Rotation."""

from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from calib_lib import io
from calib_lib.errors import DatasetError
from calib_lib.simulate import simulate, write_recording

BASE = Path(__file__).parents[2] / "data" / "bad" / "_base_static" / "poses.csv"
SEQUENCES = ["xyz", "zyx", "zxz", "yxy", "xzy"]


def _scipy_quaternions(rotations: Rotation) -> np.ndarray:
    """(w, x, y, z), w >= 0, of scipy's rotations (scalar last)."""
    quat = rotations.as_quat()[:, [3, 0, 1, 2]]
    return quat * np.where(quat[:, :1] < 0, -1, 1)


def _dataset(tmp_path, header: str, cells: np.ndarray, orientation) -> Path:
    """A static UR5 dataset: the corpus base's poses, the given orientation columns."""
    lines = BASE.read_text().splitlines()
    rows = [f"{lines[0]},{header}"]
    rows += [
        f"{line},{','.join(repr(float(v)) for v in row)}"
        for line, row in zip(lines[1:], cells, strict=True)
    ]
    (tmp_path / "poses.csv").write_text("\n".join(rows) + "\n")
    poses = {"file": "poses.csv", "angle_unit": "rad", "length_unit": "mm"}
    if orientation is not None:
        poses["orientation"] = orientation
    spec = {"name": "probe", "kind": "static", "robot": "ur5", "poses": poses, "source": "measured"}
    (tmp_path / "dataset.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))
    return tmp_path


def _rows() -> int:
    return len(BASE.read_text().splitlines()) - 1


@pytest.mark.parametrize("axes", ["extrinsic", "intrinsic"])
@pytest.mark.parametrize("sequence", SEQUENCES)
@pytest.mark.parametrize("unit", ["deg", "rad"])
def test_euler_angles_agree_with_scipy(tmp_path, sequence, axes, unit):
    rotations = Rotation.random(_rows(), random_state=7)
    scipy_sequence = sequence if axes == "extrinsic" else sequence.upper()
    angles = rotations.as_euler(scipy_sequence, degrees=unit == "deg")
    form = {"form": "euler", "sequence": sequence, "axes": axes, "unit": unit}
    data = io.load_dataset(_dataset(tmp_path, "angle1,angle2,angle3", angles, form))
    np.testing.assert_allclose(
        data.poses.channels.orientation, _scipy_quaternions(rotations), atol=1e-12
    )


def test_roll_pitch_yaw_is_extrinsic_xyz(tmp_path):
    """Roll 30 deg about x, then pitch 20 about y, then yaw 10 about z (fixed axes)."""
    form = {"form": "euler", "sequence": "xyz", "axes": "extrinsic", "unit": "deg"}
    cells = np.tile([30.0, 20.0, 10.0], (_rows(), 1))
    data = io.load_dataset(
        _dataset(tmp_path, "roll,pitch,yaw", cells, form | {"columns": ["roll", "pitch", "yaw"]})
    )
    r = np.radians([30.0, 20.0, 10.0])
    rx = [[1, 0, 0], [0, np.cos(r[0]), -np.sin(r[0])], [0, np.sin(r[0]), np.cos(r[0])]]
    ry = [[np.cos(r[1]), 0, np.sin(r[1])], [0, 1, 0], [-np.sin(r[1]), 0, np.cos(r[1])]]
    rz = [[np.cos(r[2]), -np.sin(r[2]), 0], [np.sin(r[2]), np.cos(r[2]), 0], [0, 0, 1]]
    expected = Rotation.from_matrix(np.array(rz) @ np.array(ry) @ np.array(rx))
    np.testing.assert_allclose(
        data.poses.channels.orientation[0],
        _scipy_quaternions(Rotation.from_matrix([expected.as_matrix()]))[0],
        atol=1e-12,
    )


@pytest.mark.parametrize("unit", ["deg", "rad"])
def test_rotation_vectors_agree_with_scipy(tmp_path, unit):
    rotations = Rotation.random(_rows(), random_state=8)
    vectors = rotations.as_rotvec(degrees=unit == "deg")
    form = {"form": "rotvec", "unit": unit, "columns": ["Rx", "Ry", "Rz"]}
    data = io.load_dataset(_dataset(tmp_path, "Rx,Ry,Rz", vectors, form))
    np.testing.assert_allclose(
        data.poses.channels.orientation, _scipy_quaternions(rotations), atol=1e-12
    )


def test_quaternions_stay_the_default(tmp_path):
    rotations = Rotation.random(_rows(), random_state=9)
    data = io.load_dataset(_dataset(tmp_path, "qw,qx,qy,qz", _scipy_quaternions(rotations), None))
    np.testing.assert_allclose(
        data.poses.channels.orientation, _scipy_quaternions(rotations), atol=1e-15
    )


EULER = {"form": "euler", "sequence": "xyz", "axes": "extrinsic", "unit": "deg"}


@pytest.mark.parametrize(
    "form, message",
    [
        ("euler", r"poses\.orientation: expected a mapping"),
        ({"form": "rpy"}, r"poses\.orientation\.form 'rpy' is not one of quaternion, euler"),
        ({"form": "euler", "sequence": "xyz", "unit": "deg"}, r"form euler needs key 'axes'"),
        ({k: v for k, v in EULER.items() if k != "sequence"}, "needs key 'sequence'"),
        ({k: v for k, v in EULER.items() if k != "unit"}, "needs key 'unit'"),
        (EULER | {"axes": "fixed"}, r"axes 'fixed' is not one of extrinsic, intrinsic"),
        (EULER | {"sequence": "xxy"}, r"sequence 'xxy': expected three axes"),
        (EULER | {"sequence": "xyw"}, r"sequence 'xyw'"),
        (EULER | {"unit": "grad"}, r"unit 'grad' is not one of deg, rad"),
        (EULER | {"order": "xyz"}, r"unknown key 'order' for form euler"),
        (EULER | {"columns": ["a", "a", "b"]}, r"columns: expected 3 different names"),
        ({"form": "rotvec"}, r"form rotvec needs key 'unit'"),
    ],
)
def test_a_bad_convention_is_one_line_naming_dataset_yaml(tmp_path, form, message):
    folder = _dataset(tmp_path, "angle1,angle2,angle3", np.zeros((_rows(), 3)), form)
    with pytest.raises(DatasetError, match=message) as err:
        io.load_dataset(folder)
    text = str(err.value)
    assert text.startswith(str(folder / "dataset.yaml")) and "\n" not in text


@pytest.mark.parametrize(
    "header, message",
    [
        ("angle1,angle2", r"poses\.csv: .*angle1, angle2 need angle3 too"),
        ("a,b,c", r"poses\.csv: dataset\.yaml declares orientation form euler: missing columns"),
    ],
)
def test_missing_declared_columns_name_the_file(tmp_path, header, message):
    cells = np.zeros((_rows(), len(header.split(","))))
    with pytest.raises(DatasetError, match=message):
        io.load_dataset(_dataset(tmp_path, header, cells, EULER))


def test_a_recordings_tracker_csv_may_declare_euler_angles(tmp_path):
    """A simulated probe recording, its quaternions rewritten as intrinsic ZYX angles (rad)."""
    rec = simulate("quick", seed=2, probe="6dof")
    folder = write_recording(rec, tmp_path)
    before = io.load_dataset(folder).tracker.channels.orientation
    lines = (folder / "tracker.csv").read_text().splitlines()
    header = lines[0].split(",")
    keep = [k for k, name in enumerate(header) if name not in ("qw", "qx", "qy", "qz")]
    angles = Rotation.from_quat(before[:, [1, 2, 3, 0]]).as_euler("ZYX")
    rows = [",".join([header[k] for k in keep] + ["yaw", "pitch", "roll"])]
    for line, row in zip(lines[1:], angles, strict=True):
        cells = line.split(",")
        rows.append(",".join([cells[k] for k in keep] + [repr(float(v)) for v in row]))
    (folder / "tracker.csv").write_text("\n".join(rows) + "\n")
    spec = yaml.safe_load((folder / "dataset.yaml").read_text())
    spec["tracker"]["orientation"] = {
        "form": "euler",
        "sequence": "zyx",
        "axes": "intrinsic",
        "unit": "rad",
        "columns": ["yaw", "pitch", "roll"],
    }
    (folder / "dataset.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))
    after = io.load_dataset(folder).tracker.channels.orientation
    np.testing.assert_allclose(
        after * np.sign(np.sum(after * before, axis=1))[:, None], before, atol=1e-12
    )
    spec["tracker"]["format"] = "sa"
    (folder / "dataset.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))
    with pytest.raises(
        DatasetError, match=r"dataset\.yaml: tracker\.orientation applies to the csv"
    ):
        io.load_dataset(folder)
