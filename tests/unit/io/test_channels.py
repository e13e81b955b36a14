"""Optional measured channels: temperature, 6-DoF probe orientation, uncertainty."""

from dataclasses import replace

import numpy as np
import pytest

from calib_lib import io, sync
from calib_lib.errors import DatasetError
from calib_lib.io.records import Channels
from calib_lib.simulate import simulate, write_recording


def _unit_quaternions(rng, n):
    quat = rng.standard_normal((n, 4))
    return quat / np.linalg.norm(quat, axis=1)[:, None]


def test_poses_round_trip_every_channel(tmp_path, rng):
    n = 7
    channels = Channels(
        temperature=np.linspace(19.5, 24.25, n),
        orientation=_unit_quaternions(rng, n),
        sigma_pos=np.full(n, 15e-6),
        sigma_rot=np.full(n, np.radians(0.01)),
        sigma_xyz=rng.uniform(5e-6, 50e-6, (n, 3)),
    )
    q, xyz = rng.uniform(-3, 3, (n, 6)), rng.uniform(-1, 1, (n, 3))
    path = io.write_poses(tmp_path / "poses.csv", q, xyz, channels=channels)
    header = path.read_text().splitlines()[0].split(",")
    assert header[9:] == [
        "temperature_c",
        "qw",
        "qx",
        "qy",
        "qz",
        "sigma_pos_mm",
        "sigma_rot_deg",
        "sigma_x_mm",
        "sigma_y_mm",
        "sigma_z_mm",
    ]
    back = io.read_poses(path, "rad", "mm").channels
    for name, values in channels.as_dict().items():
        np.testing.assert_allclose(getattr(back, name), values, rtol=1e-15, atol=1e-18)
    assert float(path.read_text().splitlines()[1].split(",")[14]) == pytest.approx(0.015)


def test_poses_without_channels_have_none(tmp_path, rng):
    path = io.write_poses(
        tmp_path / "poses.csv", rng.uniform(size=(3, 6)), rng.uniform(size=(3, 3))
    )
    assert all(v is None for v in io.read_poses(path).channels.as_dict().values())


def _poses_file(tmp_path, extra_header, extra_cells):
    rows = ["q1,q2,q3,q4,q5,q6,x,y,z," + extra_header]
    rows += [f"0,0.1,0.2,0.3,0.4,{i},100,{i},300," + extra_cells(i) for i in range(3)]
    path = tmp_path / "poses.csv"
    path.write_text("\n".join(rows) + "\n")
    return path


@pytest.mark.parametrize(
    "header, cells, message",
    [
        ("qw,qx,qy", lambda i: "1,0,0", "need qz too"),
        ("qw,qx,qy,qz", lambda i: "1,0,0,0.1" if i == 1 else "1,0,0,0", "line 3.*norm 1.00499"),
        ("qw,qx,qy,qz", lambda i: "0,0,0,0", "line 2.*norm 0"),
        ("temperature_c", lambda i: "20" if i else "1e6", "line 2.*not a plausible"),
        ("temperature_c", lambda i: "nan", "line 2"),
        ("sigma_pos_mm", lambda i: "0", "line 2.*above 0"),
        ("sigma_rot_deg", lambda i: "-1", "line 2.*above 0"),
        ("sigma_x_mm,sigma_y_mm", lambda i: "0.01,0.01", "need sigma_z_mm too"),
        (
            "sigma_x_mm,sigma_y_mm,sigma_z_mm",
            lambda i: "0.01,0.01,0" if i == 1 else "0.01,0.01,0.02",
            r"line 3, column 'sigma_z_mm': 0 mm is not a 1-sigma uncertainty",
        ),
        ("sigma_x_mm,sigma_y_mm,sigma_z_mm", lambda i: "-0.01,1,1", "line 2, column 'sigma_x_mm'"),
        ("sigma_x_mm,sigma_y_mm,sigma_z_mm", lambda i: "1,inf,1", "line 2, column 'sigma_y_mm'"),
    ],
)
def test_bad_channels_name_the_file_and_line(tmp_path, header, cells, message):
    path = _poses_file(tmp_path, header, cells)
    before = path.read_bytes()
    with pytest.raises(DatasetError, match=message) as err:
        io.read_poses(path)
    assert str(path) in str(err.value)
    assert path.read_bytes() == before


def test_rounded_quaternions_are_normalised(tmp_path):
    path = _poses_file(tmp_path, "qw,qx,qy,qz", lambda i: "0.7071,0.7071,0,0")
    quat = io.read_poses(path).channels.orientation
    np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(quat[0], [np.sqrt(0.5), np.sqrt(0.5), 0, 0], atol=1e-15)


def test_sync_carries_tracker_channels_to_the_static_samples(tmp_path):
    """A temperature linear in tracker time arrives at each static sample's own time."""
    rec = simulate("quick", seed=3)
    folder = write_recording(rec, tmp_path)
    data = io.load_dataset(folder)
    t = data.tracker.t
    temperature = 21.0 + 0.01 * (t - t[0])  # 0.6 K per minute
    tracker = replace(data.tracker, channels=Channels(temperature=temperature))
    for average in (False, True):
        settings = sync.SyncSettings(average_dwells=average)
        result = sync.synchronize(data.joints, tracker, data.robot, settings)
        samples = result.samples()
        expected = 21.0 + 0.01 * (samples.time - t[0])
        np.testing.assert_allclose(samples.channels.temperature, expected, atol=1e-9)
        assert samples.channels.orientation is None


def test_saved_static_dataset_keeps_the_channels(tmp_path, rng):
    rec = simulate("quick", seed=4)
    data = io.load_dataset(write_recording(rec, tmp_path / "rec"))
    n = len(data.tracker.t)
    channels = Channels(temperature=np.full(n, 22.5), orientation=_unit_quaternions(rng, n))
    tracker = replace(data.tracker, channels=channels)
    result = sync.synchronize(data.joints, tracker, data.robot)
    sync.save(result, data, tmp_path / "static")
    loaded = io.load_dataset(tmp_path / "static").poses
    np.testing.assert_allclose(loaded.channels.temperature, 22.5)
    np.testing.assert_allclose(loaded.channels.orientation, result.channels.orientation, atol=1e-15)
    assert sync.load(tmp_path / "static").channels.orientation.shape == (len(loaded), 4)


def test_tracker_csv_round_trip_with_channels(tmp_path, rng):
    t = np.arange(5) * 0.1
    xyz = rng.uniform(-1, 1, (5, 3))
    channels = Channels(temperature=np.arange(5.0) + 20, orientation=_unit_quaternions(rng, 5))
    path = io.write_tracker(tmp_path / "tracker.csv", t, xyz, channels=channels)
    back = io.read_tracker(path, "csv", "mm")
    np.testing.assert_allclose(back.channels.temperature, channels.temperature)
    np.testing.assert_allclose(back.channels.orientation, channels.orientation, atol=1e-15)
