"""Synchronise joint and tracker streams and extract static points.

Clock convention, used everywhere in the workbook:

    tracker_time = robot_time + offset_s + drift_ppm * 1e-6 * (robot_time - t_ref)

with t_ref the first joint timestamp (s). The offset and drift are found
without the tracker-to-robot transform, from the tool speed, which both
frames agree on: the speed from nominal FK of the joint stream against the
speed of the tracker's points. A normalised cross-correlation over all lags
(partial overlap allowed) gives the coarse offset; a robust least-squares fit
of the speeds per window refines it below one sample, and a line through the
window offsets gives the drift; a last fit over all samples polishes both.
The coarse stage samples both speeds on a 10 Hz grid (``GRID_S``) from each
stream's first sample up to its last; a lag with fewer than 100 common
samples (or a fifth of the shorter grid, if more) scores -1, and the peak
must beat the best other local maximum more than 2 s away by
``min_peak_ratio``. The drift windows are min(``window_s``, a quarter of the
joint stream) long, from the first tracker sample inside the joint stream; a
window is timed when at least 20 of its tracker samples move faster than
10 mm/s, and the line through the window offsets needs 3 windows.

Joint angles are then resampled at the tracker's timestamps (unwrapped,
linear, never extrapolated, never across a gap in the joint stream longer
than ``max_joint_gap_s``), and the static points are the tracker samples whose
tool speed is below ``speed_threshold_mm_s`` by both witnesses: the tracker
(the smaller of its backward and forward one-sided speeds, ``static_speed``)
and the robot (the nominal-FK speed of the joint stream, a local slope over
+-16 ms, ``local_speed``). At 10 Hz the tracker alone cannot tell the last
0.1 s of a move from the dwell after it; the dense joint stream can, and the
tracker's confirmation keeps beam blunders out of the static set.

Before all this, single outliers are dropped from each stream and counted
(``SyncResult.counts``: joints_outliers, tracker_outliers), so that one bad
sample cannot fail or distort the whole run: a lone jump in time (a sample
more than ``ISOLATION_S`` and 100 median steps from both its neighbours in
time), a tool point more than ``JUMP_M`` from the median of the five samples
around it (of the tracker's points, or of the joints' nominal FK), and a
tracker point at exactly (0, 0, 0) (a lost lock). Each stream may span at
most ``MAX_SPAN_S``.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, replace
from itertools import pairwise
from pathlib import Path

import numpy as np
from scipy import ndimage, optimize, signal

from calib_lib.errors import DatasetError
from calib_lib.files import check_apart, staged_folder
from calib_lib.io.channels import mean_by_group
from calib_lib.io.records import Channels
from calib_lib.paper import STATIC_SPEED_MM_S
from calib_lib.robot import kinematics

GRID_S = 0.1  # correlation grid step (s): the tracker's 10 Hz
ISOLATION_S = 1.0  # a sample this far (and 100 median steps) from both neighbours is lone (s)
ISOLATION_STEPS = 100
JUMP_M = 0.5  # farther than any arm's tool moves in the 5 samples around a sample (m)
MAX_SPAN_S = 86400.0  # longest stream (s): a day of recording
OUTPUT_KIND = "static-dataset"  # the .calib-output marker of a folder written by save


@dataclass(frozen=True)
class SyncSettings:
    """Settings of the synchronisation and static extraction.

    speed_threshold_mm_s: static when the tracker speed is below this (mm/s).
    trim_samples: samples dropped at each edge of a static run (settling);
        0 by default: the robot's speed is local to +-16 ms, so the edge
        samples of a dwell are already at rest.
    min_run: shortest static run kept after trimming (samples); 3 by default,
        so that a single slow sample inside a move is not taken for a dwell.
    max_joint_gap_s: joint samples further apart than this are not bridged (s).
    estimate_drift: fit a linear clock drift (ppm) from windowed offsets.
    window_s: window length for the drift estimate (s, robot clock).
    min_correlation: the speeds must correlate at least this well at the
        peak (matching streams reach 0.98 and more, unrelated ones about 0.6).
    min_peak_ratio: the peak must exceed the best other local maximum more
        than 2 s away by this factor, or the offset is ambiguous (a program
        of identical moves, for example).
    min_static: fewer static points than this is an error.
    average_dwells: replace each static run by its mean (one sample per group).
    """

    speed_threshold_mm_s: float = STATIC_SPEED_MM_S
    trim_samples: int = 0
    min_run: int = 3
    max_joint_gap_s: float = 0.05
    estimate_drift: bool = True
    window_s: float = 60.0
    min_correlation: float = 0.8
    min_peak_ratio: float = 1.05
    min_static: int = 0
    average_dwells: bool = False


@dataclass(frozen=True)
class ClockFit:
    """Clock offset (s) and drift (ppm) with the evidence behind them."""

    offset_s: float
    drift_ppm: float
    t_ref_s: float
    peak_ratio: float
    lags_s: np.ndarray = field(repr=False)
    correlation: np.ndarray = field(repr=False)
    window_centres_s: np.ndarray = field(repr=False)
    window_offsets_s: np.ndarray = field(repr=False)

    def tracker_time(self, robot_time):
        """Tracker-clock time of robot-clock times (s)."""
        robot_time = np.asarray(robot_time, dtype=float)
        return robot_time + self.offset_s + self.drift_ppm * 1e-6 * (robot_time - self.t_ref_s)

    def robot_time(self, tracker_time):
        """Robot-clock time of tracker-clock times (s), the inverse map."""
        tracker_time = np.asarray(tracker_time, dtype=float)
        scale = 1.0 + self.drift_ppm * 1e-6
        return self.t_ref_s + (tracker_time - self.offset_s - self.t_ref_s) / scale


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


# --- speeds -----------------------------------------------------------------


def _interp_positions(t_query, t, xyz):
    return np.column_stack([np.interp(t_query, t, xyz[:, k]) for k in range(3)])


def central_speed(t, xyz, max_span_s: float = 0.25) -> np.ndarray:
    """Speed (m/s) from the neighbours' positions; NaN where a neighbour is missing."""
    speed = np.full(len(t), np.nan)
    if len(t) < 3:
        return speed
    span = t[2:] - t[:-2]
    ok = span <= max_span_s
    distance = np.linalg.norm(xyz[2:] - xyz[:-2], axis=1)
    speed[1:-1][ok] = distance[ok] / span[ok]
    return speed


