"""Figures of notebook 04 (they draw; they write no files)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np


def singular_values(curves: dict, tol: float | None = None):
    """Singular values of unit-column-scaled Jacobians, one line per label, log scale."""
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for label, values in curves.items():
        values = np.maximum(np.asarray(values, dtype=float), 1e-17)
        ax.semilogy(np.arange(1, len(values) + 1), values, "o-", ms=3, label=label)
    if tol is not None:
        ax.axhline(tol, color="grey", ls=":", lw=1, label=f"rank threshold ({tol:g} s_1)")
    ax.set_xlabel("index")
    ax.set_ylabel("singular value (unit-scaled columns)")
    ax.set_title("Identification Jacobian: singular values")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def standard_errors(table):
    """Bar chart of the identified parameters' standard errors (um and urad)."""
    identified = table[table["identified"]]
    fig, ax = plt.subplots(figsize=(8, 3.4))
    ax.bar(identified.index, identified["std_error"] * 1e6, color="tab:blue")
    ax.set_yscale("log")
    ax.set_ylabel("standard error (um or urad)")
    ax.set_title("Standard errors of the identified parameters")
    ax.tick_params(axis="x", rotation=90, labelsize=8)
    ax.grid(True, axis="y", which="both", alpha=0.3)
    fig.tight_layout()
    return fig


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
    ax.set_xlabel("waypoints measured")
    ax.set_ylabel("held-out mean 3D error (um)")
    ax.set_title("Pose-count study (simulated, grouped 10-fold)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def compensation(errors: dict):
    """Histograms of the 3D positioning errors (um), one per label."""
    fig, ax = plt.subplots(figsize=(7, 3.4))
    top = max(float(np.max(e)) for e in errors.values())
    bins = np.linspace(0, top, 40)
    for label, values in errors.items():
        ax.hist(values, bins=bins, alpha=0.6, label=f"{label} (mean {np.mean(values):.1f} um)")
    ax.set_xlabel("3D positioning error (um)")
    ax.set_ylabel("targets")
    ax.set_title("Compensation")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
