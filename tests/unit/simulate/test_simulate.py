"""The simulator: the paper scenario's figures, streams, truth, files and the CLI."""

import hashlib
import math

import numpy as np
import pytest
import yaml

from calib_lib import config
from calib_lib.errors import DatasetError, UsageError
from calib_lib.files import MARKER
from calib_lib.io import load_dataset
from calib_lib.io.truth import HEADER, read_truth, truth_path
from calib_lib.robot import kinematics
from calib_lib.robot.geometry import kabsch
from calib_lib.simulate import (
    JOINT_FILES,
    SCENARIOS,
    TRACKER_FILES,
    scenario_config,
    simulate,
    static_mask,
    streams,
    truth,
    write_recording,
)
from calib_lib.simulate import program as programs
from calib_lib.workbook.cli import main

PAPER_MAE_UM = np.array([94.6, 67.9, 53.3])  # Table 3, uncalibrated


@pytest.fixture(scope="module")
def paper():
    return simulate("paper", seed=0)


@pytest.fixture(scope="module")
def quick():
    return simulate("quick", seed=1, drift_ppm=40.0, offset_s=-1.25)


def registered_residual(nominal, measured):
    rot, t = kabsch(nominal, measured)
    return measured - (nominal @ rot.T + t)


# --- the paper scenario ------------------------------------------------------


def test_paper_seed0_meets_the_papers_figures(paper):
    assert 5950 <= len(paper.tracker_t) <= 6050
    assert len(paper.program.waypoints) == 38
    assert paper.program.duration == pytest.approx(600.0, abs=1e-6)
    static = paper.static_mask()
    assert 170 <= static.sum() <= 250
    # nominal model (ur5 + tool of dataset.yaml) on the readings, best rigid registration
    nominal = kinematics.fk(paper.robot, paper.tracker_q[static])
    mae_um = np.mean(np.abs(registered_residual(nominal, paper.tracker_xyz[static])), axis=0) * 1e6
    np.testing.assert_array_less(np.abs(mae_um - PAPER_MAE_UM), 0.3 * PAPER_MAE_UM)
    assert abs(mae_um.mean() - 71.9) < 0.3 * 71.9


def test_paper_true_model_leaves_only_noise_and_repeatability(paper):
    """The true model's MAE per axis is that of a normal error with the repeatability and
    tracker sigmas in quadrature: sqrt(2 / pi) sigma (38 visits: within 20 %)."""
    static = paper.static_mask()
    true = kinematics.fk_params(paper.tracker_q[static], paper.true_params)
    mae_um = np.mean(np.abs(registered_residual(true, paper.tracker_xyz[static])), axis=0) * 1e6
    distance = np.linalg.norm(paper.tracker_p_base[static] - paper.tracker_head, axis=1)
    tracker = streams.tracker_sigma(distance, "mpe")
    sigma = np.sqrt(np.mean(tracker**2) + paper.config.repeatability**2)
    np.testing.assert_allclose(mae_um, math.sqrt(2 / math.pi) * sigma * 1e6, rtol=0.2)


def test_paper_realism_has_the_data_sheets_sizes(paper):
    """UR5 +-0.1 mm read as ISO 9283 RP: the per-axis sigma whose RP (mean + 3 std of the
    3D distance to the barycentre) is 0.1 mm, checked on 200000 normal draws."""
    spread = paper.config.repeatability * np.random.default_rng(0).standard_normal((200000, 3))
    distance = np.linalg.norm(spread, axis=1)
    assert distance.mean() + 3 * distance.std() == pytest.approx(0.1e-3, rel=0.005)
    assert streams.tracker_sigma(3.0, paper.config.noise) == pytest.approx(16.5e-6)  # AT960
    assert (paper.config.thermal, paper.config.lost_motion) == (0.0, 0.0)


