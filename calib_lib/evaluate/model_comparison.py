"""Every calibration model on one dataset: training and held-out statistics.

``compare`` fits each method to the fitting rows (training statistics: the
model scored on the samples it was fitted to) and predicts every held-out
fold from a model fitted without it (held-out statistics), with the
options of ``heldout_options`` (hyperparameters always chosen inside the
training part). For simulated data, ``noise_floor`` is the true model's
error on the same held-out measurements.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from calib_lib.calibrate import models
from calib_lib.evaluate import metrics, validation
from calib_lib.io import StaticSamples

#: the methods of the comparison, as (label, method, options builder)
METHOD_LABELS = ("nominal", "mlssvr", "geometric", "geometric+compliance", "hybrid")


def method_options(label: str, cv: int = 10, seed: int = 0) -> tuple[str, dict]:
    """(method, fit options) of a comparison label."""
    table = {
        "nominal": ("nominal", {}),
        "mlssvr": ("mlssvr", {"search": "grouped", "cv": cv, "seed": seed}),
        "geometric": ("geometric", {}),
        "geometric+compliance": ("geometric", {"compliance": True}),
        "geometric+robust": ("geometric", {"robust": True}),
        "hybrid": ("hybrid", {"compliance": True, "seed": seed}),
    }
    if label not in table:
        raise ValueError(f"model label: expected one of {', '.join(table)}, got {label!r}")
    return table[label]


def compare(
    samples: StaticSamples,
    robot,
    protocol: str,
    cv: int = 10,
    seed: int = 0,
    labels=METHOD_LABELS,
    fitting_rows=None,
    true_model=None,
) -> dict:
    """{label: {"training": stats, "holdout": stats}}, plus "noise_floor" with a true model.

    Args:
        samples: all static samples; fitting_rows: rows of the training fit
            (default all; a split dataset fits its train rows).
        protocol, cv, seed: held-out folds (``validation.folds_for``).
        labels: comparison labels (``method_options``).
        true_model: a ``noise_floor.TrueModel`` for simulated data.
    """
    with threadpool_limits(1, user_api="blas"):  # many small fits: threads only compete
        return _compare(samples, robot, protocol, cv, seed, labels, fitting_rows, true_model)


def _compare(samples, robot, protocol, cv, seed, labels, fitting_rows, true_model) -> dict:
    rows = np.arange(len(samples)) if fitting_rows is None else np.asarray(fitting_rows)
    train = samples.subset(rows)
    folds = validation.folds_for(samples, protocol, k=cv, seed=seed)
    tested = np.zeros(len(samples), dtype=bool)
    for fold in folds:
        tested[fold] = True
    result = {}
    for label in labels:
        method, options = method_options(label, cv, seed)
        model = models.fit(method, train, robot, **options)
        predicted = validation.heldout_predictions(method, samples, robot, folds, **options)
        result[label] = {
            "training": metrics.error_stats(model.predict(train.q), train.xyz),
            "holdout": metrics.error_stats(predicted[tested], samples.xyz[tested]),
        }
    if true_model is not None:
        result["noise_floor"] = {
            "training": metrics.error_stats(true_model.predict(train.q), train.xyz),
            "holdout": metrics.error_stats(
                true_model.predict(samples.q[tested]), samples.xyz[tested]
            ),
        }
    return result


def table(result: dict) -> pd.DataFrame:
    """One row per model: training and held-out MAE (mean of axes) and 3D statistics (um)."""
    rows = {}
    for label, parts in result.items():
        row = {}
        for part in ("training", "holdout"):
            s = parts[part]
            row[(part, "mae_x")] = s["mae_um"]["x"]
            row[(part, "mae_y")] = s["mae_um"]["y"]
            row[(part, "mae_z")] = s["mae_um"]["z"]
            row[(part, "mae_mean")] = s["mae_um"]["mean"]
            for key in ("mean3d_um", "rms_um", "p95_um", "max_um"):
                row[(part, key.removesuffix("_um"))] = s[key]
        rows[label] = row
    frame = pd.DataFrame(rows).T
    frame.columns = pd.MultiIndex.from_tuples(frame.columns)
    return frame
