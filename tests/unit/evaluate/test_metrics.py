"""Statistics, held-out folds and metrics.json on small hand-made numbers (fast; also the
test command of ``make mutate`` for these modules)."""

import json
import re

import numpy as np
import pytest

from calib_lib import paper
from calib_lib.errors import DatasetError
from calib_lib.evaluate import metrics, validation
from calib_lib.io import StaticSamples
from calib_lib.workbook import metrics_file

# errors (um) of four samples: 3D norms 5, 13, 0 and 2 (worked out by hand)
ERRORS_UM = np.array([[3.0, -4.0, 0.0], [-3.0, 4.0, 12.0], [0.0, 0.0, 0.0], [0.0, 0.0, -2.0]])
MEASURED = np.array([[1.0, 2.0, 3.0], [0.5, -0.5, 0.1], [2.0, 0.0, 1.0], [0.0, 1.0, 0.0]])


def test_axis_statistics_by_hand():
    stats = metrics.axis_stats(MEASURED + ERRORS_UM * 1e-6, MEASURED)
    assert stats["mae_um"] == pytest.approx({"x": 1.5, "y": 2.0, "z": 3.5, "mean": 7 / 3})
    sigma = {"x": np.sqrt(18 / 4), "y": np.sqrt(32 / 4), "z": np.sqrt(148 / 4)}
    sigma["mean"] = np.sqrt((18 + 32 + 148) / 12)  # quadratic mean of the axes
    assert stats["sigma_um"] == pytest.approx(sigma, rel=1e-9)
    assert set(stats) == {"mae_um", "sigma_um"}


def test_three_d_statistics_by_hand():
    stats = metrics.error_stats(MEASURED + ERRORS_UM * 1e-6, MEASURED)
    assert stats["mean3d_um"] == pytest.approx((5 + 13 + 0 + 2) / 4, rel=1e-9)
    assert stats["rms_um"] == pytest.approx(np.sqrt((25 + 169 + 0 + 4) / 4), rel=1e-9)
    # sorted norms 0, 2, 5, 13: the 95th percentile lies at rank 0.95 * 3 = 2.85
    assert stats["p95_um"] == pytest.approx(5 + 0.85 * (13 - 5), rel=1e-9)
    assert stats["max_um"] == pytest.approx(13.0, rel=1e-9)
    assert stats["n"] == 4 and isinstance(stats["n"], int)
    assert stats["mae_um"] == metrics.axis_stats(MEASURED + ERRORS_UM * 1e-6, MEASURED)["mae_um"]
    one = metrics.error_stats(np.array([[0.0, 3e-6, 4e-6]]), np.zeros((1, 3)))
    assert one["p95_um"] == pytest.approx(5.0) and one["max_um"] == pytest.approx(5.0)


@pytest.mark.parametrize(
    "predicted, measured, shapes",
    [
        (np.zeros((3, 3)), np.zeros((4, 3)), r"\(3, 3\) and \(4, 3\)"),
        (np.zeros((3, 2)), np.zeros((3, 2)), r"\(3, 2\) and \(3, 2\)"),
        (np.zeros(3), np.zeros(3), r"\(3,\) and \(3,\)"),
    ],
)
def test_statistics_reject_arrays_that_are_not_matching_points(predicted, measured, shapes):
    message = rf"^predicted and measured: expected two \(N, 3\) arrays, got {shapes}$"
    with pytest.raises(ValueError, match=message):
        metrics.error_stats(predicted, measured)
    with pytest.raises(ValueError, match=message):
        metrics.axis_stats(predicted, measured)


def test_statistics_of_no_samples_is_an_error():
    with pytest.raises(ValueError, match="^predicted and measured: no samples$"):
        metrics.axis_stats(np.zeros((0, 3)), np.zeros((0, 3)))


def test_table3_layout_and_columns():
    calibrated = metrics.axis_stats(MEASURED + ERRORS_UM * 1e-6, MEASURED)
    uncalibrated = metrics.axis_stats(MEASURED + 10 * ERRORS_UM * 1e-6, MEASURED)
    table = metrics.table3(uncalibrated, calibrated)
    assert list(table.index) == [
        (label, axis) for label in ("MAE", "sigma") for axis in ("X", "Y", "Z", "Mean")
    ]
    assert list(table.columns) == [
        "calibrated_um",
        "uncalibrated_um",
        "paper_calibrated_um",
        "paper_uncalibrated_um",
    ]
    assert table.loc[("MAE", "Z"), "calibrated_um"] == pytest.approx(3.5)
    assert table.loc[("MAE", "Z"), "uncalibrated_um"] == pytest.approx(35.0)
    assert table.loc[("sigma", "Mean"), "uncalibrated_um"] == pytest.approx(10 * np.sqrt(198 / 12))
    # the paper's Table 3 as printed (Mean rows: 20.9, 71.9 um MAE and 28.3, 99.8 um sigma)
    assert table.loc[("MAE", "Mean"), "paper_calibrated_um"] == 20.9
    assert table.loc[("MAE", "X"), "paper_uncalibrated_um"] == 94.6
    assert table.loc[("sigma", "Mean"), "paper_calibrated_um"] == 28.3
    assert table.loc[("sigma", "Y"), "paper_uncalibrated_um"] == 99.1
    alone = metrics.table3(uncalibrated, None)
    assert "calibrated_um" not in alone.columns
    assert list(alone["uncalibrated_um"]) == list(table["uncalibrated_um"])


