"""Figures of the synchronisation: tool speeds, clock correlation, static samples."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from calib_lib import sync
from calib_lib.robot import kinematics


def robot_speed(joints, robot) -> tuple[np.ndarray, np.ndarray]:
    """Tool speed from nominal FK of the joint stream: times (s, robot clock), speed (mm/s)."""
    positions = kinematics.fk(robot, joints.q)
    return joints.t, sync.central_speed(joints.t, positions, np.inf) * 1e3


def speed_alignment(joints, tracker, robot, result: sync.SyncResult, window_s: float = 60.0):
    """Speeds before and after alignment: two panels over the first window_s seconds."""
    t_r, v_r = robot_speed(joints, robot)
    v_t = sync.central_speed(tracker.t, tracker.xyz) * 1e3
    fig, (before, after) = plt.subplots(2, 1, figsize=(10, 5.5), sharey=True)
    start = tracker.t[0]
    before.plot(t_r - t_r[0], v_r, lw=0.8, label="robot (nominal FK), robot clock")
    before.plot(tracker.t - start, v_t, lw=0.8, label="tracker, tracker clock")
    before.set_title("Before alignment: each stream on its own clock, from its first sample")
    shifted = result.clock.tracker_time(t_r)
    keep = (shifted >= start) & (shifted <= start + window_s)
    after.plot(shifted[keep] - start, v_r[keep], lw=0.8, label="robot, shifted to tracker clock")
    tk = tracker.t - start <= window_s
    after.plot(tracker.t[tk] - start, v_t[tk], ".", ms=3, label="tracker")
    after.set_title(
        f"After alignment (offset {result.clock.offset_s:.4f} s, "
        f"drift {result.clock.drift_ppm:.1f} ppm), first {window_s:.0f} s"
    )
    for ax in (before, after):
        ax.set_ylabel("tool speed (mm/s)")
        ax.legend(loc="upper right", fontsize=8)
    before.set_xlim(0, window_s * 3)
    after.set_xlabel("time since first sample (s)")
    fig.tight_layout()
    return fig


def correlation_curve(clock: sync.ClockFit):
    """Normalised cross-correlation of the speeds against the clock offset."""
    fig, (full, zoom) = plt.subplots(1, 2, figsize=(10, 3.5))
    valid = clock.correlation > -1
    for ax in (full, zoom):
        ax.plot(clock.lags_s[valid], clock.correlation[valid], lw=0.8)
        ax.axvline(clock.offset_s, color="C3", lw=0.8, ls="--")
        ax.set_xlabel("offset: tracker time - robot time (s)")
    full.set_ylabel("correlation of speeds")
    full.set_title(f"All lags (peak ratio {clock.peak_ratio:.2f})")
    zoom.set_xlim(clock.offset_s - 3, clock.offset_s + 3)
    zoom.set_title(f"Around the peak: offset {clock.offset_s:.4f} s")
    fig.tight_layout()
    return fig


def static_timeline(tracker, result: sync.SyncResult):
    """The static test's tool speed over time with the static samples marked."""
    fig, ax = plt.subplots(figsize=(10, 3.5))
    t = tracker.t - tracker.t[0]
    ax.semilogy(
        t,
        np.maximum(result.tracker_speed * 1e3, 1e-3),
        lw=0.6,
        color="0.5",
        label="tool speed of the static test",
    )
    ax.semilogy(
        t[result.static],
        np.maximum(result.tracker_speed[result.static] * 1e3, 1e-3),
        ".",
        color="C3",
        ms=3,
        label=f"static ({result.counts['static']})",
    )
    ax.axhline(
        result.settings.threshold_mm_s,
        color="C0",
        ls="--",
        lw=0.8,
        label=f"threshold {result.settings.threshold_mm_s} mm/s",
    )
    ax.set_xlabel("time since the first tracker sample (s)")
    ax.set_ylabel("speed (mm/s)")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    return fig
