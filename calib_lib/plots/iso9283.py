"""ISO 9283 test figure: the attained positions around each commanded pose."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from calib_lib.evaluate.iso9283 import Iso9283Result

STAGE_STYLE = {"before": ("tab:red", "nominal"), "after": ("tab:blue", "calibrated")}
MAX_POSES = 20  # poses drawn (ISO 9283 has 5); the table has them all
COLUMNS = 5  # poses side by side; more go on further rows, the figure growing downwards
PANEL_IN = (2.6, 2.7)  # inches of one plane's panel: the same for 5 poses and for 20


def layout(n_poses: int) -> tuple[int, int, tuple[float, float]]:
    """(rows of poses, poses per row, figure size in inches) of a figure of n poses
    (at most MAX_POSES): COLUMNS side by side, each pose a column of two panels (x-y over
    x-z) of PANEL_IN, so that a panel keeps its size, its labels their legibility, for 5
    poses as for 20."""
    n = max(1, min(n_poses, MAX_POSES))
    columns = min(n, COLUMNS)
    rows = -(-n // columns)
    return rows, columns, (PANEL_IN[0] * columns, 2 * PANEL_IN[1] * rows)


def attained_positions(result: Iso9283Result):
    """Per pose (a column of two panels, x-y over x-z; ``layout``): the attained positions
    minus the commanded position of each stage (um), the barycentre (cross) and a circle
    of radius RP_l about it; the first MAX_POSES poses."""
    names = list(result.attained)[:MAX_POSES]
    rows, columns, size = layout(len(names))
    fig, axes = plt.subplots(2 * rows, columns, figsize=size, squeeze=False)
    angle = np.linspace(0, 2 * np.pi, 100)
    for k, name in enumerate(names):
        top, column = 2 * (k // columns), k % columns
        for stage, commanded in result.commanded.items():
            color, label = STAGE_STYLE[stage]
            offset = 1e6 * (result.attained[name] - commanded[name])
            centre = offset.mean(axis=0)
            rp_um = 1e3 * result.stage(stage).loc[name, "RP_l"]
            for row, (i, j) in enumerate(((0, 1), (0, 2))):
                ax = axes[top + row, column]
                ax.plot(offset[:, i], offset[:, j], ".", color=color, ms=3, label=label)
                ax.plot(centre[i], centre[j], "x", color=color, ms=8)
                ax.plot(
                    centre[i] + rp_um * np.cos(angle),
                    centre[j] + rp_um * np.sin(angle),
                    "-",
                    color=color,
                    lw=0.7,
                )
        for row, axis in enumerate("yz"):
            ax = axes[top + row, column]
            ax.plot(0, 0, "k+", ms=10)
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_xlabel("x - x_c (um)")
            ax.set_ylabel(f"{axis} - {axis}_c (um)")
            ax.grid(True, alpha=0.3)
        axes[top, column].set_title(name)
    for k in range(len(names), rows * columns):  # the last row's empty places
        for row in (0, 1):
            fig.delaxes(axes[2 * (k // columns) + row, k % columns])
    axes[0, 0].legend(fontsize=7)
    shown = "" if len(names) == len(result.attained) else f" (first {len(names)} of "
    shown += f"{len(result.attained)} poses)" if shown else ""
    fig.suptitle(
        f"ISO 9283 test {result.name}{shown}: attained positions about the commanded one (+), "
        "barycentre (x), circle RP_l"
    )
    fig.tight_layout()
    return fig