def test_paper_table3_means_are_the_means_of_its_axes():
    for column in ("calibrated", "uncalibrated"):
        mae, sigma = paper.TABLE3[column]["mae_um"], paper.TABLE3[column]["sigma_um"]
        assert np.mean([mae[a] for a in "xyz"]) == pytest.approx(mae["mean"], abs=0.05)
        quadratic = np.sqrt(np.mean([sigma[a] ** 2 for a in "xyz"]))
        assert quadratic == pytest.approx(sigma["mean"], abs=0.15)


GROUPS = np.array([4, 4, 1, 7, 7, 7, 2, 9, 9, 3, 5, 5])


def test_leave_one_group_out():
    folds = validation.leave_one_group_out(GROUPS)
    assert [f.tolist() for f in folds] == [[2], [6], [9], [0, 1], [10, 11], [3, 4, 5], [7, 8]]


@pytest.mark.parametrize("k", [2, 3, 7])
def test_random_group_folds_partition_the_groups(k):
    folds = validation.random_group_folds(GROUPS, k, seed=4)
    assert len(folds) == k
    assert sorted(np.concatenate(folds).tolist()) == list(range(len(GROUPS)))
    per_fold = [len(set(GROUPS[f])) for f in folds]
    assert max(per_fold) - min(per_fold) <= 1 and sum(per_fold) == 7  # equal +-1, whole
    again = validation.random_group_folds(GROUPS, k, seed=4)
    assert all(np.array_equal(a, b) for a, b in zip(folds, again, strict=True))
    other = validation.random_group_folds(GROUPS, k, seed=5)
    if k < 7:
        assert any(not np.array_equal(a, b) for a, b in zip(folds, other, strict=True))


def test_random_group_folds_follow_numpys_permutation():
    """The folds are numpy's permutation of the sorted labels, cut into equal chunks."""
    labels = np.random.default_rng(0).permutation(np.unique(GROUPS))
    folds = validation.random_group_folds(GROUPS, 3, seed=0)
    chunks = [labels[:3], labels[3:5], labels[5:]]
    for fold, chunk in zip(folds, chunks, strict=True):
        assert fold.tolist() == np.flatnonzero(np.isin(GROUPS, chunk)).tolist()


def test_too_few_groups_for_the_folds():
    with pytest.raises(ValueError, match="^k=8 folds need at least 8 groups, got 7$"):
        validation.random_group_folds(GROUPS, 8)
    assert len(validation.random_group_folds(GROUPS, 7)) == 7
    twelve = np.repeat(np.arange(12), 2)
    by_default = validation.random_group_folds(twelve)  # ten folds, seed 0
    assert len(by_default) == 10
    seeded = validation.random_group_folds(twelve, 10, 0)
    assert all(np.array_equal(a, b) for a, b in zip(by_default, seeded, strict=True))
    default_seed = validation.folds_for(_samples(), "group-kfold", k=3)
    assert [f.tolist() for f in default_seed] == [
        f.tolist() for f in validation.random_group_folds(GROUPS, 3, 0)
    ]


def test_given_split():
    split = np.array(["train", "test", "train", "test"])
    assert [f.tolist() for f in validation.given_split(split)] == [[1, 3]]
    for bad in (np.array(["train", "train"]), np.array(["test", "test"])):
        with pytest.raises(ValueError, match="^split: needs both train and test rows$"):
            validation.given_split(bad)


def _samples(split=None, n=12):
    return StaticSamples(np.zeros((n, 6)), np.zeros((n, 3)), GROUPS[:n], split)