def test_paper_setup(paper):
    cfg = paper.config
    assert (cfg.tracker_frame, cfg.noise, cfg.geometry) == ("aligned", "mpe", "paper")
    # aligned: tracker axes are the robot's up to a small residual
    assert np.abs(paper.tracker_rotation - np.eye(3)).max() < 1e-3
    distance = np.linalg.norm(paper.tracker_head[:2])
    assert 2.0 <= distance <= 4.0
    assert paper.robot.name == "ur5" and paper.robot.tool == (0.0, 0.0, 0.1695)


# --- program -------------------------------------------------------------------


def test_waypoints_are_tool_down_and_reachable(paper):
    prog = paper.program
    poses = kinematics.pose(paper.robot, prog.waypoint_q)
    np.testing.assert_allclose(
        poses[:, :3, :3], np.broadcast_to(np.diag([1.0, -1, -1]), (38, 3, 3)), atol=1e-12
    )
    np.testing.assert_allclose(poses[:, :3, 3], prog.waypoints, atol=1e-12)
    radius = np.hypot(prog.waypoints[:, 0], prog.waypoints[:, 1])
    assert radius.min() >= 0.35 and radius.max() <= 0.65
    assert prog.waypoints[:, 2].min() >= 0.1 and prog.waypoints[:, 2].max() <= 0.5


def test_moves_are_linear_with_trapezoidal_speed(paper):
    prog = paper.program
    k = 5
    tau = np.linspace(prog.dwell_end[k], prog.dwell_start[k + 1], 2001)
    p = prog.position(tau)
    a, b = prog.waypoints[k], prog.waypoints[k + 1]
    u = (p - a) @ (b - a) / np.dot(b - a, b - a)
    np.testing.assert_allclose(p, a + u[:, None] * (b - a), atol=1e-12)  # on the line
    assert np.all(np.diff(u) >= 0) and u[0] == 0 and u[-1] == pytest.approx(1)
    v = prog.speed_at(tau)
    assert v.max() == pytest.approx(prog.speed)
    ramp = prog.speed / prog.accel
    np.testing.assert_allclose(
        v[tau - tau[0] < ramp], prog.accel * (tau - tau[0])[tau - tau[0] < ramp], atol=1e-12
    )
    # commanded joints reproduce the path in the nominal model
    q = prog.joints(tau)
    np.testing.assert_allclose(kinematics.fk(paper.robot, q), p, atol=1e-10)
    assert np.abs(np.diff(q, axis=0)).max() < 0.01


def test_cruise_speed_fills_the_duration():
    lengths = np.array([0.3, 0.5, 0.01])
    v = programs.cruise_speed(lengths, 40.0, 0.8)
    assert programs.move_time(lengths, v, 0.8).sum() == pytest.approx(40.0, abs=1e-9)
    with pytest.raises(ValueError, match="too short"):
        programs.cruise_speed(lengths, 1.0, 0.8)


# --- streams ---------------------------------------------------------------


def test_joint_stream_rate_jitter_and_noise(paper):
    dt = np.diff(paper.joint_t)
    assert np.all(dt > 0)
    assert dt.mean() == pytest.approx(0.008, abs=2e-5)
    assert 0.0007 < dt.std() < 0.0013
    assert 74000 < len(paper.joint_t) < 76500
    noise = paper.joint_q - paper.joint_q_true
    assert noise.std() == pytest.approx(paper.config.encoder_noise, rel=0.05)
    assert np.abs(np.diff(paper.joint_q_true, axis=0)).max() < 0.01  # smooth, one IK branch


def test_tracker_stream_10hz_on_its_clock(paper):
    dt = np.diff(paper.tracker_t)
    np.testing.assert_allclose(dt, 0.1, atol=1e-6)
    np.testing.assert_allclose(paper.tracker_t * 1e3, np.round(paper.tracker_t * 1e3), atol=1e-3)
    t0 = paper.config.robot_t0
    assert t0 <= paper.tracker_robot_t[0] < t0 + 0.1
    assert paper.joint_t[0] < paper.tracker_robot_t[0]
    assert paper.tracker_robot_t[-1] < paper.joint_t[-1]


