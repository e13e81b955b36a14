"""The comparison's held-out figures reuse fits made elsewhere only when they are the same."""

import numpy as np
import pytest
from beyond_data import general_joints, measure, true_robot

from calib_lib.calibrate.models import specs
from calib_lib.evaluate import ablation, model_comparison, validation
from calib_lib.folds import random_group_folds
from calib_lib.workbook.steps.beyond import ABLATION_ROWS


@pytest.fixture(scope="module")
def data():
    """A simulated UR5's 60 static poses (one group each) and 3 grouped folds."""
    robot, true_model = true_robot(seed=3)
    samples = measure(true_model, general_joints(np.random.default_rng(4), 60))
    return robot, samples, random_group_folds(samples.group, 3, 0)


def test_the_ablation_rows_the_run_saves_are_the_labels_heldout_predictions(data):
    robot, samples, folds = data
    _, predicted = ablation.ablation(samples, robot, folds, seed=0)
    for label, row in ABLATION_ROWS.items():
        method, options = specs.label_options(label, 0, 10)
        own = validation.heldout_predictions(method, samples, robot, folds, **options)
        np.testing.assert_array_equal(predicted[row], own, err_msg=label)


def test_a_comparison_without_training_fits_nothing_on_the_fitting_rows(data, monkeypatch):
    robot, samples, folds = data
    labels = ("nominal", "geometric", "geometric+compliance")
    full = model_comparison.compare(samples, robot, folds, labels)
    sizes = []
    real = model_comparison.models.fit
    monkeypatch.setattr(
        model_comparison.models,
        "fit",
        lambda m, s, *a, **k: sizes.append(len(s)) or real(m, s, *a, **k),
    )
    held = model_comparison.compare(samples, robot, folds, labels, training=False)
    assert sizes and max(sizes) < len(samples)  # the folds' training parts only
    assert set(held) == set(full)
    for label in labels:
        assert set(held[label]) == {"holdout"}
        assert held[label]["holdout"] == full[label]["holdout"]