def test_protocols_by_name_and_by_kind():
    samples = _samples()
    by_name = validation.folds_for(samples, "leave-one-group-out")
    assert [f.tolist() for f in by_name] == [
        f.tolist() for f in validation.leave_one_group_out(GROUPS)
    ]
    kfold = validation.folds_for(samples, "group-kfold", k=3, seed=2)
    assert [f.tolist() for f in kfold] == [
        f.tolist() for f in validation.random_group_folds(GROUPS, 3, 2)
    ]
    assert len(validation.folds_for(samples, "group-kfold", k=7)) == 7
    with pytest.raises(ValueError, match="k=10 folds"):  # ten folds by default
        validation.folds_for(samples, "group-kfold")
    split = _samples(np.array(["train"] * 10 + ["test"] * 2))
    assert [f.tolist() for f in validation.folds_for(split, "split")] == [[10, 11]]
    with pytest.raises(ValueError, match="^protocol 'split': the dataset has no split column$"):
        validation.folds_for(samples, "split")
    expected = "^protocol: expected one of leave-one-group-out, group-kfold, split, got 'loo'$"
    with pytest.raises(ValueError, match=expected):
        validation.folds_for(samples, "loo")
    assert validation.default_protocol(samples, recording=True) == "leave-one-group-out"
    assert validation.default_protocol(split, recording=True) == "leave-one-group-out"
    # more waypoints than folds: group folds, so that a run costs `folds` fits per model
    assert validation.default_protocol(samples, recording=True, folds=11) == "leave-one-group-out"
    assert validation.default_protocol(samples, recording=True, folds=5) == "group-kfold"
    assert validation.default_protocol(samples, recording=False) == "group-kfold"
    assert validation.default_protocol(split, recording=False) == "split"


def test_heldout_predictions_never_see_their_fold():
    """Nominal registration per fold: each fold's prediction is the model fitted without it;
    rows in no fold stay NaN."""
    from beyond_data import general_joints, measure, true_robot

    from calib_lib.calibrate import models

    robot, true_model = true_robot(seed=2)
    samples = measure(true_model, general_joints(np.random.default_rng(3), 40))
    folds = [np.arange(0, 10), np.arange(10, 20)]  # rows 20..39 are never held out
    predicted = validation.heldout_predictions("nominal", samples, robot, folds)
    assert np.isnan(predicted[20:]).all()
    for test in folds:
        train = np.setdiff1d(np.arange(40), test)
        model = models.fit("nominal", samples.subset(train), robot)
        np.testing.assert_array_equal(predicted[test], model.predict(samples.q[test]))
    everything = models.fit("nominal", samples, robot).predict(samples.q[:10])
    assert np.abs(everything - predicted[:10]).max() > 1e-9  # not fitted on its own fold


def test_metrics_file_sections_merge_and_order(tmp_path):
    path = tmp_path / "metrics.json"
    assert metrics_file.read_if_present(path) == {}
    with pytest.raises(DatasetError) as missing:
        metrics_file.read(path)
    assert missing.value.message == "metrics.json not found (has the run finished?)"
    assert missing.value.path == path
    metrics_file.update(path, table3={"a": 1}, holdout={"nominal": {"n": 1}})
    metrics_file.update(path, table3={"b": 2}, holdout={"mlssvr": {"n": 2}})
    merged = metrics_file.read(path)
    assert merged == {"table3": {"b": 2}, "holdout": {"nominal": {"n": 1}, "mlssvr": {"n": 2}}}
    metrics_file.update(path, holdout={"nominal": {"n": 3}})  # an entry is replaced whole
    content = metrics_file.read(path)
    assert content == {"table3": {"b": 2}, "holdout": {"nominal": {"n": 3}, "mlssvr": {"n": 2}}}
    text = path.read_text()
    assert text.endswith("}\n") and text.index('"holdout"') < text.index('"table3"')
    assert json.loads(text) == content and text.startswith('{\n  "holdout"')
    with pytest.raises(ValueError, match="^metrics.json has no section figures, tables$"):
        metrics_file.update(path, tables={}, figures={})
    assert metrics_file.read(path) == content  # a refused update writes nothing
    assert set(metrics_file.SECTIONS) >= {"dataset", "sync", "provenance"}


#: the sections docs/pipeline.md and the module's docstring list, in that order
DOCUMENTED = (
    "dataset data robot citation sync table3 table3_protocol holdout holdout_protocol "
    "holdout_folds hyperparameters beyond provenance"
).split()


def test_metrics_file_takes_every_documented_section(tmp_path):
    path = tmp_path / "metrics.json"
    sections = {name: {"value": k} for k, name in enumerate(DOCUMENTED)}
    metrics_file.update(path, **sections)
    assert metrics_file.read(path) == sections  # all of them at once: a subset, not less


@pytest.mark.parametrize(
    "text, message",
    [
        ("{not json", "^not a readable metrics.json \\(Expecting property name"),
        ("[1, 2]", "^not a metrics.json of the workbook \\(unknown sections\\)$"),
        (
            '{"table3": {}, "extra": 1}',
            "^not a metrics.json of the workbook \\(unknown sections\\)$",
        ),
        (b"\xff\xfe", "^not a readable metrics.json \\('utf-8' codec can't decode"),
    ],
)
def test_metrics_file_that_is_not_one(tmp_path, text, message):
    path = tmp_path / "metrics.json"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    for reader in (metrics_file.read, metrics_file.read_if_present):
        with pytest.raises(DatasetError) as error:
            reader(path)
        assert re.search(message, error.value.message), error.value.message
        assert error.value.path == path
