"""calib check: every committed and simulated dataset passes and is described; the bad-data
corpus gives the one-line errors that calib run gives (tests/data/bad)."""

import hashlib
import re
from pathlib import Path

import pytest
import yaml
from scipy.spatial.transform import Rotation

from calib_lib import config
from calib_lib.simulate import scenario_names, simulate, write_recording
from calib_lib.simulate.iso9283 import write_iso_test
from calib_lib.workbook.cli import main

BAD = Path(__file__).parents[1] / "data" / "bad"
CASES = sorted(p.name for p in BAD.iterdir() if p.is_dir() and not p.name.startswith("_"))


def _tree_hashes(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def _check(folder, capsys, *options) -> tuple[int, list[str], list[str]]:
    code = main(["check", str(folder), *options])
    captured = capsys.readouterr()
    return code, captured.out.splitlines(), captured.err.splitlines()


@pytest.mark.parametrize("case", CASES)
def test_check_gives_the_corpus_errors(case, capsys):
    folder = BAD / case
    expected = (folder / "expected_error.txt").read_text().strip()
    before = _tree_hashes(BAD)
    code, out, err = _check(folder, capsys)
    if expected in ("ok", "sync-ok"):  # an extra column, single outliers: a valid recording
        assert code == 0 and not err, err
        assert out[0].startswith(f"{case}: timeseries dataset, simulated, robot ur5")
        found = int(re.search(r"static samples after synchronisation: (\d+)", "\n".join(out))[1])
        assert found >= 10
    else:
        assert code == 2 and len(err) == 1 and not out, err
        assert err[0].startswith("error: ") and re.search(expected, err[0]), err[0]
    assert _tree_hashes(BAD) == before  # nothing written


def test_check_describes_the_real_ur5_dataset(capsys):
    code, out, err = _check(config.REAL_UR5_DIR, capsys)
    assert code == 0 and not err
    text = "\n".join(out)
    assert out[0].startswith("ur5-jacobi2025: static dataset, measured, robot ur5")
    assert "(jacobi; angles in deg, positions in mm), 1000 rows" in text
    assert "groups: 1000 (each row its own group)" in text
    assert "split: none" in text and "held-out protocol: group-kfold" in text
    assert "channels: none" in text
    assert re.search(r"joint ranges \(deg\): q1 -?\d+\.\d\.\.-?\d+\.\d, q2", text)
    assert re.search(r"position ranges \(mm, tracker frame\): x -?\d+\.\d\.\.", text)


@pytest.mark.parametrize("scenario", scenario_names())
def test_check_passes_on_every_simulated_scenario(scenario, tmp_path, capsys):
    rec = simulate(scenario, seed=0)
    write = write_iso_test if rec.config.program == "iso9283" else write_recording
    folder = write(rec, tmp_path)
    before = _tree_hashes(tmp_path)
    code, out, err = _check(folder, capsys)
    assert code == 0 and not err, err
    text = "\n".join(out)
    if rec.config.program == "iso9283":
        assert "150 rows" in text and "ISO 9283 test: 5 poses" in text
    else:
        assert int(re.search(r"after synchronisation: (\d+)", text)[1]) >= 10
        groups = int(re.search(r"groups: (\d+)", text)[1])
        assert groups == len(rec.program.waypoints)  # one group per waypoint's dwell
    assert "joint ranges (deg): q1 " in text and "position ranges (mm, tracker frame): x " in text
    assert _tree_hashes(tmp_path) == before  # nothing written


def test_check_of_a_probe_recording_in_other_formats(tmp_path, capsys):
    rec = simulate("quick", seed=1, probe="6dof")
    folder = write_recording(rec, tmp_path, "rosbag1", "csv", length_unit="m")
    code, out, err = _check(folder, capsys)
    assert code == 0 and not err, err
    text = "\n".join(out)
    assert "(rosbag1, rad)" in text and "tracker: tracker.csv (csv, m)" in text
    assert "channels: probe orientation" in text
    assert "orientation: quaternion (qw, qx, qy, qz)" in text


def test_check_states_the_orientation_form_and_the_per_axis_sigmas(tmp_path, capsys):
    base = (BAD / "_base_static" / "poses.csv").read_text().splitlines()
    angles = Rotation.random(len(base) - 1, random_state=3).as_euler("ZYX", degrees=True)
    rows = [base[0] + ",yaw,pitch,roll,sigma_x_mm,sigma_y_mm,sigma_z_mm,split"]
    for k, (line, row) in enumerate(zip(base[1:], angles, strict=True)):
        sigma = f"{0.01 + k * 1e-4:.4f},0.02,0.05"
        rows.append(
            f"{line},{','.join(repr(float(v)) for v in row)},{sigma},{'test' if k % 4 else 'train'}"
        )
    (tmp_path / "poses.csv").write_text("\n".join(rows) + "\n")
    orientation = {
        "form": "euler",
        "sequence": "zyx",
        "axes": "intrinsic",
        "unit": "deg",
        "columns": ["yaw", "pitch", "roll"],
    }
    poses = {"file": "poses.csv", "angle_unit": "rad", "length_unit": "mm"}
    spec = {"name": "probe", "kind": "static", "robot": "ur5", "tool_offset_m": [0, 0, 0.1695]}
    spec |= {"poses": poses | {"orientation": orientation}, "source": "measured"}
    (tmp_path / "dataset.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))
    code, out, err = _check(tmp_path, capsys)
    assert code == 0 and not err, err
    text = "\n".join(out)
    n = len(base) - 1
    assert f"split: {len(range(0, n, 4))} train, {n - len(range(0, n, 4))} test" in text
    assert "held-out protocol: split" in text
    assert "channels: probe orientation, sigma_x_mm, sigma_y_mm, sigma_z_mm" in text
    assert "orientation: euler zyx intrinsic (deg)" in text
    assert f"per-axis sigma (mm): x 0.01..{0.01 + (n - 1) * 1e-4:.4g}, y 0.02..0.02" in text
    spec["poses"]["orientation"] = orientation | {"axes": "moving"}
    (tmp_path / "dataset.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))
    code, out, err = _check(tmp_path, capsys)
    assert code == 2 and err == [
        f"error: {tmp_path / 'dataset.yaml'}: poses.orientation.axes 'moving' is not one of "
        "extrinsic, intrinsic"
    ]


@pytest.mark.parametrize("robot", ["panda", "kr6-r900", "ur10"])
def test_check_passes_on_simulated_arms_and_a_fleet(robot, tmp_path, capsys):
    from calib_lib.robot.robots import load_robot
    from calib_lib.simulate.fleet import simulate_fleet

    folders = [write_recording(simulate("quick", seed=0, robot=robot), tmp_path)]
    if robot == "ur10":
        folders += simulate_fleet(2, seed=0, out=tmp_path / "fleet")
    n = load_robot(robot).n_joints
    for folder in folders:
        code, out, err = _check(folder, capsys)
        assert code == 0 and not err, err
        text = "\n".join(out)
        assert f"({n} joints)" in text or folder.parent.name == "fleet"
        assert re.search(rf"joint ranges \(deg\): q1 .*, q{n} -?\d", text)
