"""Figures 6-11 of the paper: positions and errors of the static points per axis."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from calib_lib.plots.style import finish

AXIS_INDEX = {"x": 0, "y": 1, "z": 2}


def _series(uncalibrated, calibrated):
    """(label, positions) of the models drawn; a skipped calibration (None) is left out."""
    series = [("uncalibrated FK", uncalibrated)]
    return series + ([] if calibrated is None else [("calibrated FK", calibrated)])


def axis_positions(measured, uncalibrated, calibrated, axis: str, figure: int):
    """Figures 6-8: one coordinate of the static points (mm) against sample index."""
    k = AXIS_INDEX[axis]
    fig, ax = plt.subplots(figsize=(10, 3.8))
    index = np.arange(len(measured))
    ax.plot(index, measured[:, k] * 1e3, "k.-", lw=0.8, ms=4, label="laser tracker")
    for (label, xyz), style, ms in zip(
        _series(uncalibrated, calibrated), ("C3x", "C0+"), (4, 5), strict=False
    ):
        ax.plot(index, xyz[:, k] * 1e3, style, ms=ms, label=label)
    title = f"Figure {figure}: robot positions, {axis}-axis"
    return finish(fig, ax, "static sample index", f"{axis} (mm)", title)


def axis_errors(measured, uncalibrated, calibrated, axis: str, figure: int):
    """Figures 9-11: position error along one axis (um) against sample index."""
    k = AXIS_INDEX[axis]
    fig, ax = plt.subplots(figsize=(10, 3.8))
    index = np.arange(len(measured))
    for (label, xyz), style in zip(
        _series(uncalibrated, calibrated), ("C3.-", "C0.-"), strict=False
    ):
        ax.plot(index, (xyz[:, k] - measured[:, k]) * 1e6, style, lw=0.8, ms=3, label=label)
    ax.axhline(0.0, color="0.5", lw=0.6)
    title = f"Figure {figure}: position error, {axis}-axis"
    return finish(fig, ax, "static sample index", f"error in {axis} (um)", title)
