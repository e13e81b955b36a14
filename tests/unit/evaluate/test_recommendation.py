"""One registry of model labels and one recommendation rule."""

import numpy as np
import pytest

from calib_lib.calibrate.models import specs
from calib_lib.evaluate.recommendation import recommended

# the fewest fitted quantities first, written here again: the reference of the tie
SIMPLER = ("nominal", "geometric", "geometric+robust", "geometric+compliance", "auto", "hybrid")
SIMPLER += ("mlssvr",)


def _stats(errors: dict) -> dict:
    return {label: {"mean3d_um": value, "n": 10} for label, value in errors.items()}


def _reference(errors: dict) -> str:
    """The lowest error as the reports print it (one decimal), the simpler on a tie."""
    printed = {label: float(f"{value:.1f}") for label, value in errors.items()}
    low = min(printed.values())
    return next(label for label in SIMPLER if printed.get(label) == low)


def test_equal_errors_as_reported_go_to_the_simpler_model():
    # 25.349 and 25.301 both print 25.3: the unrounded minimum would be hybrid
    assert recommended(_stats({"hybrid": 25.301, "geometric": 25.349})) == "geometric"
    # auto that chose no term predicts as the geometric model, to rounding
    assert recommended(_stats({"auto": 57.2775, "geometric": 57.2775 + 1e-9})) == "geometric"
    assert recommended(_stats({"mlssvr": 40.0, "hybrid": 40.04, "auto": 40.01})) == "auto"


def test_a_difference_the_report_shows_is_not_a_tie():
    errors = {"geometric": 25.36, "geometric+compliance": 25.34, "nominal": 147.0}
    assert recommended(_stats(errors)) == "geometric+compliance"  # 25.3 < 25.4


def test_the_nominal_model_is_recommended_when_no_calibration_beats_it():
    errors = {"nominal": 30.04, "geometric": 30.02, "mlssvr": 45.0, "hybrid": 31.0}
    assert recommended(_stats(errors)) == "nominal"  # 30.0 each: the simpler
    assert recommended(_stats({"nominal": 29.0, "geometric": 30.0})) == "nominal"


def test_the_rule_on_random_errors_equals_the_reference():
    rng = np.random.default_rng(25)
    labels = list(specs.LABELS)
    for _ in range(2000):
        chosen = rng.choice(labels, size=rng.integers(1, len(labels) + 1), replace=False)
        # near multiples of 0.05 um: printed values that tie, and values on either side of
        # a rounding edge
        values = np.round(rng.uniform(20, 22, len(chosen)) / 0.05) * 0.05
        values += rng.choice([0.0, 1e-7, -1e-7, 0.01, -0.01], len(chosen))
        errors = dict(zip(chosen.tolist(), values.tolist(), strict=True))
        assert recommended(_stats(errors)) == _reference(errors), errors


def test_only_model_labels_are_candidates():
    with pytest.raises(ValueError, match="noise_floor"):
        recommended(_stats({"geometric": 25.0, "noise_floor": 20.0}))
    with pytest.raises(ValueError, match="none"):
        recommended({})


def test_each_label_means_the_method_and_options_of_the_comparison():
    seed, cv = 7, 4
    want = {  # the comparison's table as it stood in model_comparison.py
        "nominal": ("nominal", {}),
        "mlssvr": ("mlssvr", {"search": "grouped", "cv": cv, "seed": seed}),
        "geometric": ("geometric", {"robust": False, "compliance": False}),
        "geometric+compliance": ("geometric", {"robust": False, "compliance": True}),
        "geometric+robust": ("geometric", {"robust": True, "compliance": False}),
        "hybrid": ("hybrid", {"robust": False, "compliance": True}),
        "auto": ("auto", {"seed": seed}),
    }
    assert {label: specs.label_options(label, seed, cv) for label in specs.SPECS} == want
    assert set(specs.LABELS) <= set(specs.SPECS) and set(SIMPLER) == set(specs.SPECS)
    with pytest.raises(ValueError, match="model label"):
        specs.label_options("noise_floor")


def test_method_options_take_only_what_each_method_uses():
    values = {"seed": 3, "search": "grouped", "cv": 5, "robust": "huber", "compliance": True}
    assert specs.options("nominal", **values) == {}
    assert specs.options("mlssvr", **values) == {"search": "grouped", "cv": 5, "seed": 3}
    assert specs.options("geometric", **values) == {"robust": "huber", "compliance": True}
    assert specs.options("hybrid", **values) == {"robust": "huber", "compliance": True}
    assert specs.options("auto", **values) == {"seed": 3}
    with pytest.raises(ValueError, match="method"):
        specs.options("svm")
