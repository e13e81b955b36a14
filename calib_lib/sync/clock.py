"""The clock offset (s) and drift (ppm) between the robot and the tracker (see the package doc)."""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import pairwise

import numpy as np
from scipy import optimize

from calib_lib.errors import DatasetError
from calib_lib.robot import kinematics
from calib_lib.sync.settings import DEFAULTS
from calib_lib.sync.speeds import _interp_positions, central_speed

GRID_S = 0.1  # correlation grid step (s): the tracker's 10 Hz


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
        return robot_time(tracker_time, self.offset_s, self.drift_ppm, self.t_ref_s)


def robot_time(tracker_t, offset_s, drift_ppm, t_ref_s):
    """Robot-clock time (s) of tracker-clock times (s): the package doc's clock map inverted."""
    return t_ref_s + (tracker_t - offset_s - t_ref_s) / (1.0 + drift_ppm * 1e-6)


def _robot_speed_at(tracker_t, clock_offset, drift_ppm, t_ref, joint_t, positions):
    """Robot tool speed at tracker samples, with the tracker's own differencing: in m per
    second of the tracker's clock, which runs 1 + drift_ppm 1e-6 times the robot's.

    All times (s) on one origin; clock_offset (s) and drift_ppm as in the package doc.
    NaN where a neighbour's robot time lies outside the joint stream (never extrapolated).
    """
    robot_t = robot_time(tracker_t, clock_offset, drift_ppm, t_ref)
    at = _interp_positions(robot_t, joint_t, positions)
    at[(robot_t < joint_t[0]) | (robot_t > joint_t[-1])] = np.nan
    return central_speed(tracker_t, at, np.inf)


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
    from scipy import signal  # 1 s of imports (it brings scipy.stats): only when a clock is fitted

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
    from scipy import signal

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
    joint_t, joint_q, tracker_t, tracker_xyz, robot, settings=DEFAULTS, path=None
) -> ClockFit:
    """Offset and drift between the robot and tracker clocks (see the package doc)."""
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
