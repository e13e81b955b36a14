"""Accuracy studies: errors against the number of poses, compensation errors."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from calib_lib.plots.style import finish


def pose_count(frame):
    """Held-out mean 3D error against the number of waypoints, one line per model."""
    fig, ax = plt.subplots(figsize=(7, 3.8))
    for model, part in frame.groupby("model", sort=False):
        style = "k--" if model == "noise_floor" else "o-"
        ax.plot(part["waypoints"], part["mean3d_um"], style, ms=4, label=model)
    ax.set_xscale("log")
    ax.set_yscale("log")
    counts = sorted(set(frame["waypoints"]))
    ax.set_xticks(counts, [str(c) for c in counts])
    ax.minorticks_off()
    return finish(
        fig,
        ax,
        "waypoints measured",
        "held-out mean 3D error (um)",
        "Pose-count study (simulated, grouped 10-fold)",
        grid=True,
    )


def compensation(errors: dict):
    """Histograms of the 3D positioning errors (um), one per label."""
    fig, ax = plt.subplots(figsize=(7, 3.4))
    top = max(float(np.max(e)) for e in errors.values())
    bins = np.linspace(0, top, 40)
    for label, values in errors.items():
        ax.hist(values, bins=bins, alpha=0.6, label=f"{label} (mean {np.mean(values):.1f} um)")
    return finish(fig, ax, "3D positioning error (um)", "targets", "Compensation")
