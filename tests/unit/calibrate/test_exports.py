"""Every export of a geometric model reproduces its FK to 1e-9 m, by independent FK code
(calibration.conf: plus 4e-12 of its longest common normal, hundreds of metres here)."""

import json
import math

import numpy as np
import pytest
import yaml
from beyond_data import general_joints, measure, true_robot
from conftest import chain_positions

from calib_lib.calibrate import export_notes, exports, models
from calib_lib.robot import kinematics
from calib_lib.robot.robots import load_robot

TOLERANCE = 1e-9  # m
# calibration.conf of nearly parallel axes: common normals hundreds of metres long, whose
# rounding (about 1e-12 of their length, depending on the processor's libm) reaches the tool
FAR_NORMAL_TOLERANCE = 4e-12  # m per m of the longest delta_d


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    """A geometric model fitted to general poses of a robot with beta errors, and its files."""
    robot, true_model = true_robot(seed=21, scale=3.0)
    samples = measure(true_model, general_joints(np.random.default_rng(22), 200))
    model = models.fit("geometric", samples, robot)
    folder = tmp_path_factory.mktemp("exports")
    files = exports.write_all(model, folder, export_notes.export_notes(model))
    return model, files, general_joints(np.random.default_rng(23), 500)


def rotation(axis, angle):
    c, s = math.cos(angle), math.sin(angle)
    m = {"x": [[1, 0, 0], [0, c, -s], [0, s, c]], "y": [[c, 0, s], [0, 1, 0], [-s, 0, c]]}
    m["z"] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    out = np.eye(4)
    out[:3, :3] = m[axis]
    return out


def test_json_export_has_values_and_uncertainties(fitted):
    model, files, q = fitted
    spec = json.loads(files["parameters.json"].read_text())
    params = spec["parameters"]
    assert params["a2"]["identified"] and params["a2"]["std_error"] > 0
    assert params["a2"]["unit"] == "m" and params["beta2"]["unit"] == "rad"
    assert not params["theta6"]["identified"] and "fixed_because" in params["theta6"]
    chain = np.array([params[n]["value"] for n in kinematics.param_names()])
    frame = spec["tracker_from_base"]
    positions = kinematics.fk_params(q, chain) @ np.array(frame["R"]).T + frame["t_m"]
    assert np.abs(positions - model.predict(q)).max() < TOLERANCE
    np.testing.assert_allclose(spec["tool_point_m"], chain[-3:])


def test_ur_deltas_reproduce_the_fk_through_calibration_conf(fitted):
    """calibration.conf read back by robots.load_robot; the plain DH FK of the test suite."""
    model, files, q = fitted
    deltas = json.loads(files["ur_deltas.json"].read_text())
    robot = load_robot("ur5", calibration=files["calibration.conf"])
    positions = chain_positions(
        robot.d, robot.a, robot.alpha, robot.theta_offset, deltas["tool_point_m"], q
    )
    frame = deltas["tracker_from_base"]
    positions = positions @ np.array(frame["R"]).T + frame["t_m"]
    tolerance = TOLERANCE + FAR_NORMAL_TOLERANCE * np.abs(deltas["delta_d"]).max()
    assert np.abs(positions - model.predict(q)).max() < tolerance
    # nearly parallel joints 2-3-4: the common normals run far away, as in UR's own files
    assert abs(deltas["delta_d"][1]) > 1.0 and abs(deltas["delta_d"][2]) > 1.0
    assert abs(deltas["delta_d"][0]) < 1e-3 and abs(deltas["delta_a"][0]) < 1e-3


def test_ros_kinematics_yaml_reproduces_the_fk(fitted):
    model, files, q = fitted
    spec = yaml.safe_load(files["kinematics.yaml"].read_text())
    links = ("shoulder", "upper_arm", "forearm", "wrist_1", "wrist_2", "wrist_3")
    assert set(spec["kinematics"]) == {*links, "hash"}
    extra = spec["calib_lib"]
    positions = np.empty((len(q), 3))
    for k, joints in enumerate(q):
        chain = np.eye(4)
        for name, angle in zip(links, joints, strict=True):
            e = spec["kinematics"][name]
            origin = rotation("z", e["yaw"]) @ rotation("y", e["pitch"]) @ rotation("x", e["roll"])
            origin[:3, 3] = (e["x"], e["y"], e["z"])
            chain = chain @ origin @ rotation("z", angle)
        positions[k] = (chain @ np.append(extra["tool_point_in_wrist_3_m"], 1.0))[:3]
    frame = extra["tracker_from_base"]
    positions = positions @ np.array(frame["R"]).T + frame["t_m"]
    assert np.abs(positions - model.predict(q)).max() < TOLERANCE