def test_tracker_positions_are_truth_in_tracker_frame_plus_noise(paper):
    expected = paper.tracker_p_base @ paper.tracker_rotation.T + paper.tracker_translation
    error = paper.tracker_xyz - expected
    distance = np.linalg.norm(paper.tracker_p_base - paper.tracker_head, axis=1)
    z = error / (7.5e-6 + 3e-6 * distance)[:, None]  # mpe: 1 sigma = half of 15 um + 6 um/m
    assert z.std() == pytest.approx(1.0, abs=0.05)
    assert abs(z.mean()) < 0.05


def test_static_samples_lie_in_the_dwells(paper):
    static = static_mask(paper)
    np.testing.assert_array_equal(static, paper.tracker_speed < 0.002)
    dwell = paper.dwell_times
    t = paper.tracker_robot_t[static]
    inside = ((t[:, None] >= dwell[:, 0] - 0.01) & (t[:, None] <= dwell[:, 1] + 0.01)).any(1)
    assert inside.all()
    moving = paper.tracker_speed[~static]
    assert np.median(moving) == pytest.approx(paper.program.speed, rel=0.01)


def test_clock_convention_in_truth_yaml(quick, tmp_path):
    write_recording(quick, tmp_path)
    spec = read_truth(tmp_path / quick.name).spec
    clock = spec["clock"]
    assert clock["offset_s"] == -1.25 and clock["drift_ppm"] == 40.0
    assert clock["t_ref_s"] == quick.joint_t[0]
    mapped = (
        quick.tracker_robot_t
        + clock["offset_s"]
        + clock["drift_ppm"] * 1e-6 * (quick.tracker_robot_t - clock["t_ref_s"])
    )
    np.testing.assert_allclose(mapped, quick.tracker_t, atol=1e-6, rtol=0)
    program = spec["program"]
    start = np.array(program["dwell_start_robot_s"])
    np.testing.assert_allclose(quick.to_tracker_time(start), program["dwell_start_tracker_s"])
    np.testing.assert_allclose(
        quick.to_robot_time(quick.to_tracker_time(start)), start, rtol=0, atol=1e-6
    )
    assert len(start) == len(program["dwell_end_robot_s"]) == 10
    assert spec["counts"]["static_samples"] == quick.static_count()
    assert spec["robot"]["param_names"] == kinematics.param_names()
    np.testing.assert_array_equal(spec["robot"]["true_params"], quick.true_params)
    assert len(spec["robot"]["true_dh"]) == 6
    rot = np.array(spec["tracker"]["tracker_from_base"]["R"])
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)


def test_dropouts_are_bursts_and_outliers_are_gross():
    rec = simulate("quick", seed=2, dropout=0.1, outliers=0.02)
    n = round(rec.config.duration * rec.config.tracker_rate)
    assert len(rec.tracker_t) == n - round(0.1 * n)
    gaps = np.diff(rec.tracker_t)
    assert np.all(gaps[gaps > 0.15] >= 0.5)  # breaks of at least 5 samples
    assert len(rec.dropped) == np.count_nonzero(gaps > 0.15)
    assert rec.tracker_outlier.sum() == round(0.02 * len(rec.tracker_t))
    clean = rec.tracker_p_base @ rec.tracker_rotation.T + rec.tracker_translation
    miss = np.linalg.norm(rec.tracker_xyz - clean, axis=1)
    assert np.all((miss[rec.tracker_outlier] > 0.45e-3) & (miss[rec.tracker_outlier] < 5.1e-3))
    assert np.all(miss[~rec.tracker_outlier] < 1e-4)


