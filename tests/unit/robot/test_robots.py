import math

import numpy as np
import pytest
import yaml

from calib_lib import config
from calib_lib.errors import DatasetError
from calib_lib.robot import kinematics
from calib_lib.robot.robots import builtin_names, load_robot, read_calibration_conf

FACTORY_YAML = config.FACTORY_CALIBRATIONS_DIR / "ur-factory-calibrations.yaml"


def test_builtin_models_carry_published_values():
    nominal = yaml.safe_load(FACTORY_YAML.read_text())["nominal"]
    for name in ("ur3", "ur5", "ur10", "ur3e", "ur5e", "ur10e"):
        robot = load_robot(name)
        assert robot.d == tuple(nominal[name]["d"])
        assert robot.a == tuple(nominal[name]["a"])
        assert robot.alpha == tuple(nominal["alpha"])
        assert robot.tool == (0.0, 0.0, 0.0)


def test_paper_model_includes_the_reflector_in_d6():
    robot = load_robot("ur5-paper")
    assert robot.d[5] == pytest.approx(0.0823 + 0.1695, abs=1e-15)
    assert robot.a[2] == -0.392 and robot.d[3] == 0.1092 and robot.d[4] == 0.0947
    assert robot.tool == (0.0, 0.0, 0.0)
    assert set(builtin_names()) >= {"ur3", "ur5", "ur10", "ur3e", "ur5e", "ur10e", "ur5-paper"}


def test_robot_is_immutable():
    robot = load_robot("ur5")
    with pytest.raises(AttributeError):
        robot.d = (0,) * 6


def _write_robot_yaml(path, **changes):
    spec = {
        "name": "my-arm",
        "joint_names": [f"j{i}" for i in range(1, 7)],
        "dh": [
            {"d": 0.1, "a": 0.0, "alpha": math.pi / 2, "theta_offset": 0.01},
            {"d": 0.0, "a": -0.4, "alpha": 0.0},
            {"d": 0.0, "a": -0.35, "alpha": 0.0},
            {"d": 0.11, "a": 0.0, "alpha": math.pi / 2},
            {"d": 0.09, "a": 0.0, "alpha": -math.pi / 2},
            {"d": 0.08, "a": 0.0, "alpha": 0.0},
        ],
        "tool_offset_m": [0.01, -0.02, 0.15],
    }
    spec.update(changes)
    path.write_text(yaml.safe_dump(spec))
    return path


def test_robot_from_yaml(tmp_path):
    robot = load_robot(_write_robot_yaml(tmp_path / "arm.yaml"))
    assert robot.name == "my-arm"
    assert robot.a[1] == -0.4 and robot.theta_offset[0] == 0.01
    assert robot.tool == (0.01, -0.02, 0.15)
    assert robot.joint_names[5] == "j6"


@pytest.mark.parametrize(
    "change, message",
    [
        ({"dh": [{"d": 0.1}] * 10}, "up to 9 joints; this one has 10 dh rows"),
        ({"convention": "craig"}, "'convention' must be one of"),
        ({"conventon": "modified"}, "did you mean 'convention'"),
        ({"flange_d": 0.1}, "'flange_d' belongs to a modified table"),
        ({"joint_limits": [[0, 1]] * 5}, "'joint_limits' \\(rad\\) must list 6"),
        ({"joint_limits": [[1, 0]] * 6}, "joint 1: lower 1 must lie below upper 0"),
        ({"dh": [{"d": "abc"}] * 6}, "dh row 1, d: not a number"),
        ({"dh": [{"d": 0.1, "length": 2}] * 6}, "unknown keys"),
        ({"tool_offset_m": [0, 0]}, "tool_offset_m"),
        ({"joint_names": ["a", "b"]}, "joint_names"),
    ],
)
def test_bad_robot_yaml(tmp_path, change, message):
    path = _write_robot_yaml(tmp_path / "arm.yaml", **change)
    with pytest.raises(DatasetError, match=message) as err:
        load_robot(path)
    assert str(path) in str(err.value)


def test_unknown_robot_names_the_choices():
    with pytest.raises(DatasetError, match="unknown robot 'ur7'.*ur5"):
        load_robot("ur7")


def _write_conf(path, deltas):
    lines = ["[mounting]", "delta_dh_theta = [0, 0, 0, 0, 0, 0]", "", "[DH]"]
    lines.append("a = [ 0.00000, -0.42500, -0.39225, 0, 0, 0]")
    for key, values in deltas.items():
        lines.append(f"{key} = [ {', '.join(repr(v) for v in values)} ]")
    path.write_text("\n".join(lines) + "\n")
    return path


def test_factory_calibration_conf_applies_true_equals_nominal_plus_delta(tmp_path, rng):
    entry = next(
        c for c in yaml.safe_load(FACTORY_YAML.read_text())["calibrations"] if c["robot"] == "ur5"
    )
    deltas = {k: entry[k] for k in ("delta_theta", "delta_a", "delta_d", "delta_alpha")}
    conf = _write_conf(tmp_path / "calibration.conf", deltas)
    assert read_calibration_conf(conf) == deltas
    nominal = load_robot("ur5")
    calibrated = load_robot("ur5", calibration=conf)
    assert calibrated.d[1] == pytest.approx(deltas["delta_d"][1])
    assert calibrated.theta_offset[2] == pytest.approx(deltas["delta_theta"][2])
    q = rng.uniform(-math.pi, math.pi, (500, 6))
    # The huge d deltas of the parallel joints cancel: the real arm is within
    # millimetres of the nominal one, as a factory calibration should be.
    gap = np.linalg.norm(kinematics.fk(calibrated, q) - kinematics.fk(nominal, q), axis=1)
    assert 1e-4 < gap.max() < 5e-3


def test_bad_calibration_conf(tmp_path):
    conf = _write_conf(tmp_path / "calibration.conf", {"delta_theta": [0, 0, 0, 0, 0]})
    with pytest.raises(DatasetError, match="delta_theta needs 6 finite numbers"):
        read_calibration_conf(conf)
    conf = _write_conf(tmp_path / "c2.conf", {"delta_theta": [0] * 6})
    with pytest.raises(DatasetError, match="lacks delta_a, delta_alpha, delta_d"):
        read_calibration_conf(conf)


def test_a_ur_calibration_conf_is_refused_for_another_joint_count(tmp_path):
    conf = _write_conf(
        tmp_path / "calibration.conf",
        {k: [0.0] * 6 for k in ("delta_theta", "delta_a", "delta_d", "delta_alpha")},
    )
    with pytest.raises(DatasetError, match="holds 6 joints; robot 'panda' has 7"):
        load_robot("panda", calibration=conf)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"base": ((1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 2, 0), (0, 0, 0, 1))}, "not a rotation"),
        ({"base": ((1, 0, 0, 9), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1))}, "in mm"),
        ({"base": ((1, 0, 0),)}, "4x4 matrix"),
        ({"joint_limits": ((0, 1),) * 5}, "must list 6"),
        ({"joint_limits": ((0, float("nan")),) * 6}, "lower 0 must lie below upper nan"),
    ],
)
def test_robot_checks_its_base_and_limits(change, message):
    from dataclasses import replace

    with pytest.raises(ValueError, match=message):
        replace(load_robot("ur5"), **change)


def test_ur_models_keep_identity_base_and_no_limits():
    for name in ("ur3", "ur5", "ur10", "ur3e", "ur5e", "ur10e", "ur5-paper"):
        robot = load_robot(name)
        assert not robot.has_base and robot.joint_limits is None
        assert np.array_equal(robot.base_matrix(), np.eye(4))