def static_speed(t, xyz, max_step_s: float = 0.15) -> np.ndarray:
    """Speed (m/s) for the static test: the smaller of the two one-sided speeds.

    At the first sample of a dwell the backward difference still sees the end
    of the move, the forward one does not; inside a move both are large.
    """
    step = np.diff(t)
    one_sided = np.linalg.norm(np.diff(xyz, axis=0), axis=1) / step
    one_sided[step > max_step_s] = np.nan
    backward = np.concatenate([[np.nan], one_sided])
    forward = np.concatenate([one_sided, [np.nan]])
    return np.fmin(backward, forward)


def local_speed(t_query, t, xyz, half_width_s: float, points: int = 7) -> np.ndarray:
    """Speed (m/s) at t_query: least-squares slope of xyz over +-half_width_s.

    For the dense joint stream: the slope over several samples keeps encoder
    noise small, the short window keeps the speed local in time.
    """
    u = np.linspace(-half_width_s, half_width_s, points)
    slope = sum(uj * _interp_positions(t_query + uj, t, xyz) for uj in u) / np.sum(u**2)
    return np.linalg.norm(slope, axis=1)


def _robot_speed_at(tracker_t, clock_offset, drift_ppm, t_ref, joint_t, positions):
    """Robot tool speed at tracker samples, with the tracker's own differencing: in m per
    second of the tracker's clock, which runs 1 + drift_ppm 1e-6 times the robot's.

    All times (s) on one origin; clock_offset (s) and drift_ppm as in the module doc.
    NaN where a neighbour's robot time lies outside the joint stream (never extrapolated).
    """
    robot_t = t_ref + (tracker_t - clock_offset - t_ref) / (1.0 + drift_ppm * 1e-6)
    at = _interp_positions(robot_t, joint_t, positions)
    at[(robot_t < joint_t[0]) | (robot_t > joint_t[-1])] = np.nan
    return central_speed(tracker_t, at, np.inf)


# --- clock offset and drift -------------------------------------------------


def _on_grid(t, values, grid, max_gap_s: float) -> np.ndarray:
    """Values at grid times, NaN outside the data and across gaps longer than max_gap_s."""
    out = np.interp(grid, t, values)
    index = np.searchsorted(t, grid)
    inside = (index > 0) & (index < len(t))
    gap = np.full(len(grid), np.inf)
    gap[inside] = t[index[inside]] - t[index[inside] - 1]
    out[~inside | (gap > max_gap_s) | ~np.isfinite(out)] = np.nan
    return out