def test_noise_models():
    np.testing.assert_allclose(streams.tracker_sigma(3.0, "typical"), 9e-6)
    np.testing.assert_allclose(streams.tracker_sigma(3.0, "mpe"), 16.5e-6)
    with pytest.raises(ValueError, match="noise"):
        streams.tracker_sigma(3.0, "best")


def test_clock_maps_invert():
    t = np.array([100.0, 150.0, 700.0])
    tr = streams.clock_to_tracker(t, 2.5, -30.0, 100.0)
    np.testing.assert_allclose(tr, t + 2.5 - 30e-6 * (t - 100.0))
    np.testing.assert_allclose(streams.clock_to_robot(tr, 2.5, -30.0, 100.0), t)


def test_arbitrary_frame_is_a_proper_rotation():
    head, rot, trans = streams.tracker_setup(np.random.default_rng(3), "arbitrary", 0.0)
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(rot) == pytest.approx(1.0)
    np.testing.assert_allclose(rot @ head + trans, 0.0, atol=1e-12)  # origin at the head
    assert 2.0 <= np.hypot(*head[:2]) <= 4.0


# --- true robot ---------------------------------------------------------------


def test_geometries_and_effects():
    q = np.array([[0.3, -1.2, -1.4, -1.6, 1.57, 0.2]])
    assert scenario_config("paper").geometry == "paper"
    nominal = simulate("quick", seed=0, geometry="nominal")
    np.testing.assert_array_equal(nominal.true_params, nominal.nominal_params)
    # compliance lowers the tool under gravity; thermal growth scales lengths
    rec = simulate("quick", seed=0)
    deflection = truth.compliance_deflection(rec.robot, q, 2e5)
    assert np.count_nonzero(deflection[0]) == 2
    z = kinematics.fk(rec.robot, q)[0, 2]
    assert kinematics.fk(rec.robot, q + deflection)[0, 2] < z
    np.testing.assert_array_equal(truth.compliance_deflection(rec.robot, q, 0.0), 0.0)
    strain = truth.thermal_strain(np.array([0.0, 900.0, 1e6]), 2.0)
    np.testing.assert_allclose(strain, 2 * 23e-6 * np.array([0, 1 - math.exp(-1), 1]))


def test_lost_motion_offsets_follow_the_approach_direction():
    """A hand-made program: joint 1 goes up, up, down; joint 2 stays still after the start."""
    q = np.zeros((4, 6))
    q[:, 0] = [0.0, 0.5, 0.9, 0.1]
    q[1:, 1] = 0.3
    offsets = truth.lost_motion_offsets(q, 2e-4, first_sign=-np.ones(6))
    np.testing.assert_array_equal(offsets[:, 0], [1e-4, -1e-4, -1e-4, 1e-4])
    np.testing.assert_array_equal(offsets[:, 1], [1e-4, -1e-4, -1e-4, -1e-4])  # keeps its side
    np.testing.assert_array_equal(offsets[:, 2], [1e-4] * 4)  # never moves: the first side


def test_lost_motion_moves_the_static_tool_by_the_visit_offsets():
    """At each dwell the true tool is fk(reading + the visit's offset) plus its repeatability."""
    rec = simulate("quick", seed=2, lost_motion=1e-3, repeatability=0.0)
    moves = np.sign(np.diff(rec.program.waypoint_q, axis=0))
    moved = moves != 0  # joint 5 stays at pi/2 in a tool-down program
    np.testing.assert_array_equal(rec.lost_motion_offsets[1:][moved], -0.5e-3 * moves[moved])
    static = rec.static_mask()
    visit = np.abs(rec.tracker_q[static][:, None] - rec.program.waypoint_q).sum(2).argmin(1)
    q_true = rec.tracker_q[static] + rec.lost_motion_offsets[visit]
    p = kinematics.fk_params(q_true, rec.true_params)
    np.testing.assert_allclose(rec.tracker_p_base[static], p, atol=2e-7)
    shift = np.linalg.norm(p - kinematics.fk_params(rec.tracker_q[static], rec.true_params), axis=1)
    assert shift.min() > 1e-4  # 1 mrad of lost motion moves the tool by 0.1 mm or more


