"""Synchronisation and static points on simulated recordings, truth from truth.yaml."""

import dataclasses
import hashlib
import json
import re

import numpy as np
import pytest
import yaml
from clock_truth import CLOCK_S, assert_clock
from scipy import special

from calib_lib import io, sync
from calib_lib.errors import UsageError
from calib_lib.io.truth import read_truth
from calib_lib.robot import kinematics
from calib_lib.robot.robots import load_robot
from calib_lib.simulate import simulate, write_recording
from calib_lib.workbook.cli import main

UR5 = load_robot("ur5")  # the nominal robot of the noise-free streams below


def _recorded(
    tmp_path, scenario="paper", seed=0, joints_format="csv", tracker_format="csv", **overrides
):
    """(recording, dataset read from disk, truth.yaml clock) of one simulated run."""
    rec = simulate(scenario, seed=seed, **overrides)
    folder = write_recording(
        rec, tmp_path, joints_format=joints_format, tracker_format=tracker_format
    )
    truth = read_truth(folder).spec["clock"]
    return rec, io.load_dataset(folder), truth


def _along_x(speed_m_s, t):
    """Positions (N, 3) m of a tool moving along x at speed_m_s from 0 at t = 0 (s)."""
    return np.column_stack([speed_m_s * t, np.zeros_like(t), np.zeros_like(t)])


def _true_rule_count(rec):
    """Static count by the documented rule (below 2 mm/s, runs of 3 samples or more, no
    trimming) on the simulator's true tool speed."""
    static, _ = sync.static_runs(rec.tracker_t, rec.tracker_speed, 2e-3, trim=0, min_run=3)
    return int(static.sum())


@pytest.mark.parametrize(
    "seed, offset_s, drift_ppm",
    [
        (1, -60.0, 50.0),
        (2, 59.7, -50.0),
        (3, 0.35, 25.0),
        (4, -12.3456, 0.0),
    ],
)
def test_clock_offset_and_drift_recovered(tmp_path, seed, offset_s, drift_ppm):
    rec, data, truth = _recorded(
        tmp_path, seed=seed, offset_s=offset_s, drift_ppm=drift_ppm, dropout=0.05
    )
    assert len(data.tracker.t) < 0.96 * 6000  # 5% of the tracker samples lost in bursts
    result = sync.synchronize(data.joints, data.tracker, data.robot)
    assert_clock(result, rec, truth)
    assert result.clock.peak_ratio > 1.5
    assert abs(result.counts["static"] - _true_rule_count(rec)) <= 0.1 * _true_rule_count(rec)


