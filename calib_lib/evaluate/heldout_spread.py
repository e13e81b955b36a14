"""How much a held-out figure varies across its folds (its uncertainty), in micrometres.

The held-out mean 3D error pools every held-out sample. Its spread is that of
the per-fold mean 3D errors: their standard deviation (ddof 1) across the k
folds, and the standard error of their mean, sd / sqrt(k). With one fold (a
given split) there is no spread.
"""

from __future__ import annotations

import numpy as np

UM = 1e6  # micrometres per metre


def fold_mean3d(predicted, measured, folds) -> np.ndarray:
    """Mean 3D error (um) of each fold's held-out predictions; positions (N, 3) in m."""
    predicted, measured = np.asarray(predicted, float), np.asarray(measured, float)
    if predicted.shape != measured.shape or predicted.ndim != 2 or predicted.shape[1] != 3:
        raise ValueError(
            f"predicted and measured: expected two (N, 3) arrays, got "
            f"{predicted.shape} and {measured.shape}"
        )
    norms = np.linalg.norm(predicted - measured, axis=1) * UM
    result = []
    for fold in folds:
        fold = np.asarray(fold, dtype=int)
        if fold.size == 0 or not np.isfinite(norms[fold]).all():
            raise ValueError("folds: every fold needs held-out predictions for all its rows")
        result.append(norms[fold].mean())
    return np.asarray(result)


def spread(predicted, measured, folds) -> dict:
    """Pooled held-out mean 3D error and its spread across folds (um).

    Returns ``mean3d_um`` (over every held-out sample), ``fold_sd_um`` and
    ``fold_se_um`` (None with one fold), ``folds`` (k) and ``n`` (samples).
    """
    per_fold = fold_mean3d(predicted, measured, folds)
    rows = np.concatenate([np.asarray(f, dtype=int) for f in folds])
    norms = np.linalg.norm(np.asarray(predicted)[rows] - np.asarray(measured)[rows], axis=1)
    sd = float(per_fold.std(ddof=1)) if len(per_fold) > 1 else None
    return {
        "mean3d_um": float(norms.mean() * UM),
        "fold_sd_um": sd,
        "fold_se_um": None if sd is None else sd / np.sqrt(len(per_fold)),
        "folds": len(per_fold),
        "n": int(len(rows)),
    }