def test_factory_geometry_comes_from_the_reference_yaml():
    deltas, source = truth.factory_deltas("ur5")
    names = kinematics.param_names()
    assert deltas[names.index("d2")] == pytest.approx(278.244144925623573)
    assert "ur_modern_driver" in source
    rec = simulate("factory", seed=0, waypoints=6, duration=60.0)
    static = rec.static_mask()
    nominal = kinematics.fk(rec.robot, rec.tracker_q[static])
    true = kinematics.fk_params(rec.tracker_q[static], rec.true_params)
    assert np.abs(true - nominal).max() > 1e-3  # millimetre errors vs nominal
    assert np.abs(registered_residual(true, rec.tracker_xyz[static])).max() < 1e-4


def test_factory_without_reference_yaml_raises_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.setattr(config, "FACTORY_CALIBRATIONS_DIR", tmp_path)
    with pytest.raises(DatasetError, match="ur-factory-calibrations.yaml.*factory"):
        simulate("factory", seed=0, waypoints=4, duration=30.0)


def test_settings_are_checked():
    with pytest.raises(ValueError, match="unknown scenario"):
        simulate("lab")
    with pytest.raises(ValueError, match="unknown simulation setting 'noize'"):
        simulate("quick", noize="mpe")
    with pytest.raises(ValueError, match="tracker_frame"):
        simulate("quick", tracker_frame="rotated")
    with pytest.raises(ValueError, match="too short"):
        simulate("quick", duration=5.0)


# --- files -----------------------------------------------------------------------


def _hashes(folder):
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def test_same_seed_same_bytes(tmp_path):
    for run in ("a", "b"):
        rec = simulate("quick", seed=7, dropout=0.05, outliers=0.01, drift_ppm=12.0)
        for fmt in JOINT_FILES:
            write_recording(
                rec,
                tmp_path / run / fmt,
                joints_format=fmt,
                tracker_format="sa" if fmt == "rtde" else "csv",
            )
    first, second = _hashes(tmp_path / "a"), _hashes(tmp_path / "b")
    assert first == second and len(first) >= 13
    other = simulate("quick", seed=8)
    write_recording(other, tmp_path / "c")
    assert (
        _hashes(tmp_path / "c")["sim-quick-seed8/tracker.csv"]
        != first["csv/sim-quick-seed7/tracker.csv"]
    )


@pytest.fixture(scope="module")
def short():
    return simulate("quick", seed=4, waypoints=5, duration=30.0, offset_s=0.75)


@pytest.mark.parametrize("joints_format", list(JOINT_FILES))
@pytest.mark.parametrize("tracker_format", list(TRACKER_FILES))
def test_every_format_round_trips(short, tmp_path, joints_format, tracker_format):
    folder = write_recording(short, tmp_path, joints_format, tracker_format)
    assert folder == tmp_path / short.name
    assert truth_path(folder) == tmp_path / f"{short.name}.truth.yaml"
    assert sorted(p.name for p in tmp_path.iterdir()) == [short.name, f"{short.name}.truth.yaml"]
    ds = load_dataset(folder)
    assert ds.name == short.name and ds.kind == "timeseries" and ds.source == "simulated"
    assert ds.robot.name == "ur5" and ds.robot.tool == (0.0, 0.0, 0.1695)
    # time precision: float64 at 1.7e9 s (2.4e-7 s); bags store ns, SA ms stamps (on the grid)
    np.testing.assert_allclose(ds.joints.t, short.joint_t, rtol=0, atol=5e-7)
    np.testing.assert_allclose(ds.joints.q, short.joint_q, rtol=0, atol=1e-15)
    np.testing.assert_allclose(ds.tracker.t, short.tracker_t, rtol=0, atol=5e-7)
    np.testing.assert_allclose(ds.tracker.xyz, short.tracker_xyz, rtol=0, atol=1e-15)