def _masked_correlation(a, b, min_overlap: int):
    """Pearson correlation of a and b at every lag (b shifted by lag against a)."""
    ma, mb = np.isfinite(a).astype(float), np.isfinite(b).astype(float)
    a, b = np.nan_to_num(a), np.nan_to_num(b)

    def xc(u, v):
        return signal.correlate(v, u, mode="full", method="fft")

    n = np.rint(xc(ma, mb))
    sa, sb, sab = xc(a, mb), xc(ma, b), xc(a, b)
    saa, sbb = xc(a * a, mb), xc(ma, b * b)
    with np.errstate(invalid="ignore", divide="ignore"):
        cov = sab - sa * sb / n
        var = (saa - sa**2 / n) * (sbb - sb**2 / n)
        r = cov / np.sqrt(var)
    r[(n < min_overlap) | ~np.isfinite(r)] = -1.0
    lags = np.arange(-(len(a) - 1), len(b))
    return lags, r


def _peak_ratio(r, peak: int, exclusion: int) -> float:
    """Main peak over the highest other local maximum more than ``exclusion`` lags away."""
    maxima, _ = signal.find_peaks(r)
    others = r[maxima[np.abs(maxima - peak) > exclusion]]
    second = others.max() if others.size else -1.0
    return float(r[peak] / second) if second > 0 else float("inf")


def _fit_offset(
    tracker_t, tracker_speed, joint_t, positions, start, drift_ppm=0.0, fit_drift=False
):
    """Robust least-squares fit of offset (s) and optionally drift (ppm) of the speeds.

    Times are relative to t_ref (s), so that steps of a microsecond resolve;
    the offset is fitted as a correction to ``start`` in ms.
    """
    valid = np.isfinite(tracker_speed)

    def residual(x):
        drift = x[1] if fit_drift else drift_ppm
        model = _robot_speed_at(tracker_t, start + x[0] * 1e-3, drift, 0.0, joint_t, positions)
        res = model - tracker_speed
        res[~valid | ~np.isfinite(res)] = 0.0
        return res

    x0 = [0.0, drift_ppm] if fit_drift else [0.0]
    fit = optimize.least_squares(
        residual, x0, loss="soft_l1", f_scale=2e-3, diff_step=1e-3, x_scale=[5.0, 10.0][: len(x0)]
    )
    return start + fit.x[0] * 1e-3, (fit.x[1] if fit_drift else drift_ppm)


def estimate_clock(
    joint_t, joint_q, tracker_t, tracker_xyz, robot, settings=SyncSettings(), path=None
) -> ClockFit:
    """Offset and drift between the robot and tracker clocks (see module doc)."""
    t_ref = float(joint_t[0])
    joint_t, tracker_t = joint_t - t_ref, tracker_t - t_ref
    positions = kinematics.fk(robot, joint_q)
    grid_r = np.arange(joint_t[0], joint_t[-1], GRID_S)
    grid_t = np.arange(tracker_t[0], tracker_t[-1], GRID_S)
    if len(grid_r) < 20 or len(grid_t) < 20:
        raise DatasetError(
            path,
            f"streams too short to synchronise ({len(grid_r)} and "
            f"{len(grid_t)} samples at {1 / GRID_S:.0f} Hz)",
        )
    speed_r = np.linalg.norm(
        np.gradient(_interp_positions(grid_r, joint_t, positions), GRID_S, axis=0), axis=1
    )
    speed_r[~np.isfinite(_on_grid(joint_t, joint_t, grid_r, settings.max_joint_gap_s))] = np.nan
    tracker_speed = central_speed(tracker_t, tracker_xyz)
    # no gap limit of its own: across a tracker gap of more than 0.25 s both samples
    # around it have no central speed, so the grid points between them are NaN already
    speed_t = _on_grid(tracker_t, tracker_speed, grid_t, np.inf)
    min_overlap = max(int(0.2 * min(len(grid_r), len(grid_t))), 100)
    lags, r = _masked_correlation(speed_r, speed_t, min_overlap)
    peak = int(np.argmax(r))
    if not np.any(r > -1.0):  # -1: too few common samples at that lag
        raise DatasetError(
            path,
            f"no clock offset gives the joint and tracker streams {min_overlap} common "
            f"samples at {1 / GRID_S:.0f} Hz with motion ({min_overlap * GRID_S:g} s): the "
            "streams are too short, or the robot does not move",
        )
    ratio = _peak_ratio(r, peak, exclusion=int(2.0 / GRID_S))
    lags_s = tracker_t[0] + lags * GRID_S  # tracker minus joint grid time (joint_t[0] = 0)
    if r[peak] < settings.min_correlation or ratio < settings.min_peak_ratio:
        raise DatasetError(
            path,
            f"no clear correlation peak between the robot and tracker speeds (peak "
            f"correlation {r[peak]:.2f}, needs {settings.min_correlation}; peak ratio "
            f"{ratio:.2f}, needs {settings.min_peak_ratio}): the streams do not overlap in "
            "time, or come from different runs",
        )
    offset, drift = _fit_offset(tracker_t, tracker_speed, joint_t, positions, float(lags_s[peak]))
    centres, offsets = np.array([]), np.array([])
    if settings.estimate_drift:
        window = min(settings.window_s, (joint_t[-1] - joint_t[0]) / 4)
        centres, offsets = _window_offsets(
            tracker_t, tracker_speed, joint_t, positions, offset, window
        )
        start = _drift_start(centres, offsets, offset)
        offset, drift = _fit_offset(
            tracker_t, tracker_speed, joint_t, positions, *start, fit_drift=True
        )
    return ClockFit(float(offset), float(drift), t_ref, ratio, lags_s, r, centres + t_ref, offsets)


