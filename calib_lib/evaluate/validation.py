"""Held-out validation: every model is scored on samples it was not fitted to.

Folds never split a group (a waypoint's dwell, or one pose of a static
dataset), since samples of one dwell are nearly the same measurement.

- ``leave_one_group_out``: each waypoint in turn is held out (recordings of at
  most 10 waypoints, ``default_protocol``);
- ``random_group_folds``: k folds of randomly shuffled groups (static data, and
  recordings of more waypoints);
- ``given_split``: the dataset's own train/test column.

Hyperparameters of a model are chosen inside each training part (by the
model's own grouped CV), never on the held-out samples.
"""

from __future__ import annotations

from functools import partial

import numpy as np

from calib_lib import parallel, progress
from calib_lib.calibrate import models
from calib_lib.folds import random_group_folds
from calib_lib.io import StaticSamples

PROTOCOLS = ("leave-one-group-out", "group-kfold", "split")
SLOW_METHODS = ("hybrid", "auto")  # fits of seconds, each searching: folds on the workers


def leave_one_group_out(groups) -> list[np.ndarray]:
    """Test indices per group, groups in sorted order."""
    groups = np.asarray(groups)
    return [np.flatnonzero(groups == g) for g in np.unique(groups)]


def given_split(split) -> list[np.ndarray]:
    """One fold: the rows marked "test"."""
    test = np.flatnonzero(np.asarray(split) == "test")
    if test.size == 0 or test.size == len(split):
        raise ValueError("split: needs both train and test rows")
    return [test]


def folds_for(samples: StaticSamples, protocol: str, k: int = 10, seed: int = 0):
    """The test folds of a protocol name (see PROTOCOLS)."""
    if protocol == "leave-one-group-out":
        return leave_one_group_out(samples.group)
    if protocol == "group-kfold":
        return random_group_folds(samples.group, k, seed)
    if protocol == "split":
        if samples.split is None:
            raise ValueError("protocol 'split': the dataset has no split column")
        return given_split(samples.split)
    raise ValueError(f"protocol: expected one of {', '.join(PROTOCOLS)}, got {protocol!r}")


def default_protocol(samples: StaticSamples, recording: bool, folds: int = 10) -> str:
    """A recording: leave one waypoint out when it has at most ``folds`` of them, else
    ``folds`` random group folds; static data: the given split, else group folds.

    Every method is fitted once per fold, and ``auto`` makes its whole choice again
    in each one, so at most ``folds`` folds keep a run's cost that of ``folds`` fits
    per model however many waypoints there are (38 waypoints: 10 folds took a third
    of the time of 38).
    """
    if recording:
        groups = len(np.unique(samples.group))
        return "leave-one-group-out" if groups <= folds else "group-kfold"
    return "split" if samples.split is not None else "group-kfold"


def describe(protocol: str, folds: int | None = None) -> str:
    """One sentence on what a protocol holds out (``folds``: its number of test folds)."""
    count = f"{folds} " if folds else ""
    if protocol == "leave-one-group-out":
        return (
            f"each of the {count}groups (a waypoint's dwell, or one pose) predicted by a "
            "model fitted to the other groups"
        )
    if protocol == "group-kfold":
        return (
            f"the groups (a waypoint's dwell, or one pose) drawn at random into {count}"
            "folds; each fold predicted by a model fitted to the other folds"
        )
    if protocol == "split":
        return (
            "a train/test split by the dataset's split column: the rows marked test predicted "
            "by a model fitted to the rows marked train (one fold, so no spread across folds)"
        )
    raise ValueError(f"protocol: expected one of {', '.join(PROTOCOLS)}, got {protocol!r}")


def heldout_predictions(method: str, samples: StaticSamples, robot, folds, **options):
    """Predictions (N, 3) in m of each test fold by a model fitted to the other samples.

    Samples in no fold stay NaN. ``options`` go to the model's fit. Each
    prediction is made at its sample's conditions (temperature, time:
    ``models.predict_samples``).
    """
    predicted = np.full((len(samples), 3), np.nan)
    job = partial(_fold_prediction, method, samples, robot, options)
    what = f"held-out folds ({method})"
    if method in SLOW_METHODS:
        done = parallel.map_each(job, folds, what)
    else:
        done = [job(test) for test in progress.each(folds, what)]
    for test, fold in zip(folds, done, strict=True):
        predicted[test] = fold
    return predicted


def _fold_prediction(method: str, samples: StaticSamples, robot, options: dict, test):
    """Predictions (n_test, 3) m of one fold by the model fitted to the other samples."""
    train = np.setdiff1d(np.arange(len(samples)), test)
    model = models.fit(method, samples.subset(train), robot, **options)
    return models.predict_samples(model, samples.subset(test))