def test_clock_map_and_its_inverse_in_closed_form():
    """tracker = robot + offset + drift (robot - t_ref), and its inverse, written out here."""
    empty = np.array([])
    clock = sync.ClockFit(12.5, 100.0, 1000.0, 2.0, empty, empty, empty, empty)
    robot = np.array([1000.0, 1300.0, 1600.0])
    expected = robot + 12.5 + 100e-6 * (robot - 1000.0)
    np.testing.assert_allclose(clock.tracker_time(robot), expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(clock.robot_time(expected), robot, rtol=0, atol=1e-9)
    # 600 s after t_ref the drift alone is 60 ms: a sign error in either map shows
    assert clock.tracker_time(1600.0) - clock.tracker_time(1000.0) == pytest.approx(600.06)


def test_static_angles_under_drift_are_the_true_angles(tmp_path):
    """100 ppm over ten minutes: joints resampled at the robot time the clock maps to."""
    rec, data, truth = _recorded(tmp_path, seed=9, drift_ppm=100.0, offset_s=-3.0)
    result = sync.synchronize(data.joints, data.tracker, data.robot)
    assert_clock(result, rec, truth)
    assert np.abs(result.q - rec.tracker_q[result.static]).max() < 1e-4


def test_paper_scenario_defaults(tmp_path):
    rec, data, truth = _recorded(tmp_path)
    result = sync.synchronize(data.joints, data.tracker, data.robot)
    assert abs(result.clock.offset_s - truth["offset_s"]) < 0.15e-3  # docs/pipeline.md's claim
    assert_clock(result, rec, truth)
    assert result.counts["static"] == 203  # as in tests/data/expected/
    assert abs(result.counts["static"] - _true_rule_count(rec)) <= 0.1 * _true_rule_count(rec)
    assert result.groups == 38  # one group per waypoint dwell
    assert result.counts["matched"] == 6000 and result.counts["dropped"] == 0
    # the static samples are the ones the simulator knows to be (nearly) at rest
    assert np.mean(rec.tracker_speed[result.static] < 2e-3) > 0.97
    # joints resampled at the tracker times are the true angles there
    assert np.abs(result.q - rec.tracker_q[result.static]).max() < 1e-4


@pytest.mark.parametrize(
    "joints_format, tracker_format, seed, overrides",
    [
        ("rtde", "csv", 5, {"waypoints": 12}),
        ("rosbag1", "sa", 6, {"offset_s": 20.0, "drift_ppm": -30.0}),
        ("rosbag2", "csv", 7, {"waypoints": 8, "duration": 60.0}),
        ("csv", "sa", 8, {"tracker_frame": "aligned", "offset_s": -45.0}),
    ],
)
def test_every_format_and_other_programs(tmp_path, joints_format, tracker_format, seed, overrides):
    rec, data, truth = _recorded(
        tmp_path, "quick", seed, joints_format, tracker_format, **overrides
    )
    result = sync.synchronize(data.joints, data.tracker, data.robot)
    assert_clock(result, rec, truth)
    expected = _true_rule_count(rec)
    assert expected > 30 and abs(result.counts["static"] - expected) <= 0.1 * expected
    assert result.groups == len(rec.dwell_times)


def test_partial_overlap_drops_and_counts(tmp_path):
    rec, data, truth = _recorded(tmp_path, offset_s=5.0)
    keep = data.joints.t < data.joints.t[0] + 400.0  # the joint log stopped early
    joints = io.JointStream(data.joints.t[keep], data.joints.q[keep], data.joints.path)
    result = sync.synchronize(joints, data.tracker, data.robot)
    assert_clock(result, rec, truth)
    robot_t = rec.tracker_robot_t  # the simulator's truth, not the map under test
    outside = int(np.sum(robot_t > joints.t[-1]))
    assert outside > 1000
    assert result.counts["dropped"] == outside
    assert result.counts["matched"] + result.counts["dropped"] == len(data.tracker.t)


def test_gap_in_the_joint_stream_is_not_bridged(tmp_path):
    _, data, _ = _recorded(tmp_path, "quick", 2)
    t = data.joints.t
    gap = (t > t[0] + 30.0) & (t < t[0] + 32.0)  # two seconds of joint samples lost
    joints = io.JointStream(t[~gap], data.joints.q[~gap], data.joints.path)
    result = sync.synchronize(joints, data.tracker, data.robot)
    robot_t = result.clock.robot_time(data.tracker.t)
    in_gap = (robot_t > t[0] + 30.0 + 0.01) & (robot_t < t[0] + 32.0 - 0.01)
    assert result.counts["dropped"] >= in_gap.sum() >= 19


def test_static_threshold_at_its_edge():
    """A tool creeping at 1.99 mm/s is static, at 2.01 mm/s it is not (2 mm/s threshold);
    noise-free 10 Hz positions, so the one-sided speeds are exact. Static is strictly
    below the threshold: a speed of exactly 2 mm/s is not."""
    t = np.arange(30) * 0.1
    speeds = np.repeat([1.99e-3, 0.5, 2.01e-3], 10)  # creep, a move, creep (m/s)
    x = np.concatenate([[0.0], np.cumsum(speeds[:-1] * 0.1)])
    xyz = np.column_stack([x, np.zeros(30), np.zeros(30)])
    speed = sync.static_speed(t, xyz)
    static, group = sync.static_runs(t, speed, sync.SyncSettings().threshold_mm_s * 1e-3, 0, 3)
    # the move's first sample still sees the creep behind it (the smaller one-sided speed)
    assert np.flatnonzero(static).tolist() == list(range(11))
    assert set(group[:11]) == {0} and set(group[11:]) == {-1}
    higher = sync.static_runs(t, speed, 2.02e-3, 0, 3)[0]
    assert np.flatnonzero(higher).tolist() == list(range(11)) + list(range(20, 30))
    for speed, static in ((2e-3, False), (np.nextafter(2e-3, 0.0), True)):  # below, strictly
        assert sync.static_runs(t[:5], np.full(5, speed), 2e-3, 0, 3)[0].tolist() == [static] * 5


def test_static_runs_shorter_than_min_run_are_dropped():
    t = np.arange(12) * 0.1
    speed = np.array([0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 0, 1]) * 1e-2
    static, group = sync.static_runs(t, speed, 2e-3, 0, 3)
    assert group.tolist() == [-1, -1, -1, 0, 0, 0, -1, 1, 1, 1, 1, -1]
    trimmed = sync.static_runs(t, speed, 2e-3, 1, 2)[1]
    assert trimmed.tolist() == [-1] * 8 + [0, 0] + [-1, -1]


def test_angles_across_pi_are_resampled_without_a_jump():
    t = np.arange(0.0, 1.0, 0.008)
    q = np.zeros((len(t), 6))
    angle = np.pi - 0.05 + 0.1 * t  # the joint turns through +pi, reported wrapped
    q[:, 0] = np.angle(np.exp(1j * angle))
    at = np.array([0.3, 0.5004, 0.7])  # 0.5004 lies between the samples either side of pi
    q_at, valid = sync.resample_joints(t, q, at, max_gap_s=0.05)
    assert valid.all()
    true = np.pi - 0.05 + 0.1 * at
    assert np.abs(np.angle(np.exp(1j * (q_at[:, 0] - true)))).max() < 1e-12
    assert np.all(np.abs(q_at[:, 0]) > 3.0)  # never interpolated through 0


def test_unrelated_streams_have_no_clear_peak(tmp_path):
    _, data, _ = _recorded(tmp_path, "quick", 3)
    _, other, _ = _recorded(tmp_path / "other", "quick", 4)
    with pytest.raises(
        io.DatasetError, match=r"no clear correlation peak.*peak ratio \d.*different runs"
    ):
        sync.synchronize(data.joints, other.tracker, data.robot)


def test_streams_that_do_not_overlap(tmp_path):
    _, data, _ = _recorded(tmp_path, "quick", 3)
    t = data.tracker.t
    late = t > t[0] + 60.0  # only the last 15 s: too short to overlap the robot's run
    tracker = io.TrackerStream(t[late], data.tracker.xyz[late], data.tracker.path)
    joints_t = data.joints.t
    early = joints_t < joints_t[0] + 40.0
    joints = io.JointStream(joints_t[early], data.joints.q[early], data.joints.path)
    with pytest.raises(
        io.DatasetError,
        match=r"no clear correlation peak .*: the streams do not overlap in time, or come from"
        r" different runs$",
    ):
        sync.synchronize(joints, tracker, data.robot)


def test_too_few_static_points_says_how_many(tmp_path):
    _, data, _ = _recorded(tmp_path, "quick", 1)
    with pytest.raises(io.DatasetError, match=r"csv: found \d+ static points .* 5000 are needed$"):
        sync.synchronize(data.joints, data.tracker, data.robot, sync.SyncSettings(min_static=5000))


def test_average_dwells_gives_one_sample_per_group(tmp_path):
    """average_dwells: one sample per static run, each value the mean of the run's samples
    (time, angles, positions and the recorded temperature); tracker speeds are those of
    every matched sample, below 2 mm/s at the static ones."""
    _, data, _ = _recorded(tmp_path, "quick", 1, thermal=2.0)
    full = sync.synchronize(data.joints, data.tracker, data.robot)
    mean = sync.synchronize(
        data.joints, data.tracker, data.robot, sync.SyncSettings(average_dwells=True)
    )
    assert len(mean.time) == full.groups == mean.counts["static"] > 5
    np.testing.assert_array_equal(mean.group, np.arange(full.groups))
    for g in (0, full.groups - 1):
        run = full.group == g
        for name in ("time", "q", "xyz"):
            expected = getattr(full, name)[run].mean(axis=0)
            np.testing.assert_allclose(getattr(mean, name)[g], expected, rtol=1e-15, atol=1e-15)
        temperature = full.channels.temperature[run].mean()
        assert mean.channels.temperature[g] == pytest.approx(temperature, rel=1e-15)
    speed = full.tracker_speed
    assert np.count_nonzero(np.isfinite(speed)) == full.counts["matched"]
    assert np.all(speed[full.static] < 2e-3) and np.nanmax(speed) > 0.03


def _hashes(folder):
    return {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def test_joint_gap_at_its_edge(tmp_path):
    """Joint samples missing for 0.1 s around a tracker sample's robot time leave it without
    angles (max_joint_gap_s 0.05 s by default); missing for 0.04 s, they are bridged. A gap
    of exactly max_gap_s (binary-exact here) is bridged, one a float longer is not."""
    _, data, _ = _recorded(tmp_path, "quick", 2)
    base = sync.synchronize(data.joints, data.tracker, data.robot)
    target = base.clock.robot_time(data.tracker.t[len(data.tracker.t) // 2])
    dropped = {}
    for half_gap in (0.02, 0.05):
        keep = np.abs(data.joints.t - target) > half_gap
        joints = io.JointStream(data.joints.t[keep], data.joints.q[keep], data.joints.path)
        dropped[half_gap] = sync.synchronize(joints, data.tracker, data.robot).counts["dropped"]
    assert dropped == {0.02: base.counts["dropped"], 0.05: base.counts["dropped"] + 1}
    joint_t = np.array([0.0, 0.0625, 0.125])  # a gap of exactly max_gap_s is bridged
    joint_q = np.outer(joint_t, np.ones(6))
    for max_gap, matched in ((0.0625, True), (np.nextafter(0.0625, 0.0), False)):
        q, valid = sync.resample_joints(joint_t, joint_q, np.array([0.03125]), max_gap)
        assert valid[0] == matched and (q[0, 0] == 0.03125 if matched else np.isnan(q[0, 0]))


def test_dwells_of_three_samples_are_kept(tmp_path):
    """Dwells of 0.3 s hold 3 static tracker samples at 10 Hz: the default shortest run
    (3) keeps every dwell, as the documented rule does on the true tool speed."""
    rec, data, truth = _recorded(tmp_path, "quick", 3, dwell=0.3)
    result = sync.synchronize(data.joints, data.tracker, data.robot)
    assert_clock(result, rec, truth)
    assert result.counts["static"] == _true_rule_count(rec) == 30 and result.groups == 10


def test_no_static_point_is_no_error_by_default(tmp_path):
    """min_static is 0 by default: a threshold no sample meets gives an empty result."""
    _, data, _ = _recorded(tmp_path, "quick", 1)
    slow = sync.SyncSettings(threshold_mm_s=1e-9)
    result = sync.synchronize(data.joints, data.tracker, data.robot, slow)
    assert result.counts["static"] == 0 and result.groups == 0 == result.summary()["groups"]


def test_lone_time_stamps_at_their_edges():
    """A sample is lone when both neighbours are more than max(1 s, 100 median steps)
    away: at 125 Hz the 1 s floor decides, at 50 Hz the 100 steps (2 s). Gaps of 0.99
    and 1.005 times that limit on both sides of one sample."""
    for step, limit in ((0.008, 1.0), (0.02, 2.0)):
        for factor, lone in ((0.99, False), (1.005, True)):
            before = np.arange(500) * step
            middle = before[-1] + factor * limit
            t = np.concatenate([before, [middle], middle + factor * limit + before])
            np.testing.assert_array_equal(
                np.flatnonzero(sync.lone_samples(t)), [500] if lone else [], err_msg=str(step)
            )
    assert not sync.lone_samples(np.array([0.0])).any()


def test_position_jumps_at_their_edge():
    """A point 0.45 m from the median of the five around it is kept, one 0.55 m away is a
    jump (JUMP_M = 0.5 m); fewer than five points are never jumps."""
    xyz = np.zeros((9, 3)) + np.linspace(0, 1e-3, 9)[:, None]
    near, far = xyz.copy(), xyz.copy()
    near[4, 0] += 0.45
    far[4, 0] += 0.55
    assert not sync.position_jumps(near).any()
    np.testing.assert_array_equal(np.flatnonzero(sync.position_jumps(far)), [4])
    assert not sync.position_jumps(far[2:6]).any()


def test_position_jumps_are_measured_from_the_median_of_the_five_around():
    """``position_jumps`` against the module doc's rule computed here: the median of the
    five samples around each (mirrored at the ends), a jump when more than 0.5 m from it
    (exactly 0.5 m is not); points at 0 or 1 m, so that many windows decide."""
    x = np.random.default_rng(3).integers(0, 2, 40).astype(float)
    padded = np.pad(x, 2, mode="reflect")  # numpy's reflect is scipy's mirror
    median = np.array([np.median(padded[i : i + 5]) for i in range(40)])
    xyz = np.column_stack([x, np.zeros(40), np.zeros(40)])
    expected = np.abs(x - median) > 0.5
    assert 5 < expected.sum() < 35
    np.testing.assert_array_equal(sync.position_jumps(xyz), expected)
    edge = np.zeros((5, 3))
    edge[2, 0] = 0.5
    assert not sync.position_jumps(edge).any()


def test_tracker_points_at_the_origin_are_dropped_even_in_a_row(tmp_path):
    """Three tracker samples at exactly (0, 0, 0) in a row (a lost lock): dropped as
    outliers, although the median of the five around the middle one is the origin too;
    a point with only one coordinate 0 (the tracker frame moved to put it there) is kept."""
    _, data, _ = _recorded(tmp_path, "quick", 1)
    xyz = data.tracker.xyz - [data.tracker.xyz[200, 0], 0.0, 0.0]
    assert xyz[200, 0] == 0.0
    xyz[100:103] = 0.0
    tracker = io.TrackerStream(data.tracker.t, xyz, data.tracker.path)
    _, _, kept = sync.without_outliers(data.joints, tracker, data.robot)
    assert kept.sum() == len(kept) - 3 and not kept[100:103].any()


def test_a_stream_longer_than_a_day_is_refused(tmp_path):
    """A tracker stream of 86400.5 s at 10 Hz is refused (the limit is one day, 86400 s);
    one of exactly 86400 s (1 Hz, whole seconds) is not."""
    _, data, _ = _recorded(tmp_path, "quick", 1)
    day = np.arange(86401.0)
    whole = io.TrackerStream(day, np.zeros((len(day), 3)) + 0.5, data.tracker.path)
    assert sync.without_outliers(data.joints, whole, data.robot)[2].all()
    t = np.arange(864006) * 0.1 + 0.05
    tracker = io.TrackerStream(t, np.zeros((len(t), 3)) + 0.5, data.tracker.path)
    with pytest.raises(
        io.DatasetError,
        match=r"spans 8\.64e\+04 s, more than 86400 s \(a day\); split the recording$",
    ):
        sync.synchronize(data.joints, tracker, data.robot)


def test_settings_and_clock_fit_are_immutable_and_short_to_print(tmp_path):
    """Settings are a shared default argument: frozen; so are clock fits and results, which
    print without their arrays."""
    _, data, _ = _recorded(tmp_path, "quick", 1)
    result = sync.synchronize(data.joints, data.tracker, data.robot)
    clock = result.clock
    for value, name in ((sync.SyncSettings(), "min_run"), (clock, "offset_s"), (result, "q")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(value, name, 0)
    shown = repr(clock)
    assert "offset_s=" in shown and not any(f"{n}=" in shown for n in ("lags_s", "correlation"))
    shown = repr(result)
    assert "counts=" in shown
    assert not any(re.search(rf"\b{n}=", shown) for n in ("tracker_speed", "static", "channels"))


def test_calib_sync_writes_a_static_dataset_and_leaves_raw_untouched(tmp_path, capsys):
    _, data, truth = _recorded(tmp_path / "raw", "quick", 1, drift_ppm=10.0)
    before = _hashes(data.folder)
    assert main(["sync", str(data.folder), "--out", str(tmp_path / "interim")]) == 0
    assert "static samples in 10 groups" in capsys.readouterr().out  # step 01's line
    assert _hashes(data.folder) == before
    out = tmp_path / "interim" / data.name
    summary = json.loads((out / "sync.json").read_text())
    assert set(summary) >= {"offset_s", "drift_ppm", "t_ref_s", "peak_ratio", "counts", "groups"}
    assert set(summary["counts"]) == {
        "joints_read",
        "tracker_read",
        "joints_outliers",
        "tracker_outliers",
        "matched",
        "dropped",
        "static",
    }
    assert abs(summary["offset_s"] - truth["offset_s"]) < CLOCK_S
    assert abs(summary["drift_ppm"] - truth["drift_ppm"]) * 77.0 * 1e-6 < CLOCK_S
    static = io.load_dataset(out)
    assert static.kind == "static" and static.name == data.name
    assert static.source == "simulated" and static.robot.tool == data.robot.tool
    assert len(static.poses.q) == summary["counts"]["static"]
    assert np.array_equal(np.unique(static.poses.group), np.arange(summary["groups"]))
    header = (out / "poses.csv").read_text().splitlines()[0].split(",")
    assert header == [f"q{i}" for i in range(1, 7)] + ["x", "y", "z", "group", "time"]
    np.testing.assert_allclose(static.poses.time, np.sort(static.poses.time))
    assert np.all(np.diff(static.poses.time) > 0)
    assert (out / ".calib-output").read_text() == "static-dataset\n"  # docs/reliability.md


def test_calib_sync_error_is_one_line(tmp_path, capsys):
    _, data, _ = _recorded(tmp_path, "quick", 1)
    code = main(["sync", str(data.folder), "--out", str(tmp_path / "o"), "--min-static", "9999"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "9999 are needed" in err


def test_values_on_the_correlation_grid_stop_at_gaps_and_ends():
    """``_on_grid`` (the coarse correlation's resampling): NaN before the first and after
    the last sample and across a gap longer than max_gap_s, interpolated elsewhere."""
    t = np.array([0.0, 0.1, 0.2, 0.5, 0.6])
    grid = np.array([-0.05, 0.05, 0.35, 0.55, 0.65])
    out = sync._on_grid(t, np.arange(5.0), grid, max_gap_s=0.15)
    np.testing.assert_allclose(out, [np.nan, 0.5, np.nan, 3.5, np.nan])


def test_robot_speed_is_never_extrapolated_past_the_joint_stream():
    """``_robot_speed_at`` (central differences of tracker samples 0.1 s apart): finite when
    both neighbours lie within the joint stream, one 4 ms inside its start or its end, or
    on its first or last sample; NaN when a neighbour lies before the start or past the
    end."""
    joint_t = np.arange(0.0, 1.0001, 0.008)
    positions = _along_x(0.1, joint_t)
    tracker_t = joint_t[-1] + np.array([-0.204, -0.104, -0.004, 0.096])
    speed = sync._robot_speed_at(tracker_t, 0.0, 0.0, 0.0, joint_t, positions)
    np.testing.assert_allclose(speed, [np.nan, 0.1, np.nan, np.nan])
    tracker_t = joint_t[0] + np.array([-0.096, 0.004, 0.104, 0.204])
    speed = sync._robot_speed_at(tracker_t, 0.0, 0.0, 0.0, joint_t, positions)
    np.testing.assert_allclose(speed, [np.nan, np.nan, 0.1, np.nan])
    joint_t = np.arange(129) / 128.0  # binary-exact: neighbours on the stream's ends
    positions = _along_x(0.1, joint_t)
    for tracker_t in (np.array([0.0, 0.125, 0.25]), np.array([0.75, 0.875, 1.0])):
        speed = sync._robot_speed_at(tracker_t, 0.0, 0.0, 0.0, joint_t, positions)
        np.testing.assert_allclose(speed, [np.nan, 0.1, np.nan], rtol=1e-12)


def test_robot_speed_is_in_the_tracker_clocks_seconds():
    """A tool moving at 0.2 m/s of robot time, seen by a tracker whose clock gains 1000 ppm
    (tracker = robot + offset + drift (robot - t_ref), the module doc): 0.2 / 1.001 m per
    tracker second, as the tracker's own differencing of its samples measures it."""
    joint_t = np.arange(0.0, 10.0, 0.008)
    positions = _along_x(0.2, joint_t)
    offset, drift, t_ref = 0.25, 1000.0, 0.0
    tracker_t = offset + np.arange(1.0, 9.0, 0.1) * (1.0 + drift * 1e-6)
    speed = sync._robot_speed_at(tracker_t, offset, drift, t_ref, joint_t, positions)
    np.testing.assert_allclose(speed[1:-1], 0.2 / 1.001, rtol=1e-9)


def test_fine_clock_fit_is_exact_on_noise_free_speeds():
    """``_fit_offset`` recovers offset and drift from tracker speeds made by its own model
    with the truth (50 ppm over 100 s): to 1 us and 0.01 ppm, from a start 2 ms off."""
    joint_t = np.arange(0.0, 100.0, 0.008)
    path = np.column_stack([np.sin(0.7 * joint_t), np.cos(0.3 * joint_t), 0.2 * np.sin(joint_t)])
    tracker_t = np.arange(1.0, 99.0, 0.1)
    offset, drift = 0.0123, 50.0
    speed = sync._robot_speed_at(tracker_t, offset, drift, 0.0, joint_t, path)
    fitted = sync._fit_offset(tracker_t, speed, joint_t, path, offset + 2e-3, 0.0, fit_drift=True)
    assert abs(fitted[0] - offset) < 1e-6 and abs(fitted[1] - drift) < 0.01


def test_drift_windows_skip_a_window_without_motion():
    """``_window_offsets`` (10 s windows): a window where the robot stands still is skipped,
    the windows after it are still timed (each to 1 us of the true offset)."""
    joint_t = np.arange(0.0, 40.0, 0.008)
    moving = np.where((joint_t > 10.0) & (joint_t < 20.0), 10.0, joint_t)  # still in 10-20 s
    path = np.column_stack([0.1 * np.sin(moving), 0.1 * np.cos(0.5 * moving), 0 * moving])
    offset = 0.0042
    tracker_t = np.arange(0.05, 39.9, 0.1) + offset
    speed = sync._robot_speed_at(tracker_t, offset, 0.0, 0.0, joint_t, path)
    centres, offsets = sync._window_offsets(tracker_t, speed, joint_t, path, offset, 10.0)
    np.testing.assert_allclose(centres, [5.05, 25.05, 35.05])
    np.testing.assert_allclose(offsets, offset, atol=1e-6)


def test_peak_ratio_of_a_single_peak_is_infinite():
    """``_peak_ratio``: no other local maximum beyond the exclusion makes the peak clear
    (ratio inf); another one makes it the ratio of the two."""
    single = np.array([0.0, 0.5, 1.0, 0.5, 0.0])
    assert sync._peak_ratio(single, 2, exclusion=1) == np.inf
    double = np.array([0.0, 0.9, 0.0, 0.0, 1.0, 0.5, 0.0])
    assert sync._peak_ratio(double, 4, exclusion=2) == pytest.approx(1.0 / 0.9)
    assert sync._peak_ratio(double, 4, exclusion=3) == np.inf


def test_a_saved_synchronisation_loads_back_as_it_was(tmp_path):
    """``save`` then ``load`` (the run folder's static/ dataset): the clock with its
    evidence, every array (a temperature channel too), the counts and the settings come
    back; saving again replaces it; a folder without its arrays is a one-line error
    naming it."""
    _, data, _ = _recorded(tmp_path / "raw", "quick", 1, thermal=2.0)  # a temperature channel
    settings = sync.SyncSettings(min_run=4)
    result = sync.synchronize(data.joints, data.tracker, data.robot, settings)
    folder = sync.save(result, data, tmp_path / "static")
    assert sync.save(result, data, folder) == folder  # an earlier one is replaced
    again = sync.load(folder)
    assert again.counts == result.counts and again.settings == settings
    written = json.loads((folder / "sync.json").read_text())["settings"]
    assert written == {  # the documented defaults (SyncSettings), min_run as given
        "threshold_mm_s": 2.0,
        "trim_samples": 0,
        "min_run": 4,
        "max_joint_gap_s": 0.05,
        "estimate_drift": True,
        "window_s": 60.0,
        "min_correlation": 0.8,
        "min_peak_ratio": 1.05,
        "min_static": 0,
        "average_dwells": False,
    }
    for name in ("offset_s", "drift_ppm", "t_ref_s", "peak_ratio"):
        assert getattr(again.clock, name) == getattr(result.clock, name), name
    for name in ("lags_s", "correlation", "window_centres_s", "window_offsets_s"):
        np.testing.assert_array_equal(getattr(again.clock, name), getattr(result.clock, name))
    for name in ("time", "q", "xyz", "group", "tracker_speed", "static"):
        np.testing.assert_array_equal(getattr(again, name), getattr(result, name), err_msg=name)
    summary = json.loads((folder / "sync.json").read_text())  # as written before issue 25
    summary["settings"]["speed_threshold_mm_s"] = summary["settings"].pop("threshold_mm_s")
    (folder / "sync.json").write_text(json.dumps(summary))
    assert sync.load(folder).settings == settings
    channels = result.channels.as_dict()
    assert channels["temperature"] is not None
    for name, values in channels.items():
        np.testing.assert_array_equal(again.channels.as_dict()[name], values, err_msg=name)
    (folder / sync.ARRAYS).unlink()
    message = r"static: not a synchronised static dataset of calib sync \(.*sync_arrays\.npz.*\)$"
    with pytest.raises(io.DatasetError, match=message):
        sync.load(folder)
    arrays = sync._arrays(result) | {"time": np.array([{"pickled": "object"}], dtype=object)}
    np.savez(folder / sync.ARRAYS, **arrays)  # a file that would unpickle objects
    with pytest.raises(io.DatasetError, match=r"not a synchronised .*allow_pickle=False"):
        sync.load(folder)


def test_streams_of_two_and_three_samples(tmp_path):
    """Two samples in either stream are too few to synchronise (the error names that
    stream's file); three pass that check and are too short for the correlation."""
    _, data, _ = _recorded(tmp_path, "quick", 1)
    j, t = data.joints, data.tracker
    two_joints = io.JointStream(j.t[:2], j.q[:2], j.path)
    for tracker in (t, t.subset(np.arange(3))):
        with pytest.raises(io.DatasetError, match=r"joints\.csv: too few samples to synch"):
            sync.synchronize(two_joints, tracker, data.robot)
    with pytest.raises(io.DatasetError, match=r"tracker\.csv: too few samples to synchronise$"):
        sync.synchronize(j, t.subset(np.arange(2)), data.robot)
    for joints, tracker in (
        (io.JointStream(j.t[:3], j.q[:3], j.path), t),
        (j, t.subset(np.arange(3))),
    ):
        with pytest.raises(io.DatasetError, match=r"streams too short to synchronise"):
            sync.synchronize(joints, tracker, data.robot)


def _moves_between_still_ends(t, span_s):
    """Joint angles (N, 6) rad of a smooth move over 0..span_s s, still in its first and
    last second (a smootherstep of the time drives every joint)."""
    u = np.clip((t - 1.0) / (span_s - 2.0), 0.0, 1.0)
    phase = 2 * np.pi * 0.05 * (span_s - 2.0) * u**3 * (10 - 15 * u + 6 * u**2)
    return np.column_stack(
        [
            0.5 * np.sin(phase),
            -1.2 + 0.3 * np.sin(0.7 * phase + 1),
            1.0 + 0.4 * np.sin(1.3 * phase),
            0.2 * np.sin(1.1 * phase),
            0.3 * np.cos(0.4 * phase),
            0 * phase,
        ]
    )


def _noise_free_clock(joint_t, robot_times, offset_s, span_s):
    """estimate_clock on noise-free streams: the tracker sees the nominal FK at robot_times,
    stamped robot_times + offset_s on its clock."""
    q = _moves_between_still_ends(robot_times, span_s)
    return sync.estimate_clock(
        joint_t,
        _moves_between_still_ends(joint_t, span_s),
        robot_times + offset_s,
        kinematics.fk(UR5, q),
        UR5,
    )


def test_coarse_correlation_spans_both_grids_and_needs_100_common_samples():
    """The coarse stage (module doc): both speeds on a 10 Hz grid from each stream's first
    sample up to its last (301 joint and 302 tracker points here; NaN: the first of both,
    the tracker's central difference and the joint grid's start, and the tracker's last,
    next to its last sample), correlated at every lag; a lag with fewer than 100 common
    finite samples scores -1 (streams shorter than 500 grid samples). The tracker's samples
    lie halfway between grid points, the joints end 2 ms past one, so no grid point is
    decided by rounding. The peak ratio is the peak over the best other local maximum
    more than 2 s away. Expected values from those rules, counted here."""
    span, offset = 30.0, 0.3
    joint_t = np.append(np.arange(0.0, span, 0.004), span + 0.002)
    robot_times = np.concatenate([[-0.05], np.arange(0.0, span + 0.05, 0.1), [span + 0.08]])
    clock = _noise_free_clock(joint_t, robot_times, offset, span)
    n_r, n_t = 301, 302  # 0..30.0 s and -0.05..30.05 s (robot time)
    lags = np.arange(-(n_r - 1), n_t)  # tracker grid index minus joint grid index
    np.testing.assert_allclose(clock.lags_s, offset - 0.05 + 0.1 * lags, atol=1e-9)
    joint_index = np.arange(1, n_r)  # finite joint-grid samples
    tracker_index = joint_index[:, None] + lags
    common = np.count_nonzero((tracker_index >= 1) & (tracker_index < n_t - 1), axis=0)
    r = clock.correlation
    np.testing.assert_array_equal(r > -1, common >= 100)
    assert np.all(r[common < 100] == -1.0)  # the marker itself, as plotted
    assert np.count_nonzero(r > -1) == 401
    peak = int(np.argmax(r))
    assert abs(clock.lags_s[peak] - offset) == pytest.approx(0.05)  # half a grid step
    maxima = np.flatnonzero((r[1:-1] > r[:-2]) & (r[1:-1] > r[2:])) + 1
    others = maxima[np.abs(clock.lags_s[maxima] - clock.lags_s[peak]) > 2.0 + 1e-9]
    assert clock.peak_ratio == pytest.approx(r[peak] / r[others].max(), rel=1e-12)
    assert abs(clock.offset_s - offset) < 1e-8 and abs(clock.drift_ppm) < 1e-6


@pytest.mark.parametrize("span_s, window_s", [(200.0, 50.0), (400.0, 60.0)])
def test_drift_windows_are_60_s_or_a_quarter_of_the_joint_stream(span_s, window_s):
    """Drift windows (module doc): consecutive windows of min(60 s, a quarter of the joint
    stream's span) from the first tracker sample inside the joint stream (robot time
    0.05 s here); their centres are returned on the robot clock."""
    joint_t = np.arange(int(round(span_s / 0.008)) + 1) * 0.008
    robot_times = 0.05 + np.arange(int(round(span_s / 0.1))) * 0.1
    clock = _noise_free_clock(joint_t, robot_times, 0.3, span_s)
    count = int(np.ceil((robot_times[-1] - 0.05) / window_s))
    expected = 0.05 + window_s * (np.arange(count) + 0.5)
    np.testing.assert_allclose(clock.window_centres_s, expected, atol=1e-5)
    np.testing.assert_allclose(clock.window_offsets_s, 0.3, atol=1e-6)


def test_a_drift_window_needs_20_moving_samples_from_its_first_to_the_joint_streams_end():
    """``_window_offsets``: a window is timed when at least 20 of its tracker samples move
    faster than 10 mm/s, counting one at the window's start and one at the joint stream's
    last sample; 19 are too few."""
    joint_t = np.arange(476) * 0.004  # 0 .. 1.9 s
    path = _along_x(0.1, joint_t)
    tracker_t = joint_t[::25]  # 20 samples 0.0 .. 1.9 s, the first and last on the ends
    speed = np.full(len(tracker_t), 0.1)
    centres, _ = sync._window_offsets(tracker_t, speed, joint_t, path, 0.0, 10.0)
    np.testing.assert_allclose(centres, [5.0])
    for still in (0, -1):
        slow = speed.copy()
        slow[still] = 0.01
        assert sync._window_offsets(tracker_t, slow, joint_t, path, 0.0, 10.0)[0].size == 0


def test_drift_windows_end_before_their_upper_edge():
    """``_window_offsets`` (1 s windows from the first sample, times binary-exact): a
    tracker sample on a window's upper edge is the next window's first, not also the
    last of its own: 19 moving samples below the edge and one on it leave the first
    window untimed."""
    joint_t = np.arange(769) / 256.0  # 0 .. 3 s
    path = _along_x(0.1, joint_t)
    tracker_t = np.arange(97) / 32.0  # 32 samples per window
    speed = np.full(len(tracker_t), 0.1)
    speed[19:32] = 0.0  # 19 moving in [0, 1), the sample at 1.0 moving
    centres, _ = sync._window_offsets(tracker_t, speed, joint_t, path, 0.0, 1.0)
    np.testing.assert_array_equal(centres, [1.5, 2.5])


def test_the_final_fit_starts_from_the_line_through_three_windows_or_more():
    """``_drift_start``: with 3 timed windows the line through their offsets (intercept s,
    slope in ppm); with 2, the coarse offset and no drift."""
    centres = np.array([10.0, 20.0, 30.0])
    offsets = 0.5 + 40e-6 * centres
    start = sync._drift_start(centres, offsets, 0.7)
    np.testing.assert_allclose(start, [0.5, 40.0], rtol=1e-9)
    assert sync._drift_start(centres[:2], offsets[:2], 0.7) == (0.7, 0.0)


def test_a_stamp_exactly_at_the_lone_limit_is_not_lone():
    """``lone_samples`` needs both gaps strictly beyond the limit (1 s at 128 Hz, whose
    steps and the gaps here are exact in binary): a gap of exactly 1 s on either side
    keeps the sample, 2 s on both makes it lone."""
    steps = np.arange(500) / 128.0
    for before, after, lone in ((2.0, 1.0, False), (1.0, 2.0, False), (2.0, 2.0, True)):
        middle = steps[-1] + before
        t = np.concatenate([steps, [middle], middle + after + steps])
        assert sync.lone_samples(t)[500] == lone, (before, after)


def test_resampling_includes_both_ends_of_the_joint_stream():
    """``resample_joints``: robot times exactly at the first and the last joint sample are
    matched, with those samples' angles; a microsecond outside is not."""
    joint_t = np.arange(11) * 0.008
    joint_q = np.outer(joint_t, np.arange(1.0, 7.0))
    ends = np.array([joint_t[0], joint_t[-1], joint_t[0] - 1e-6, joint_t[-1] + 1e-6])
    q, matched = sync.resample_joints(joint_t, joint_q, ends, max_gap_s=0.05)
    np.testing.assert_array_equal(matched, [True, True, False, False])
    np.testing.assert_allclose(q[:2], joint_q[[0, -1]], rtol=1e-12)
    far = np.concatenate([[-1.0], joint_t, [joint_t[-1] + 1.0]])  # 1 s gaps at both ends
    ends = far[[0, -1]]
    q, matched = sync.resample_joints(far, np.outer(far, np.ones(6)), ends, max_gap_s=0.05)
    assert matched.all()  # a joint sample itself needs no bridge across its gap
    np.testing.assert_array_equal(q[:, 0], ends)
    inside_gaps = np.array([-0.5, far[-1] - 0.5])  # within the first and the last interval
    q, matched = sync.resample_joints(far, np.outer(far, np.ones(6)), inside_gaps, 0.05)
    assert not matched.any() and np.isnan(q).all()


def test_robot_speed_needs_its_whole_window_inside_the_joint_stream():
    """``_robot_speed`` (local fit over +-half_width_s): finite when the window just fits
    (its edges on the first and the last joint sample), NaN when it sticks out on either
    side; times in binary steps, so the edges are exact."""
    joint_t = np.arange(129) / 128.0
    q = np.outer(joint_t, [0.1, 0.0, 0.0, 0.0, 0.0, 0.0]) + [0.0, -1.2, 1.0, 0.0, 0.3, 0.0]
    joints = io.JointStream(joint_t, q, None)
    half = 1 / 64
    robot_t = np.array([half, 1.0 - half, half / 2, 1.0 - half / 2, 1.0])
    speed = sync._robot_speed(joints, UR5, robot_t, half)
    np.testing.assert_array_equal(np.isfinite(speed), [True, True, False, False, False])


def test_tracker_samples_that_all_fall_between_joint_bursts(tmp_path):
    """Joints recorded in bursts around each 10 Hz grid time and tracker samples halfway
    between the bursts: the clock fits (3 s), but no tracker sample lies within the joint
    stream, and the error says why."""
    bursts = (np.arange(1, 600)[:, None] * 0.1 + [-0.004, 0.004, 0.012]).ravel()
    joint_t = np.concatenate([[0.0, 0.008, 0.016], bursts])
    robot_times = np.arange(0.5, 59.0, 0.1) + 0.05
    joints = io.JointStream(joint_t, _moves_between_still_ends(joint_t, 60.0), tmp_path / "j")
    xyz = kinematics.fk(UR5, _moves_between_still_ends(robot_times, 60.0))
    tracker = io.TrackerStream(robot_times + 3.0, xyz, tmp_path / "tracker.csv")
    with pytest.raises(
        io.DatasetError,
        match=r"tracker\.csv: after the clock offset of 3\.000 s no tracker sample lies within "
        r"the joint stream: .* more than 0\.05 s apart$",
    ):
        sync.synchronize(joints, tracker, UR5)


def test_a_static_dataset_names_the_recordings_robot_file_by_its_absolute_path(
    tmp_path, monkeypatch
):
    """A recording whose dataset.yaml names a robot file beside it ("robot.yaml"), read
    from a relative folder: the static dataset written elsewhere names that file by its
    absolute path and loads the same robot; a built-in name stays a name."""
    _, data, _ = _recorded(tmp_path / "raw", "quick", 1)
    named = sync.synchronize(data.joints, data.tracker, data.robot)
    assert io.load_dataset(sync.save(named, data, tmp_path / "named")).spec["robot"] == "ur5"
    rows = zip(UR5.d, UR5.a, UR5.alpha, UR5.theta_offset, strict=True)
    robot = {"dh": [{"d": d, "a": a, "alpha": al, "theta_offset": t} for d, a, al, t in rows]}
    (data.folder / "robot.yaml").write_text(yaml.safe_dump(robot))
    spec = yaml.safe_load((data.folder / "dataset.yaml").read_text())
    (data.folder / "dataset.yaml").write_text(yaml.safe_dump(spec | {"robot": "robot.yaml"}))
    recording = data.folder
    monkeypatch.chdir(recording.parent)
    data = io.load_dataset(recording.name)
    result = sync.synchronize(data.joints, data.tracker, data.robot)
    static = io.load_dataset(sync.save(result, data, tmp_path / "elsewhere" / "static"))
    assert static.spec["robot"] == str((recording / "robot.yaml").resolve())
    np.testing.assert_array_equal(static.robot.d, data.robot.d)
    np.testing.assert_array_equal(static.robot.tool, data.robot.tool)


def _echoed_bumps(echoes=((2.5, 0.5),)):
    """(joint_t, q, tracker_t, tracker_xyz) of 30 s in which joint 1 alone turns in 25
    random velocity bumps and their echoes (delay s, relative height); noise-free, the
    tracker's clock 0.3 s ahead."""
    rng = np.random.default_rng(7)
    first, size = rng.uniform(3.0, 23.0, 25), rng.uniform(0.1, 0.4, 25)
    centres = np.concatenate([first, *(first + delay for delay, _ in echoes)])
    heights = np.concatenate([size, *(factor * size for _, factor in echoes)])
    width = 0.3  # s: each bump's velocity is Gaussian, its angle an erf step

    def joints(t):
        steps = 1 + special.erf((t[:, None] - centres) / (np.sqrt(2) * width))
        q1 = (heights * width * np.sqrt(np.pi / 2) * steps).sum(axis=1)
        return np.column_stack([q1] + [np.full_like(t, v) for v in (-1.2, 1.0, 0, 0.3, 0)])

    joint_t = np.arange(0.0, 30.0, 0.004)
    robot_times = np.arange(0.05, 30.0, 0.1)
    return joint_t, joints(joint_t), robot_times + 0.3, kinematics.fk(UR5, joints(robot_times))


@pytest.mark.parametrize("echoes", [((2.5, 0.5),), ((1.5, 0.9), (3.0, 0.4))])
def test_the_peak_ratio_looks_past_2_s_around_the_peak(echoes):
    """Bumps echoed 2.5 s later at half height, or 1.5 s later at 0.9 and 3 s later at
    0.4 of their height: the tool speed's correlation has a side peak 2-3 s from the main
    one, or a local maximum within 2 s higher than every one beyond; the peak ratio
    (module doc: over the best other local maximum more than 2 s away) is the main peak
    over that side peak; counted here from the returned correlation."""
    clock = sync.estimate_clock(*_echoed_bumps(echoes), UR5)
    r, lags = clock.correlation, clock.lags_s
    peak = int(np.argmax(r))
    maxima = np.flatnonzero((r[1:-1] > r[:-2]) & (r[1:-1] > r[2:])) + 1
    near = maxima[(maxima != peak) & (np.abs(lags[maxima] - lags[peak]) <= 2.0)]
    others = maxima[np.abs(lags[maxima] - lags[peak]) > 2.0 + 1e-9]
    side = others[np.argmax(r[others])]
    if len(echoes) == 1:
        assert 2.0 < abs(lags[side] - lags[peak]) < 3.0
    else:
        assert r[near].max() > r[side]
    assert clock.peak_ratio == pytest.approx(r[peak] / r[side], rel=1e-12)
    assert abs(clock.offset_s - 0.3) < 1e-7


def test_the_peak_thresholds_accept_their_own_values():
    """min_correlation and min_peak_ratio are the least accepted: a recording whose peak
    correlation or ratio equals the setting is synchronised, the next float above it is
    refused with the message that gives both values and both settings."""
    streams = _echoed_bumps()
    clock = sync.estimate_clock(*streams, UR5)
    r, ratio = float(clock.correlation.max()), clock.peak_ratio
    assert 0.8 < r < 1.0 and 1.05 < ratio < 10.0
    for name, value in (("min_correlation", r), ("min_peak_ratio", ratio)):
        at = sync.estimate_clock(*streams, UR5, sync.SyncSettings(**{name: value}))
        assert at.offset_s == clock.offset_s, name
        above = sync.SyncSettings(**{name: float(np.nextafter(value, 2.0 * value))})
        with pytest.raises(io.DatasetError) as refused:
            sync.estimate_clock(*streams, UR5, above)
        assert str(refused.value) == (  # <input>: the streams came from no file
            f"<input>: no clear correlation peak between the robot and tracker speeds (peak "
            f"correlation {r:.2f}, needs {above.min_correlation}; peak ratio {ratio:.2f}, "
            f"needs {above.min_peak_ratio}): the streams do not overlap in time, or come "
            "from different runs"
        )


def test_central_speed_needs_neighbours_within_a_quarter_second():
    """``central_speed`` (the tracker's speed for the coarse correlation): the distance
    between a sample's two neighbours over their time apart, when that is at most 0.25 s
    (binary-exact times here); NaN beyond it and at both ends."""
    t = np.array([0.0, 0.125, 0.25, 0.390625, 0.5])  # spans 0.25, 0.265625, 0.25
    xyz = np.column_stack([2.0 * t, np.zeros(5), np.zeros(5)])
    np.testing.assert_array_equal(sync.central_speed(t, xyz), [np.nan, 2.0, np.nan, 2.0, np.nan])
    np.testing.assert_array_equal(sync.central_speed(t[:3], xyz[:3]), [np.nan, 2.0, np.nan])
    np.testing.assert_array_equal(sync.central_speed(t[:2], xyz[:2]), [np.nan, np.nan])


def test_static_speed_is_the_smaller_one_sided_speed_within_0_15_s():
    """``static_speed``: each sample's smaller one-sided speed; a step longer than 0.15 s
    (the default) gives no one-sided speed across it. A tool at 1 mm/s stops across a
    gap: across 0.14 s the sample before the gap sees the stop, across 0.16 s it does not."""
    for gap, before_gap in ((0.14, 0.0), (0.16, 1e-3)):
        t = np.array([0.0, 0.1, 0.2, 0.2 + gap, 0.3 + gap])
        x = np.array([0.0, 1e-4, 2e-4, 2e-4, 2e-4])  # m
        speed = sync.static_speed(t, np.column_stack([x, np.zeros(5), np.zeros(5)]))
        np.testing.assert_allclose(speed, [1e-3, 1e-3, before_gap, 0.0, 0.0], atol=1e-15)


def test_static_runs_break_at_gaps_longer_than_max_step():
    """``static_runs``: a static run ends at a gap longer than max_step_s between two samples;
    a gap of exactly max_step_s (binary-exact here) or, at the default 0.15 s, of 0.14 s,
    does not end it; 0.16 s does."""
    speed = np.zeros(8)
    t = np.array([0.0, 0.0625, 0.125, 0.1875, 0.3125, 0.375, 0.4375, 0.5])  # gap 0.125 at 4
    assert sync.static_runs(t, speed, 1e-3, 0, 3, max_step_s=0.125)[1].tolist() == [0] * 8
    split = sync.static_runs(t, speed, 1e-3, 0, 3, max_step_s=0.0625)[1]
    assert split.tolist() == [0] * 4 + [1] * 4
    for gap, groups in ((0.14, [0] * 8), (0.16, [0] * 4 + [1] * 4)):
        t = np.append(np.arange(4) * 0.1, 0.3 + gap + np.arange(4) * 0.1)
        assert sync.static_runs(t, speed, 1e-3, 0, 3)[1].tolist() == groups, gap


TOO_SHORT = r"^<input>: streams too short to synchronise \(19 and 19 samples at 10 Hz\)$"
NO_OVERLAP = (
    r"^<input>: no clock offset gives the joint and tracker streams 100 common samples at 10 Hz "
    r"with motion \(10 s\): the streams are too short, or the robot does not move$"
)


@pytest.mark.parametrize("points, message", [(19, TOO_SHORT), (20, NO_OVERLAP)])
def test_the_coarse_grids_need_20_points(points, message):
    """Streams of 19 grid points (1.9 s at 10 Hz, both) are too short; 20 pass that check
    and then have no lag with the 100 common samples the correlation needs."""
    joint_t = np.arange(int(points * 25) + 1) * 0.004  # up to points * 0.1 s
    robot_times = np.arange(points + 1) * 0.1 + 0.05
    q = _moves_between_still_ends(joint_t, 30.0)  # its first 2 s
    tracker_xyz = kinematics.fk(UR5, _moves_between_still_ends(robot_times, 30.0))
    with pytest.raises(io.DatasetError, match=message):
        sync.estimate_clock(joint_t, q, robot_times, tracker_xyz, UR5)


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("threshold_mm_s", -1.0),
        ("threshold_mm_s", 0.0),
        ("threshold_mm_s", 1e3),
        ("threshold_mm_s", float("nan")),
        ("threshold_mm_s", "5"),
        ("trim_samples", -1),
        ("trim_samples", 1.5),
        ("min_run", 0),
        ("max_joint_gap_s", 0.0),
        ("max_joint_gap_s", float("inf")),
        ("estimate_drift", 1),
        ("window_s", -60.0),
        ("min_correlation", -1.0),
        ("min_correlation", 1.01),
        ("min_peak_ratio", 0.99),
        ("min_peak_ratio", float("inf")),
        ("min_static", -1),
        ("min_static", True),
        ("average_dwells", "yes"),
    ],
)
def test_settings_out_of_range_are_refused_by_name(name, value):
    """Like RunSettings: every field finite and in its range, else a UsageError naming it."""
    with pytest.raises(UsageError, match=rf"^{name}: .*got {re.escape(repr(value))}$"):
        sync.SyncSettings(**{name: value})


def test_settings_accept_their_bounds():
    """The closed ends of the ranges are accepted: a correlation of 1, a peak ratio of 1, no
    trimming, runs of one sample, no static minimum."""
    edge = dict(min_correlation=1.0, min_peak_ratio=1.0, trim_samples=0, min_run=1, min_static=0)
    assert sync.SyncSettings(**edge, threshold_mm_s=999.9).min_correlation == 1.0