def _drift_start(centres, offsets, offset):
    """Start (offset s, drift ppm) of the final fit: the line through the windows' offsets
    (times s from t_ref) when at least 3 windows were timed, else (offset, 0)."""
    if len(centres) < 3:
        return offset, 0.0
    slope, intercept = np.polyfit(centres, offsets, 1)
    return intercept, slope * 1e6


def _window_offsets(tracker_t, tracker_speed, joint_t, positions, offset, window_s):
    """Offsets (s) fitted in windows of window_s along the robot clock; times from t_ref."""
    robot_t = tracker_t - offset
    inside = (robot_t >= joint_t[0]) & (robot_t <= joint_t[-1])
    if not inside.any():
        return np.array([]), np.array([])
    edges = np.arange(robot_t[inside][0], robot_t[inside][-1] + window_s, window_s)
    centres, offsets = [], []
    for lo, hi in pairwise(edges):
        sel = inside & (robot_t >= lo) & (robot_t < hi)
        if np.count_nonzero(sel & (tracker_speed > 0.01)) < 20:
            continue  # too little motion in this window to time it
        fitted, _ = _fit_offset(tracker_t[sel], tracker_speed[sel], joint_t, positions, offset)
        centres.append(0.5 * (lo + hi))
        offsets.append(fitted)
    return np.array(centres), np.array(offsets)


# --- resampling and static points --------------------------------------------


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


def _robot_speed(joints, robot, robot_t, half_width_s: float = 0.016) -> np.ndarray:
    """Nominal-FK tool speed (m/s) at robot times; NaN where the window leaves the stream."""
    speed = local_speed(robot_t, joints.t, kinematics.fk(robot, joints.q), half_width_s)
    inside = (robot_t - half_width_s >= joints.t[0]) & (robot_t + half_width_s <= joints.t[-1])
    speed[~inside] = np.nan
    return speed


def lone_samples(t: np.ndarray) -> np.ndarray:
    """Mask of samples (t sorted, s) far in time from both neighbours: lone wrong stamps."""
    gap = np.diff(t)
    if not gap.size:
        return np.zeros(len(t), dtype=bool)
    limit = max(ISOLATION_S, ISOLATION_STEPS * float(np.median(gap)))
    before, after = np.concatenate([[np.inf], gap]), np.concatenate([gap, [np.inf]])
    return (before > limit) & (after > limit)


def position_jumps(xyz: np.ndarray) -> np.ndarray:
    """Mask of points (N, 3) m more than JUMP_M from the median of the 5 around them."""
    if len(xyz) < 5:
        return np.zeros(len(xyz), dtype=bool)
    median = ndimage.median_filter(xyz, size=(5, 1), mode="mirror")
    return np.linalg.norm(xyz - median, axis=1) > JUMP_M


def without_outliers(joints, tracker, robot):
    """(joints, tracker, kept tracker mask) without the single outliers of the module doc."""
    keep_j = ~lone_samples(joints.t)
    keep_j[keep_j] = ~position_jumps(kinematics.fk(robot, joints.q[keep_j]))
    keep_t = ~lone_samples(tracker.t) & ~np.all(tracker.xyz == 0.0, axis=1)
    keep_t[keep_t] = ~position_jumps(tracker.xyz[keep_t])
    for stream, keep in ((joints, keep_j), (tracker, keep_t)):
        span = float(np.ptp(stream.t[keep])) if keep.any() else 0.0
        if span > MAX_SPAN_S:
            raise DatasetError(
                stream.path,
                f"the stream spans {span:.4g} s, more than {MAX_SPAN_S:g} s (a day); "
                "split the recording",
            )
    joints = replace(joints, t=joints.t[keep_j], q=joints.q[keep_j])
    return joints, tracker.subset(keep_t), keep_t


