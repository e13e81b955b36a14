"""The simulator's realism judged on the paper's Table 3, and the noise-floor ratio's bound.

The paper protocol (MLS-SVR fitted and scored on the same static samples) on the
``paper`` scenario: the uncalibrated column is what the scenario is sized on,
the calibrated one a prediction that docs/data.md and ``scenarios`` say falls short
(14-16 um against 20.9 um, seeds 0-2). The geometric model's held-out MAE over
the noise floor's is checked against the leave-one-out bound of a linear fit
with p parameters and n independent observations: sqrt(1 / (1 - p / n)).
"""

import functools
import math

import numpy as np
import pytest

from calib_lib import paper as paper_facts
from calib_lib.calibrate import models
from calib_lib.evaluate import metrics, noise_floor, validation
from calib_lib.evaluate.pose_count import recording_samples
from calib_lib.simulate import simulate


@functools.cache
def run(scenario: str):
    """(recording of seed 0, its static samples by the pipeline's synchronisation)."""
    rec = simulate(scenario, seed=0)
    return rec, recording_samples(rec)


def test_paper_protocol_predicts_the_calibrated_column_at_two_thirds():
    """Uncalibrated within 5 % of the paper's 71.9 um; calibrated 0.6-0.8 x its 20.9 um."""
    rec, samples = run("paper")
    nominal = models.fit("nominal", samples, rec.robot)
    mlssvr = models.fit("mlssvr", samples, rec.robot, search="shuffled", cv=10, seed=0)
    table = paper_facts.TABLE3
    uncalibrated = metrics.axis_stats(nominal.predict(samples.q), samples.xyz)["mae_um"]
    calibrated = metrics.axis_stats(mlssvr.predict(samples.q), samples.xyz)["mae_um"]
    assert uncalibrated["mean"] == pytest.approx(table["uncalibrated"]["mae_um"]["mean"], rel=0.05)
    ratio = calibrated["mean"] / table["calibrated"]["mae_um"]["mean"]
    assert 0.6 < ratio < 0.8, ratio  # the default run: 14.1 um of 20.9 um, 0.68
    # the gap is not the per-visit errors: the true model's floor is far above 20.9 um
    floor = metrics.axis_stats(noise_floor.from_recording(rec).predict(samples.q), samples.xyz)
    assert floor["mae_um"]["mean"] > table["calibrated"]["mae_um"]["mean"]


@pytest.mark.parametrize("scenario", ["paper", "factory"])
def test_floor_ratio_is_at_the_leave_one_out_bound(scenario):
    """Seed 0: the held-out ratio within 5 % of sqrt(1 / (1 - p / n)), p free parameters,
    n = 3 x 37 training visits (the per-visit repeatability dominates the noise)."""
    rec, samples = run(scenario)
    folds = validation.folds_for(samples, "leave-one-group-out")
    predicted = validation.heldout_predictions("geometric", samples, rec.robot, folds)
    model_mae = metrics.error_stats(predicted, samples.xyz)["mae_um"]["mean"]
    true_model = noise_floor.from_recording(rec)
    floor = metrics.error_stats(true_model.predict(samples.q), samples.xyz)["mae_um"]["mean"]
    p = int(models.fit("geometric", samples, rec.robot).free.sum())
    n = 3 * (len(np.unique(samples.group)) - 1)
    bound = math.sqrt(1 / (1 - p / n))
    assert p == 17 and bound == pytest.approx(1.087, abs=1e-3)
    assert model_mae / floor == pytest.approx(bound, rel=0.05)
