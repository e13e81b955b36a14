"""``SyncSettings``: the settings of the synchronisation and static extraction, validated."""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Integral, Real

from calib_lib.errors import UsageError
from calib_lib.paper import STATIC_SPEED_MM_S


@dataclass(frozen=True)
class SyncSettings:
    """Settings of the synchronisation and static extraction.

    threshold_mm_s: static when the tracker speed is below this (mm/s).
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

    threshold_mm_s: float = STATIC_SPEED_MM_S
    trim_samples: int = 0
    min_run: int = 3
    max_joint_gap_s: float = 0.05
    estimate_drift: bool = True
    window_s: float = 60.0
    min_correlation: float = 0.8
    min_peak_ratio: float = 1.05
    min_static: int = 0
    average_dwells: bool = False

    def __post_init__(self):
        """UsageError naming the first field out of its range."""
        _number("threshold_mm_s", self.threshold_mm_s, 0.0, 1e3, "a speed in mm/s")
        _whole("trim_samples", self.trim_samples, 0)
        _whole("min_run", self.min_run, 1)
        _number("max_joint_gap_s", self.max_joint_gap_s, 0.0, math.inf, "a time in s")
        _flag("estimate_drift", self.estimate_drift)
        _number("window_s", self.window_s, 0.0, math.inf, "a time in s")
        _number("min_correlation", self.min_correlation, -1.0, 1.0, "a correlation", top=True)
        _number("min_peak_ratio", self.min_peak_ratio, 1.0, math.inf, "a ratio", bottom=True)
        _whole("min_static", self.min_static, 0)
        _flag("average_dwells", self.average_dwells)


def _number(name, value, low, high, what, bottom=False, top=False) -> None:
    """A finite real in (low, high), closed at low with bottom and at high with top."""
    ok = isinstance(value, Real) and not isinstance(value, bool) and math.isfinite(value)
    if ok:
        ok = (value >= low if bottom else value > low) and (value <= high if top else value < high)
    if not ok:
        interval = f"{'[' if bottom else '('}{low:g}, {high:g}{']' if top else ')'}"
        raise UsageError(f"{name}: {what}, finite and in {interval}, got {value!r}")


def _whole(name, value, low: int) -> None:
    """A whole number of at least low."""
    if isinstance(value, bool) or not isinstance(value, Integral) or value < low:
        raise UsageError(f"{name}: a whole number of at least {low}, got {value!r}")


def _flag(name, value) -> None:
    """True or False."""
    if not isinstance(value, bool):
        raise UsageError(f"{name}: True or False, got {value!r}")


DEFAULTS = SyncSettings()
