"""Figures 6-11 of the paper: positions and errors of the static points per axis."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from calib_lib.plots.style import finish

AXIS_INDEX = {"x": 0, "y": 1, "z": 2}


def axis_positions(measured, uncalibrated, calibrated, axis: str, figure: int):
    """Figures 6-8: one coordinate of the static points (mm) against sample index."""
    k = AXIS_INDEX[axis]
    fig, ax = plt.subplots(figsize=(10, 3.8))
    index = np.arange(len(measured))
    ax.plot(index, measured[:, k] * 1e3, "k.-", lw=0.8, ms=4, label="laser tracker")
    ax.plot(index, uncalibrated[:, k] * 1e3, "C3x", ms=4, label="uncalibrated FK")
    ax.plot(index, calibrated[:, k] * 1e3, "C0+", ms=5, label="calibrated FK")
    return finish(
        fig,
        ax,
        "static sample index",
        f"{axis} (mm)",
        f"Figure {figure}: robot positions, {axis}-axis",
    )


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
    return finish(
        fig,
        ax,
        "static sample index",
        f"error in {axis} (um)",
        f"Figure {figure}: position error, {axis}-axis",
    )
