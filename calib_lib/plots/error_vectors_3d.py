"""An interactive 3D view (plotly) of the measured poses and their error vectors.

Each model's error vector runs from the measured position to that model's
prediction, magnified by one common factor so that micrometre errors show in a
metre-sized workspace (the factor is in the title and the legend). Positions
in mm.
"""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go

COLOURS = ("#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e")


def magnification(measured_m, errors_m, share: float = 0.05) -> float:
    """A round factor (1, 2 or 5 times a power of ten) that draws the 95th percentile of
    the error lengths at about ``share`` of the workspace's largest extent."""
    extent = float(np.ptp(np.asarray(measured_m), axis=0).max())
    p95 = float(np.percentile(np.linalg.norm(errors_m, axis=1), 95))
    if extent <= 0 or p95 <= 0:
        return 1.0
    raw = share * extent / p95
    power = 10.0 ** np.floor(np.log10(raw))
    return float(max(s * power for s in (1, 2, 5) if s * power <= raw))


def error_vectors(measured_m, predictions: dict, title: str) -> go.Figure:
    """Measured positions (N, 3) m and, per model, its held-out predictions (N, 3) m.

    Rows with a NaN prediction are left out of that model's vectors.
    """
    measured = np.asarray(measured_m, float)
    errors = {name: np.asarray(p, float) - measured for name, p in predictions.items()}
    finite = np.vstack([e[np.isfinite(e).all(axis=1)] for e in errors.values()])
    scale = magnification(measured, finite)
    mm = measured * 1e3
    fig = go.Figure()
    fig.add_trace(
        go.Scatter3d(
            x=mm[:, 0],
            y=mm[:, 1],
            z=mm[:, 2],
            mode="markers",
            name="measured poses",
            marker={"size": 2.5, "color": "#333333"},
        )
    )
    for (name, error), colour in zip(errors.items(), COLOURS, strict=False):
        keep = np.isfinite(error).all(axis=1)
        start, end = mm[keep], mm[keep] + error[keep] * 1e3 * scale
        segments = np.full((3 * len(start), 3), np.nan)
        segments[0::3], segments[1::3] = start, end
        lengths = np.linalg.norm(error[keep], axis=1) * 1e6
        fig.add_trace(
            go.Scatter3d(
                x=segments[:, 0],
                y=segments[:, 1],
                z=segments[:, 2],
                mode="lines",
                name=f"{name} (mean {lengths.mean():.1f} um)",
                line={"color": colour, "width": 3},
                hoverinfo="skip",
            )
        )
    fig.update_layout(
        title=f"{title}: error vectors x{scale:g} (held-out)",
        scene={
            "xaxis_title": "x (mm)",
            "yaxis_title": "y (mm)",
            "zaxis_title": "z (mm)",
            "aspectmode": "data",
        },
        margin={"l": 0, "r": 0, "t": 40, "b": 0},
        height=600,
        legend={"itemsizing": "constant"},
    )
    return fig
