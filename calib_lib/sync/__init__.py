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
tool speed is below ``threshold_mm_s`` by both witnesses: the tracker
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

Modules: ``settings`` (``SyncSettings``), ``speeds`` (the two streams' tool
speeds), ``clock`` (offset and drift), ``outliers`` (single outliers dropped),
``static`` (resampling and static points: ``synchronize``), ``storage``
(``save`` and ``load`` of a static dataset folder).
"""

from calib_lib.sync import clock, speeds, storage
from calib_lib.sync.clock import GRID_S, ClockFit, estimate_clock
from calib_lib.sync.outliers import (
    ISOLATION_S,
    ISOLATION_STEPS,
    JUMP_M,
    MAX_SPAN_S,
    lone_samples,
    position_jumps,
    without_outliers,
)
from calib_lib.sync.settings import DEFAULTS, SyncSettings
from calib_lib.sync.speeds import central_speed, local_speed, static_speed
from calib_lib.sync.static import SyncResult, resample_joints, static_runs, synchronize
from calib_lib.sync.storage import ARRAYS, OUTPUT_KIND, load, save

# the white-box tests' helpers (tests/unit/sync/test_sync.py), by their names in the former sync.py
_drift_start, _fit_offset, _on_grid = clock._drift_start, clock._fit_offset, clock._on_grid
_peak_ratio, _window_offsets = clock._peak_ratio, clock._window_offsets
_robot_speed, _robot_speed_at = speeds._robot_speed, clock._robot_speed_at
_arrays = storage._arrays

__all__ = [
    "ARRAYS",
    "DEFAULTS",
    "GRID_S",
    "ISOLATION_S",
    "ISOLATION_STEPS",
    "JUMP_M",
    "MAX_SPAN_S",
    "OUTPUT_KIND",
    "ClockFit",
    "SyncResult",
    "SyncSettings",
    "central_speed",
    "estimate_clock",
    "load",
    "local_speed",
    "lone_samples",
    "position_jumps",
    "resample_joints",
    "save",
    "static_runs",
    "static_speed",
    "synchronize",
    "without_outliers",
]
