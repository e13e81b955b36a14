"""Ablation of the ``auto`` method: what each error-term family adds, held out.

In every outer training part, ``auto`` chooses its terms; then each family
the data can support (``selection.FAMILIES``) is removed from that choice
("auto without F") and, alone, added to the plain geometry ("geometric +
F": the switch on, the joint-periodic pairs ``auto`` chose there, or the
kernel residual), each model fitted to the same training part and scored on
its held-out fold, next to the plain geometric model and ``auto`` itself. A
family whose removal does not raise the held-out error is one ``auto``
should not use. The choice is not made again per row (that would cost a
selection per row and fold): the rows show what each chosen term brings.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import replace
from functools import partial

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from calib_lib import parallel
from calib_lib.calibrate import models, selection
from calib_lib.calibrate.models.auto import AutoModel, fit_terms
from calib_lib.calibrate.terms import Terms
from calib_lib.evaluate import heldout_spread, metrics
from calib_lib.io import StaticSamples


def families_of(samples: StaticSamples, kernel: bool = True) -> list[str]:
    """The families the samples can support (temperature and drift need their channels)."""
    out = [*selection.available_switches(samples), "harmonics"]
    return out + (["kernel"] if kernel else [])


def variants(terms: Terms, families) -> dict[str, Terms]:
    """{row label: terms} of the ablation rows for the terms ``auto`` chose."""
    rows = {"geometric": Terms(), "auto": terms}
    for family in families:
        rows[f"auto without {family}"] = _without(terms, family)
        rows[f"geometric + {family}"] = _only(terms, family)
    return rows


def _without(terms: Terms, family: str) -> Terms:
    return replace(terms, **{family: () if family == "harmonics" else False})


def _only(terms: Terms, family: str) -> Terms:
    if family == "harmonics":
        return Terms(harmonics=terms.harmonics)
    return Terms(**{family: True})


def ablation(samples: StaticSamples, robot, folds, seed: int = 0, kernel: bool = True):
    """(table, held-out predictions by row label) of every row on the outer folds.

    table: one row per variant: held-out mean 3D, RMS, p95 and max (um), the
    spread of the per-fold mean 3D (sd), and the terms used most often.
    """
    families = families_of(samples, kernel)
    predictions: dict[str, np.ndarray] = {}
    used: dict[str, list] = {}
    job = partial(_fold_rows, samples, robot, seed, kernel, families)
    done = parallel.map_each(job, folds, "ablation of auto, folds")
    for test, rows in zip(folds, done, strict=True):
        for label, (predicted, terms) in rows.items():
            predictions.setdefault(label, np.full((len(samples), 3), np.nan))[test] = predicted
            used.setdefault(label, []).append(terms)
    tested = np.concatenate([np.asarray(f, dtype=int) for f in folds])
    rows = []
    for label, predicted in predictions.items():
        stats = metrics.error_stats(predicted[tested], samples.xyz[tested])
        spread = heldout_spread.spread(predicted, samples.xyz, folds)
        rows.append(
            {
                "model": label,
                "mean3d_um": stats["mean3d_um"],
                "fold_sd_um": spread["fold_sd_um"],
                "rms_um": stats["rms_um"],
                "p95_um": stats["p95_um"],
                "max_um": stats["max_um"],
                "terms": Counter(used[label]).most_common(1)[0][0],
            }
        )
    return pd.DataFrame(rows).set_index("model"), predictions


def _fold_rows(samples: StaticSamples, robot, seed: int, kernel: bool, families, test) -> dict:
    """{row label: (predictions (n_test, 3) m, terms label)} of one outer fold."""
    train = samples.subset(np.setdiff1d(np.arange(len(samples)), test))
    held = samples.subset(test)
    with threadpool_limits(1, user_api="blas"):
        auto = AutoModel.fit(train, robot, seed, kernel=kernel)
        fitted: dict[Terms, object] = {auto.terms: auto.model}
        rows = {}
        for label, terms in variants(auto.terms, families).items():
            if terms not in fitted:
                hyper = auto.selection.kernel if auto.terms.kernel else None
                fitted[terms] = fit_terms(train, robot, terms, hyper)
            rows[label] = (models.predict_samples(fitted[terms], held), terms.label())
    return rows
