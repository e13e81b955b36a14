"""Figures of the workbook. Each function draws on the axes it is given or returns a figure;
none writes files."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from calib_lib import kinematics, sync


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
        result.settings.speed_threshold_mm_s,
        color="C0",
        ls="--",
        lw=0.8,
        label=f"threshold {result.settings.speed_threshold_mm_s} mm/s",
    )
    ax.set_xlabel("time since the first tracker sample (s)")
    ax.set_ylabel("speed (mm/s)")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    return fig


AXIS_INDEX = {"x": 0, "y": 1, "z": 2}


def axis_positions(measured, uncalibrated, calibrated, axis: str, figure: int):
    """Figures 6-8: one coordinate of the static points (mm) against sample index."""
    k = AXIS_INDEX[axis]
    fig, ax = plt.subplots(figsize=(10, 3.8))
    index = np.arange(len(measured))
    ax.plot(index, measured[:, k] * 1e3, "k.-", lw=0.8, ms=4, label="laser tracker")
    ax.plot(index, uncalibrated[:, k] * 1e3, "C3x", ms=4, label="uncalibrated FK")
    ax.plot(index, calibrated[:, k] * 1e3, "C0+", ms=5, label="calibrated FK")
    ax.set_xlabel("static sample index")
    ax.set_ylabel(f"{axis} (mm)")
    ax.set_title(f"Figure {figure}: robot positions, {axis}-axis")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def axis_errors(measured, uncalibrated, calibrated, axis: str, figure: int):
    """Figures 9-11: position error along one axis (um) against sample index."""
    k = AXIS_INDEX[axis]
    fig, ax = plt.subplots(figsize=(10, 3.8))
    index = np.arange(len(measured))
    ax.plot(
        index,
        (uncalibrated[:, k] - measured[:, k]) * 1e6,
        "C3.-",
        lw=0.8,
        ms=3,
        label="uncalibrated FK",
    )
    ax.plot(
        index,
        (calibrated[:, k] - measured[:, k]) * 1e6,
        "C0.-",
        lw=0.8,
        ms=3,
        label="calibrated FK",
    )
    ax.axhline(0.0, color="0.5", lw=0.6)
    ax.set_xlabel("static sample index")
    ax.set_ylabel(f"error in {axis} (um)")
    ax.set_title(f"Figure {figure}: position error, {axis}-axis")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def grid_mse(table):
    """Cross-validated MSE of the (gamma, lambda) grid as a heat map (log10 of um^2)."""
    pivot = table.pivot_table(index="log2_gamma", columns="log2_lam", values="mse")
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    image = ax.imshow(
        np.log10(pivot.to_numpy() * 1e12), origin="lower", aspect="auto", cmap="viridis"
    )
    ax.set_xticks(range(pivot.shape[1]), [f"{v:g}" for v in pivot.columns])
    ax.set_yticks(range(pivot.shape[0]), [f"{v:g}" for v in pivot.index])
    ax.set_xlabel("log2 lambda")
    ax.set_ylabel("log2 gamma")
    fig.colorbar(image, ax=ax, label="log10 CV MSE (um^2)")
    fig.tight_layout()
    return fig
