"""Single outliers dropped from each stream before synchronising (see the package doc)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy import ndimage

from calib_lib.errors import DatasetError
from calib_lib.robot import kinematics

ISOLATION_S = 1.0  # a sample this far (and 100 median steps) from both neighbours is lone (s)
ISOLATION_STEPS = 100
JUMP_M = 0.5  # farther than any arm's tool moves in the 5 samples around a sample (m)
MAX_SPAN_S = 86400.0  # longest stream (s): a day of recording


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
    """(joints, tracker, kept tracker mask) without the single outliers of the package doc."""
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
