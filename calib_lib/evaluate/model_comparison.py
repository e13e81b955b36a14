"""Every calibration model on one dataset: training and held-out statistics.

``compare`` scores each model on the fitting rows (training statistics: the
model scored on the samples it was fitted to) and on every held-out fold
predicted by a model fitted without it (held-out statistics), with the
options of its label (``models.specs``; hyperparameters always chosen
inside the training part); models and predictions a caller already has are reused.
For simulated data, ``noise_floor`` is the true model's error on the same
held-out measurements.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from calib_lib.calibrate import models
from calib_lib.calibrate.models import specs
from calib_lib.evaluate import metrics, validation
from calib_lib.io import StaticSamples


def compare(
    samples: StaticSamples,
    robot,
    folds,
    labels=specs.LABELS,
    cv: int = 10,
    seed: int = 0,
    fitting_rows=None,
    true_model=None,
    fitted: dict | None = None,
    heldout: dict | None = None,
    training: bool = True,
) -> dict:
    """{label: {"training": stats, "holdout": stats}}, plus "noise_floor" with a true model.

    Args:
        samples: all static samples; fitting_rows: rows of the training fit
            (default all; a split dataset fits its train rows).
        folds: held-out test folds (``validation.folds_for``).
        labels: model labels (``specs.SPECS``); cv, seed: their options.
        true_model: a ``noise_floor.TrueModel`` for simulated data.
        fitted: {label: model already fitted to the fitting rows with the
            label's options}; heldout: {label: held-out predictions (N, 3) m
            on these folds}. Labels missing from them are fitted here.
        training: also fit each model to the fitting rows and score it there
            (False: only the held-out statistics, no training fit).
    """
    fitted, heldout = dict(fitted or {}), dict(heldout or {})
    rows = np.arange(len(samples)) if fitting_rows is None else np.asarray(fitting_rows)
    train = samples.subset(rows)
    tested = np.zeros(len(samples), dtype=bool)
    for fold in folds:
        tested[fold] = True
    result = {}
    with threadpool_limits(1, user_api="blas"):  # many small fits: threads only compete
        for label in labels:
            method, options = specs.label_options(label, seed, cv)
            result[label] = {}
            if training:
                if label not in fitted:
                    fitted[label] = models.fit(method, train, robot, **options)
                predicted = models.predict_samples(fitted[label], train)
                result[label]["training"] = metrics.error_stats(predicted, train.xyz)
            if label not in heldout:
                heldout[label] = validation.heldout_predictions(
                    method, samples, robot, folds, **options
                )
            predicted = heldout[label][tested]
            result[label]["holdout"] = metrics.error_stats(predicted, samples.xyz[tested])
    if true_model is not None:
        result["noise_floor"] = {}
        if training:
            floor = true_model.predict(train.q)
            result["noise_floor"]["training"] = metrics.error_stats(floor, train.xyz)
        floor = true_model.predict(samples.q[tested])
        result["noise_floor"]["holdout"] = metrics.error_stats(floor, samples.xyz[tested])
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