def test_exports_of_the_nominal_robot_are_the_nominal_values():
    """Exactly parallel axes (beta = 0): zero deltas; ur_description's published UR5 values."""
    robot, true_model = true_robot(seed=24, scale=0.0)
    true_model = type(true_model)(robot, true_model.params, np.eye(3), np.zeros(3))
    samples = measure(true_model, general_joints(np.random.default_rng(25), 50), noise=0.0)
    model = models.fit("geometric", samples, robot)
    deltas = exports.ur_deltas(model)
    for key in ("delta_theta", "delta_a", "delta_d", "delta_alpha"):
        assert np.abs(deltas[key]).max() < 1e-9, key
    kin = exports.ros_kinematics(model)["kinematics"]
    assert kin["shoulder"]["z"] == pytest.approx(0.089159, abs=1e-9)
    assert kin["upper_arm"]["roll"] == pytest.approx(math.pi / 2, abs=1e-9)
    assert kin["forearm"]["x"] == pytest.approx(-0.425, abs=1e-9)
    assert kin["wrist_1"]["z"] == pytest.approx(0.10915, abs=1e-9)
    q = general_joints(np.random.default_rng(26), 100)
    assert np.abs(exports.fk_from_deltas(robot, deltas, q) - model.predict(q)).max() < TOLERANCE


def test_exports_say_what_they_lose_against_the_recommended_model_held_out():
    """Issue 30, point 2: the numbers of the UR10 report (geometric 445, auto 122 um)."""
    holdout = {"geometric": {"mean3d_um": 445.0}, "auto": {"mean3d_um": 122.0}}
    extra = ["joint-periodic", "kernel residual"]
    note = export_notes.holdout_note("geometric", holdout, "auto", extra)
    assert note == (
        "these files hold the geometric model (held-out mean 3D error 445.0 um); the "
        "recommended model, auto, holds out 122.0 um: these files lose 323.0 um (3.6 times its "
        "error); its joint-periodic, kernel residual terms cannot be written into a controller's "
        "kinematics: calib compensate models/auto.json applies them to targets"
    )
    same = export_notes.holdout_note(
        "geometric", holdout | {"geometric": {"mean3d_um": 99.0}}, "geometric"
    )
    assert same.endswith("(held-out mean 3D error 99.0 um), the recommended model")
    assert export_notes.holdout_note("geometric", None) == "these files hold the geometric model"


def test_controller_files_flag_deltas_of_kilometres_and_angles_of_degrees():
    deltas = {
        "delta_d": [0.0, 2863.0, -2789.0, -74.0, 1e-4, 0.0],
        "delta_a": [1e-4, 0.04, 2e-4, 0.0, 0.0, 0.0],
        "delta_theta": [0.0, 0.58, -0.05, 0.0, 0.0, 0.0],
        "delta_alpha": [0.0, 0.0, 0.0, -0.1, 0.0, 0.0],
    }
    flags = export_notes.controller_flags(deltas)
    assert flags == [
        "delta_d[2] = 2863 m",
        "delta_d[3] = -2789 m",
        "delta_theta[2] = 0.58 rad (33.2 deg)",
        "delta_alpha[4] = -0.1 rad (-5.7 deg)",
    ]
    small = {key: [0.01 * v for v in values] for key, values in deltas.items()}
    assert export_notes.controller_flags(small) == [] and export_notes.flags_note([]) == ""


