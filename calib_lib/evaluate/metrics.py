"""Error statistics: the paper's Table 3 and 3D statistics, in micrometres.

Per axis, MAE is the mean absolute error and sigma the RMS of the error (the
standard deviation when the mean error is zero, as after registration). The
Mean row of MAE is the arithmetic mean of the three axes; the Mean row of
sigma is their quadratic mean sqrt(mean(sigma^2)), which reproduces the
paper's 99.8 and 28.3 um from its per-axis values.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from calib_lib import paper

AXES = ("x", "y", "z")
UM = 1e6  # micrometres per metre


def _errors(predicted, measured) -> np.ndarray:
    predicted, measured = np.asarray(predicted, float), np.asarray(measured, float)
    if predicted.shape != measured.shape or predicted.ndim != 2 or predicted.shape[1] != 3:
        raise ValueError(
            f"predicted and measured: expected two (N, 3) arrays, got "
            f"{predicted.shape} and {measured.shape}"
        )
    if len(predicted) == 0:
        raise ValueError("predicted and measured: no samples")
    return predicted - measured


def axis_stats(predicted, measured) -> dict:
    """MAE and sigma per axis and their means (um); positions in m."""
    err = _errors(predicted, measured) * UM
    mae = np.abs(err).mean(axis=0)
    sigma = np.sqrt((err**2).mean(axis=0))
    return {
        "mae_um": {**dict(zip(AXES, mae.tolist(), strict=True)), "mean": float(mae.mean())},
        "sigma_um": {
            **dict(zip(AXES, sigma.tolist(), strict=True)),
            "mean": float(np.sqrt((sigma**2).mean())),
        },
    }


def error_stats(predicted, measured) -> dict:
    """Per-axis MAE plus mean, RMS, 95th percentile and max of the 3D error (um)."""
    err = _errors(predicted, measured) * UM
    norm = np.linalg.norm(err, axis=1)
    return {
        "mae_um": axis_stats(predicted, measured)["mae_um"],
        "mean3d_um": float(norm.mean()),
        "rms_um": float(np.sqrt((norm**2).mean())),
        "p95_um": float(np.percentile(norm, 95)),
        "max_um": float(norm.max()),
        "n": int(len(norm)),
    }


def table3(uncalibrated: dict, calibrated: dict | None, with_paper: bool = True) -> pd.DataFrame:
    """Table 3 laid out like the paper's, with the paper's values beside ours (um).

    Args:
        uncalibrated, calibrated: ``axis_stats`` results; without a calibrated
            model (None) its column is left out.
        with_paper: the paper's columns (``paper_*_um``); False where they would not
            compare like with like (``paper.comparable``).
    """
    rows = []
    for index, label in (("mae_um", "MAE"), ("sigma_um", "sigma")):
        for axis in (*AXES, "mean"):
            rows.append(
                {
                    "index": label,
                    "axis": axis.capitalize() if axis == "mean" else axis.upper(),
                    "calibrated_um": None if calibrated is None else calibrated[index][axis],
                    "uncalibrated_um": uncalibrated[index][axis],
                    "paper_calibrated_um": paper.TABLE3["calibrated"][index][axis],
                    "paper_uncalibrated_um": paper.TABLE3["uncalibrated"][index][axis],
                }
            )
    frame = pd.DataFrame(rows).set_index(["index", "axis"])
    if not with_paper:
        frame = frame.drop(columns=["paper_calibrated_um", "paper_uncalibrated_um"])
    return frame.drop(columns="calibrated_um") if calibrated is None else frame