def test_units_round_trip(short, tmp_path):
    folder = write_recording(short, tmp_path, angle_unit="deg", length_unit="m")
    ds = load_dataset(folder)
    np.testing.assert_allclose(ds.joints.q, short.joint_q, rtol=0, atol=1e-14)
    np.testing.assert_allclose(ds.tracker.xyz, short.tracker_xyz, rtol=0, atol=1e-15)


def test_existing_output_is_kept_unless_overwrite(short, tmp_path):
    write_recording(short, tmp_path)
    with pytest.raises(FileExistsError):
        write_recording(short, tmp_path, joints_format="rtde")
    write_recording(short, tmp_path, joints_format="rtde", overwrite=True)
    names = sorted(p.name for p in (tmp_path / short.name).iterdir())
    assert names == [MARKER, "dataset.yaml", "joints.txt", "tracker.csv"]
    assert sorted(p.name for p in tmp_path.iterdir()) == [short.name, f"{short.name}.truth.yaml"]


def test_overwrite_replaces_only_a_truth_file_of_the_simulator(short, tmp_path):
    write_recording(short, tmp_path)
    truth = tmp_path / f"{short.name}.truth.yaml"
    truth.write_text(truth.read_text().removeprefix(HEADER))  # as written before the header
    write_recording(short, tmp_path, overwrite=True)
    assert truth.read_text().startswith(HEADER)
    truth.write_text("clock: my own notes\n")
    with pytest.raises(UsageError, match="not a truth file of calib simulate"):
        write_recording(short, tmp_path, overwrite=True)
    assert truth.read_text() == "clock: my own notes\n"


def test_overwrite_never_replaces_a_folder_it_did_not_write(short, tmp_path):
    mine = tmp_path / short.name
    mine.mkdir()
    (mine / "notes.txt").write_text("measured by hand\n")
    with pytest.raises(FileExistsError, match="no .calib-output marker"):
        write_recording(short, tmp_path, overwrite=True)
    assert [p.name for p in mine.iterdir()] == ["notes.txt"]
    assert [p.name for p in tmp_path.iterdir()] == [short.name]


def test_cli_choices_match_the_simulator():
    from calib_lib.workbook.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    options = {a.dest: a.choices for a in sub.choices["simulate"]._actions}
    assert options["scenario"] == list(SCENARIOS)
    assert options["joints_format"] == list(JOINT_FILES)
    assert options["tracker_format"] == list(TRACKER_FILES)
    assert options["geometry"] == list(truth.GEOMETRIES)
    assert options["noise"] == list(streams.NOISE_MODELS)
    assert options["tracker_frame"] == list(streams.TRACKER_FRAMES)


def test_cli_simulate(tmp_path, capsys):
    args = [
        "simulate",
        "--scenario",
        "quick",
        "--seed",
        "3",
        "--out",
        str(tmp_path),
        "--waypoints",
        "4",
        "--duration",
        "30",
        "--joints-format",
        "rosbag2",
        "--tracker-format",
        "sa",
        "--drift-ppm",
        "25",
        "--offset",
        "1.5",
        "--dropout",
        "0.05",
        "--noise",
        "mpe",
        "--compliance",
        "--name",
        "cli-run",
    ]
    assert main(args) == 0
    assert "cli-run" in capsys.readouterr().out
    ds = load_dataset(tmp_path / "cli-run")
    assert ds.spec["joints"]["format"] == "rosbag2"
    spec = yaml.safe_load((tmp_path / "cli-run.truth.yaml").read_text())
    assert spec["clock"]["drift_ppm"] == 25.0 and spec["clock"]["offset_s"] == 1.5
    assert spec["settings"]["compliance"] == 2e5 and spec["noise"]["tracker_model"] == "mpe"
    assert main(args) == 2  # exists
    assert "exists" in capsys.readouterr().err
