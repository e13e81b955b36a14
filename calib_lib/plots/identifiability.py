"""Identifiability: singular values of the identification Jacobian, standard errors."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from calib_lib.plots.style import finish


def singular_values(curves: dict, tol: float | None = None):
    """Singular values of unit-column-scaled Jacobians, one line per label, log scale."""
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for label, values in curves.items():
        values = np.maximum(np.asarray(values, dtype=float), 1e-17)
        ax.semilogy(np.arange(1, len(values) + 1), values, "o-", ms=3, label=label)
    if tol is not None:
        ax.axhline(tol, color="grey", ls=":", lw=1, label=f"rank threshold ({tol:g} s_1)")
    return finish(
        fig,
        ax,
        "index",
        "singular value (unit-scaled columns)",
        "Identification Jacobian: singular values",
        grid=True,
    )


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