def test_every_export_says_its_model_and_the_dh_files_their_warning(fitted, tmp_path, monkeypatch):
    """The fitted model's file is plausible (its parallel joints' net turn is small); with
    limits of 1 um and 1 urad every delta is flagged, and the warning reaches the files."""
    model, _, _ = fitted
    deltas = exports.ur_deltas(model)
    assert export_notes.export_notes(model)[1] == ""
    monkeypatch.setattr(export_notes, "MAX_CONF_LENGTH_M", 1e-6)
    monkeypatch.setattr(export_notes, "MAX_CONF_ANGLE_RAD", 1e-6)
    held, warning = export_notes.export_notes(
        model, "geometric", {"geometric": {"mean3d_um": 20.0}}
    )
    assert warning.startswith("WARNING: implausible values for a controller file: ")
    flags = export_notes.controller_flags(deltas, model.robot)
    assert "delta_theta[2-4] sum" in warning and all(flag in warning for flag in flags)
    files = exports.write_all(model, tmp_path, (held, warning))
    conf = files["calibration.conf"].read_text()
    assert (
        "  # WARNING: implausible values" in conf and "  # these files hold the geometric" in conf
    )
    assert json.loads(files["ur_deltas.json"].read_text())["export"] == [held, warning]
    assert json.loads(files["parameters.json"].read_text())["export"] == [held]
    kinematics_yaml = files["kinematics.yaml"].read_text()
    assert kinematics_yaml.startswith("# these files hold the geometric model")
    assert "WARNING" not in kinematics_yaml and yaml.safe_load(kinematics_yaml)["kinematics"]
    # the comments change nothing that the controller reads
    robot = load_robot("ur5", calibration=files["calibration.conf"])
    np.testing.assert_allclose(robot.d, np.array(load_robot("ur5").d) + deltas["delta_d"])


def test_the_last_dh_frame_keeps_the_nominal_twist_of_a_turned_flange():
    """KR 6 R900: alpha_6 = pi in its nominal table. The last frame keeps it, so the file has no
    delta of 180 degrees there (flagged before), and the FK is still the model's."""
    robot, true_model = true_robot(seed=24, scale=3.0, name="kr6-r900")
    samples = measure(true_model, general_joints(np.random.default_rng(25), 200))
    model = models.fit("geometric", samples, robot)
    deltas = exports.ur_deltas(model)
    assert deltas["delta_alpha"][-1] == 0.0 and deltas["delta_a"][-1] == 0.0
    assert not [f for f in export_notes.controller_flags(deltas) if f.startswith("delta_alpha[6]")]
    q = general_joints(np.random.default_rng(26), 300)
    positions = exports.fk_from_deltas(robot, deltas, q)
    tolerance = TOLERANCE + FAR_NORMAL_TOLERANCE * np.abs(deltas["delta_d"]).max()
    assert np.abs(positions - model.predict(q)).max() < tolerance


def test_the_exports_of_a_hybrid_model_say_they_hold_its_chain_only(fitted):
    model, _, _ = fitted
    samples = measure(
        true_robot(seed=21, scale=3.0)[1], general_joints(np.random.default_rng(27), 80)
    )
    hybrid = models.fit("hybrid", samples, model.robot)
    held, _ = export_notes.export_notes(hybrid)
    assert held == (
        "these files hold the hybrid model; they hold its joint chain, not its kernel residual "
        "terms: calib compensate with its model file applies them"
    )
    assert export_notes.export_notes(model)[0] == "these files hold the geometric model"


def test_urs_own_factory_files_are_not_flagged_their_parallel_joints_judged_by_the_sum():
    """UR's factory calibration.conf files (data/reference) carry delta_theta of about 1 rad
    and delta_d of hundreds of metres on the parallel joints 2-4, summing to 1e-4 rad and
    mm: not flagged for their robot; a net turn of those joints of 6 degrees is."""
    from calib_lib import config

    path = config.FACTORY_CALIBRATIONS_DIR / "ur-factory-calibrations.yaml"
    entries = yaml.safe_load(path.read_text())["calibrations"]
    assert len(entries) >= 3
    for entry in entries:
        robot = load_robot(entry["robot"])
        deltas = {k: entry[k] for k in ("delta_theta", "delta_a", "delta_d", "delta_alpha")}
        assert max(abs(v) for v in deltas["delta_theta"]) > 0.5  # each alone: over 5 degrees
        assert export_notes.controller_flags(deltas, robot) == []
    assert export_notes.parallel_runs(load_robot("ur5")) == [(2, 3, 4)]
    turned = dict(deltas, delta_theta=[0.0, 1.0, -0.9, 0.0052, 0.0, 0.0])
    assert export_notes.controller_flags(turned, load_robot("ur5")) == [
        "delta_theta[2-4] sum = 0.1052 rad (6.0 deg)"
    ]
