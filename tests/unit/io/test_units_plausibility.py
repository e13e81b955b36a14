"""Units plausibility at load time (``io.validate.check_units``): wrong length or angle units.

Simulated data (``calib_lib.simulate``) written with its positions scaled by a
factor, declared in mm: the loader must refuse every factor of 2 or more with
one DatasetError naming the file and the likely unit, and stay silent on the
unscaled data and on the committed real UR5 dataset.
"""

import re

import numpy as np
import pytest
import yaml

from calib_lib import config, io
from calib_lib.errors import DatasetError
from calib_lib.io.validate import check_units
from calib_lib.robot.robots import load_robot
from calib_lib.simulate import simulate

TOOL = [0.0, 0.0, 0.1695]  # the quick scenario's tool point (m)


@pytest.fixture(scope="module")
def rec():
    return simulate("quick", seed=21, waypoints=6, duration=40.0)


def _write(folder, spec):
    folder.mkdir(parents=True, exist_ok=True)
    base = {"name": "units", "robot": "ur5", "tool_offset_m": TOOL, "source": "simulated"}
    (folder / "dataset.yaml").write_text(yaml.safe_dump(base | spec))
    return folder


def _recording(folder, rec, factor=1.0, joints_unit="rad"):
    """The recording with its tracker positions times ``factor``, declared mm, and its
    joint angles written in ``joints_unit``, declared rad."""
    io.write_joints(
        folder / "joints.csv", rec.joint_t[::5], rec.joint_q[::5], angle_unit=joints_unit
    )
    io.write_tracker(folder / "tracker.csv", rec.tracker_t, rec.tracker_xyz * factor)
    return _write(
        folder,
        {
            "kind": "timeseries",
            "joints": {"file": "joints.csv", "angle_unit": "rad"},
            "tracker": {"file": "tracker.csv", "length_unit": "mm"},
        },
    )


def _static(folder, rec, factor=1.0):
    """60 static samples of the recording, positions times ``factor``, declared mm."""
    folder.mkdir(parents=True)
    pick = np.flatnonzero(rec.static_mask())[:60]
    io.write_poses(folder / "poses.csv", rec.tracker_q[pick], rec.tracker_xyz[pick] * factor)
    poses = {"file": "poses.csv", "angle_unit": "rad", "length_unit": "mm"}
    return _write(folder, {"kind": "static", "poses": poses})


@pytest.mark.parametrize("make", [_recording, _static], ids=["recording", "static"])
def test_the_unscaled_simulation_loads(tmp_path, rec, make):
    data = io.load_dataset(make(tmp_path / "d", rec))
    assert data.robot.name == "ur5"


def test_the_real_ur5_dataset_loads():
    data = io.load_dataset(config.REAL_UR5_DIR)
    assert len(data.poses) == 1000


@pytest.mark.parametrize(
    "factor, expected",
    [
        (0.1, r"look 1\d(\.\d)?x too small for ur5 .*: recorded in cm but declared mm\?"),
        (1 / 25.4, r"look 2\d(\.\d)?x too small for ur5 .*: recorded in inch but declared mm\?"),
        (0.4, r"look 2(\.\d+)?x too small for ur5 .*: a wrong length_unit \(declared mm\)"),
        (10.0, r"look [\d.]+x too large for ur5 .*: a wrong length_unit \(declared mm\)"),
        (1000.0, r"more than 100 m from the origin"),  # the range rule of io.validate
    ],
)
@pytest.mark.parametrize("make", [_recording, _static], ids=["recording", "static"])
def test_a_scale_error_of_2x_or_more_is_refused_naming_the_file(
    tmp_path, rec, make, factor, expected
):
    folder = make(tmp_path / "d", rec, factor)
    with pytest.raises(DatasetError) as err:
        io.load_dataset(folder)
    name = "tracker.csv" if make is _recording else "poses.csv"
    assert err.value.path.name == name
    assert re.search(expected, err.value.message), err.value.message
    assert "\n" not in str(err.value)


def test_centimetres_are_named_with_the_spread_ratio(tmp_path, rec):
    with pytest.raises(DatasetError) as err:
        io.load_dataset(_static(tmp_path / "d", rec, 0.1))
    ratio = float(re.search(r"spread is ([0-9.]+) of", err.value.message).group(1))
    assert ratio == pytest.approx(0.1, rel=0.02)  # what the factor predicts, independently


def test_joint_angles_in_degrees_declared_rad_are_refused(tmp_path, rec):
    with pytest.raises(DatasetError, match="are the angles in degrees") as err:
        io.load_dataset(_recording(tmp_path / "d", rec, joints_unit="deg"))
    assert err.value.path.name == "joints.csv"


def test_angles_that_follow_no_pose_of_the_robot_are_refused(tmp_path, rec):
    """Degrees read as rad and wrapped into +-pi (they pass the range rule): the positions
    follow no pose of the nominal robot, whatever the scale."""
    data = io.load_dataset(_static(tmp_path / "d", rec))
    q = data.poses.q
    wrapped = np.angle(np.exp(1j * np.degrees(q)))
    robot = load_robot("ur5").with_tool(TOOL)
    check_units("poses.csv", robot, q, data.poses.xyz, "mm")  # the right angles pass
    with pytest.raises(DatasetError, match=r"poses\.csv: the positions do not follow ur5's"):
        check_units("poses.csv", robot, wrapped, data.poses.xyz, "mm")
