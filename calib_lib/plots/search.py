"""The MLS-SVR hyperparameter search: cross-validated MSE over the grid."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np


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