def synchronize(joints, tracker, robot, settings: SyncSettings = SyncSettings()) -> SyncResult:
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
        settings.speed_threshold_mm_s * 1e-3,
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
            f"{settings.speed_threshold_mm_s} mm/s), {settings.min_static} "
            "are needed",
        )
    speed_read = np.full(len(kept), np.nan)
    speed_read[kept] = speed
    static_read = np.zeros(len(kept), dtype=bool)
    static_read[kept] = static
    return SyncResult(
        clock, time, q_s, xyz, grp, counts, settings, speed_read, static_read, channels
    )


ARRAYS = "sync_arrays.npz"


def save(result: SyncResult, dataset, folder) -> Path:
    """Write the static dataset of a synchronised recording as ``folder``.

    The folder holds poses.csv (time on the tracker clock in s, q1..q6 in rad,
    x, y, z in mm, group), dataset.yaml (kind static, the recording's name),
    sync.json (``SyncResult.summary``, the settings and the recording's folder)
    and sync_arrays.npz (everything else ``load`` needs to rebuild the result).
    It is staged and published by ``calib_lib.files.staged_folder`` (kind
    ``static-dataset``): it replaces only an earlier static dataset written
    here, and never is, contains or lies inside the recording's files.
    """
    from calib_lib import io

    final = Path(folder)
    check_apart(final, [dataset.folder, *dataset.input_files])
    with staged_folder(final, OUTPUT_KIND, replace=True) as tmp:
        io.write_poses(
            tmp / "poses.csv",
            result.q,
            result.xyz,
            group=result.group,
            time=result.time,
            angle_unit="rad",
            length_unit="mm",
            channels=result.channels,
        )
        spec = {
            "name": dataset.name,
            "kind": "static",
            "robot": dataset.spec["robot"],
            "poses": {"file": "poses.csv", "angle_unit": "rad", "length_unit": "mm"},
            "source": dataset.source,
        }
        for key in ("tool_offset_m", "citation"):
            if dataset.spec.get(key) is not None:
                spec[key] = dataset.spec[key]
        robot_path = Path(str(spec["robot"]))
        if not robot_path.is_absolute() and (dataset.folder / robot_path).is_file():
            spec["robot"] = str((dataset.folder / robot_path).resolve())
        io.write_dataset_yaml(tmp, spec)
        summary = result.summary() | {
            "settings": asdict(result.settings),
            "synchronised_from": str(dataset.folder),
        }
        (tmp / "sync.json").write_text(json.dumps(summary, indent=2) + "\n")
        np.savez(tmp / ARRAYS, **_arrays(result))
    return final


def _arrays(result: SyncResult) -> dict[str, np.ndarray]:
    clock = result.clock
    return {
        "lags_s": clock.lags_s,
        "correlation": clock.correlation,
        "window_centres_s": clock.window_centres_s,
        "window_offsets_s": clock.window_offsets_s,
        "time": result.time,
        "q": result.q,
        "xyz": result.xyz,
        "group": result.group,
        "tracker_speed": result.tracker_speed,
        "static": result.static,
    } | {
        f"channel_{name}": values
        for name, values in result.channels.as_dict().items()
        if values is not None
    }


def load(folder) -> SyncResult:
    """The SyncResult that ``save`` wrote into ``folder`` (DatasetError when unreadable)."""
    folder = Path(folder)
    try:
        summary = json.loads((folder / "sync.json").read_text(encoding="utf-8"))
        with np.load(folder / ARRAYS, allow_pickle=False) as data:
            arrays = {key: data[key] for key in data.files}
        clock = ClockFit(
            summary["offset_s"],
            summary["drift_ppm"],
            summary["t_ref_s"],
            summary["peak_ratio"],
            *(
                arrays.pop(k)
                for k in ("lags_s", "correlation", "window_centres_s", "window_offsets_s")
            ),
        )
        settings = SyncSettings(**summary["settings"])
        return SyncResult(
            clock,
            arrays["time"],
            arrays["q"],
            arrays["xyz"],
            arrays["group"],
            summary["counts"],
            settings,
            arrays["tracker_speed"],
            arrays["static"],
            Channels(
                **{k[len("channel_") :]: v for k, v in arrays.items() if k.startswith("channel_")}
            ),
        )
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise DatasetError(
            folder, f"not a synchronised static dataset of calib sync ({err})"
        ) from None
