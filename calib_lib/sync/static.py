"""Joints resampled at the tracker's samples and the static points: ``synchronize``."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from calib_lib.errors import DatasetError
from calib_lib.io.channels import mean_by_group
from calib_lib.io.records import Channels
from calib_lib.sync.clock import ClockFit, estimate_clock
from calib_lib.sync.outliers import without_outliers
from calib_lib.sync.settings import DEFAULTS, SyncSettings
from calib_lib.sync.speeds import _robot_speed, static_speed


@dataclass(frozen=True)
class SyncResult:
    """Static samples and everything the report shows about how they were found.

    time: tracker-clock time of each static sample (s); q (rad); xyz (m,
    tracker frame); group: static run id (waypoint), 0.. in time order.
    counts: joints_read, tracker_read, joints_outliers and tracker_outliers
    (single outliers dropped before synchronising), matched, dropped (tracker
    samples without joints), static. tracker_speed and static have one entry
    per tracker sample read (NaN and False at the outliers).
    """

    clock: ClockFit
    time: np.ndarray
    q: np.ndarray
    xyz: np.ndarray
    group: np.ndarray
    counts: dict
    settings: SyncSettings
    tracker_speed: np.ndarray = field(repr=False)
    static: np.ndarray = field(repr=False)
    channels: Channels = field(repr=False)

    def samples(self, path=None):
        """The static samples as the one static-sample record (``io.StaticSamples``)."""
        from calib_lib.io import StaticSamples

        return StaticSamples(self.q, self.xyz, self.group, None, self.time, path, self.channels)

    @property
    def groups(self) -> int:
        return int(self.group.max()) + 1 if self.group.size else 0

    def summary(self) -> dict:
        """The content of sync.json."""
        return {
            "offset_s": self.clock.offset_s,
            "drift_ppm": self.clock.drift_ppm,
            "t_ref_s": self.clock.t_ref_s,
            "peak_ratio": self.clock.peak_ratio,
            "counts": dict(self.counts),
            "groups": self.groups,
        }


def resample_joints(joint_t, joint_q, robot_t, max_gap_s: float):
    """Joint angles (rad) at robot times by linear interpolation of unwrapped angles.

    Each result is shifted by whole turns to lie nearest the recorded sample
    before it, so angles keep the range the robot reported. Returns (q, valid):
    samples outside the joint stream, or between joint samples more than
    max_gap_s apart, are invalid (q is NaN there).
    """
    unwrapped = np.unwrap(joint_q, axis=0)
    index = np.searchsorted(joint_t, robot_t, side="right")
    valid = (robot_t >= joint_t[0]) & (robot_t <= joint_t[-1])
    lo = np.maximum(index - 1, 0)  # index <= len(joint_t): lo is a sample's index
    hi = np.minimum(index, len(joint_t) - 1)
    valid &= (joint_t[hi] - joint_t[lo] <= max_gap_s) | (robot_t == joint_t[lo])
    q = np.column_stack(
        [np.interp(robot_t, joint_t, unwrapped[:, k]) for k in range(joint_q.shape[1])]
    )
    q = joint_q[lo] + np.angle(np.exp(1j * (q - joint_q[lo])))  # nearest, whole turns apart
    q[~valid] = np.nan
    return q, valid


def static_runs(t, speed, threshold, trim: int, min_run: int, max_step_s: float = 0.15):
    """Static mask and run ids (-1 outside) of samples with speed below threshold."""
    below = np.nan_to_num(speed, nan=np.inf) < threshold
    group = np.full(len(t), -1)
    gap_before = np.diff(t) > max_step_s  # gap_before[i - 1]: between samples i - 1 and i
    run_id, start = 0, None
    for i in range(len(t) + 1):
        inside = i < len(t) and below[i] and not (start is not None and gap_before[i - 1])
        if inside and start is None:
            start = i
            continue
        if inside:
            continue
        if start is not None:
            lo, hi = start + trim, i - trim
            if hi - lo >= min_run:
                group[lo:hi] = run_id
                run_id += 1
            start = i if (i < len(t) and below[i]) else None
    return group >= 0, group


def synchronize(joints, tracker, robot, settings: SyncSettings = DEFAULTS) -> SyncResult:
    """Clock fit, resampled joints and static samples of one recording.

    Args:
        joints: a JointStream (t in s on the robot clock, q in rad).
        tracker: a TrackerStream (t in s on the tracker clock, xyz in m).
        robot: the nominal robot (with the dataset's tool offset).
    """
    path = tracker.path
    read = {"joints_read": int(len(joints.t)), "tracker_read": int(len(tracker.t))}
    joints, tracker, kept = without_outliers(joints, tracker, robot)
    if len(joints.t) < 3 or len(tracker.t) < 3:
        raise DatasetError(
            path if len(tracker.t) < 3 else joints.path, "too few samples to synchronise"
        )
    clock = estimate_clock(joints.t, joints.q, tracker.t, tracker.xyz, robot, settings, path)
    robot_t = clock.robot_time(tracker.t)
    q, matched = resample_joints(joints.t, joints.q, robot_t, settings.max_joint_gap_s)
    if not matched.any():
        raise DatasetError(
            path,
            f"after the clock offset of {clock.offset_s:.3f} s no tracker sample lies "
            "within the joint stream: the streams do not overlap in time, or the joint "
            f"samples around each tracker sample are more than {settings.max_joint_gap_s} s "
            "apart",
        )
    speed = np.maximum(static_speed(tracker.t, tracker.xyz), _robot_speed(joints, robot, robot_t))
    speed[~matched] = np.nan
    static, group = static_runs(
        tracker.t,
        speed,
        settings.threshold_mm_s * 1e-3,
        settings.trim_samples,
        settings.min_run,
    )
    time, q_s, xyz, grp = tracker.t[static], q[static], tracker.xyz[static], group[static]
    channels = tracker.channels.subset(static)
    if settings.average_dwells and static.any():
        ids = np.unique(grp)
        time = np.array([time[grp == g].mean() for g in ids])
        q_s = np.array([q_s[grp == g].mean(axis=0) for g in ids])
        xyz = np.array([xyz[grp == g].mean(axis=0) for g in ids])
        channels = mean_by_group(channels, grp, ids)
        grp = ids
    counts = read | {
        "joints_outliers": read["joints_read"] - int(len(joints.t)),
        "tracker_outliers": read["tracker_read"] - int(len(tracker.t)),
        "matched": int(matched.sum()),
        "dropped": int((~matched).sum()),
        "static": int(len(time)),
    }
    if counts["static"] < settings.min_static:
        raise DatasetError(
            path,
            f"found {counts['static']} static points (speed below "
            f"{settings.threshold_mm_s} mm/s), {settings.min_static} "
            "are needed",
        )
    speed_read = np.full(len(kept), np.nan)
    speed_read[kept] = speed
    static_read = np.zeros(len(kept), dtype=bool)
    static_read[kept] = static
    return SyncResult(
        clock, time, q_s, xyz, grp, counts, settings, speed_read, static_read, channels
    )
