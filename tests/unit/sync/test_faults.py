"""Faults in otherwise good recordings: the pipeline copes and says what it found."""

import numpy as np
import pytest
from clock_truth import BLUNDER_CLOCK_S, assert_clock

from calib_lib import io, sync
from calib_lib.evaluate import metrics, validation
from calib_lib.io.truth import read_truth
from calib_lib.simulate import faults, simulate, write_recording


def _synchronised(tmp_path, rec, joint_fault=None):
    """(dataset, sync result, truth clock) of a recording written, maybe damaged, and read."""
    folder = write_recording(rec, tmp_path)
    if joint_fault is not None:
        t, q = joint_fault(rec.joint_t, rec.joint_q)
        io.write_joints(folder / "joints.csv", t, q)
    data = io.load_dataset(folder)
    truth = read_truth(folder).spec["clock"]
    return data, sync.synchronize(data.joints, data.tracker, data.robot), truth


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    return _synchronised(tmp_path_factory.mktemp("clean"), simulate("quick", seed=31))[1]


def test_beam_breaks(tmp_path, clean):
    rec = simulate("quick", seed=31, dropout=0.10)
    data, result, truth = _synchronised(tmp_path, rec)
    assert result.counts["tracker_read"] == pytest.approx(0.9 * 750, abs=2)
    assert_clock(result, rec, truth)
    assert result.counts["static"] >= 0.8 * clean.counts["static"]


def test_gross_blunders_stay_out_of_the_static_points(tmp_path, clean):
    rec = simulate("quick", seed=31, outliers=0.02)
    data, result, truth = _synchronised(tmp_path, rec)
    assert rec.tracker_outlier.sum() == 15
    blunders = set(np.round(rec.tracker_t[rec.tracker_outlier], 4))
    assert not blunders & set(np.round(result.time, 4))
    assert_clock(result, rec, truth, within=BLUNDER_CLOCK_S)
    assert abs(result.counts["static"] - clean.counts["static"]) <= 0.1 * clean.counts["static"]


def test_clock_drift_of_100_ppm(tmp_path):
    rec = simulate("paper", seed=32, drift_ppm=100.0)
    data, result, truth = _synchronised(tmp_path, rec)
    assert truth["drift_ppm"] == 100.0
    assert_clock(result, rec, truth)
    assert np.abs(result.q - rec.tracker_q[result.static]).max() < 1e-4
    assert 170 <= result.counts["static"] <= 250


def test_duplicated_and_out_of_order_joint_samples(tmp_path, clean):
    rng = np.random.default_rng(3)

    def damage(t, q):
        return faults.swap_neighbours(rng, *faults.duplicate_samples(rng, t, q, 0.01), 0.005)

    rec = simulate("quick", seed=31)
    data, result, truth = _synchronised(tmp_path, rec, damage)
    notes = " ".join(data.joints.notes)
    duplicated = int(round(0.01 * len(rec.joint_t)))  # what duplicate_samples repeats
    assert f"dropped {duplicated} rows whose time repeats" in notes
    assert "sorted by time" in notes
    assert data.joints.dropped_duplicates == duplicated
    assert_clock(result, rec, truth)
    assert result.counts["static"] == clean.counts["static"]
    assert np.abs(result.q - clean.q).max() < 1e-9


def test_angles_wrapping_across_pi(tmp_path, clean):
    data, result, _ = _synchronised(
        tmp_path, simulate("quick", seed=31), lambda t, q: (t, faults.wrap_joint(q))
    )
    assert np.ptp(data.joints.q[:, 5]) > 6.0  # the file's wrist 3 jumps by 2 pi
    assert result.counts["static"] == clean.counts["static"]
    assert np.abs(result.xyz - clean.xyz).max() == 0.0
    turned = np.angle(np.exp(1j * (result.q[:, 5] - clean.q[:, 5])))
    assert np.ptp(turned) < 1e-9  # the same angle up to the constant shift


def test_robot_stop_in_the_middle(tmp_path, clean):
    rec = simulate("quick", seed=31, stop=4.0)
    data, result, _ = _synchronised(tmp_path, rec)
    assert result.groups == clean.groups + 1  # the stop is a static group of its own
    assert result.counts["static"] >= clean.counts["static"] + 30


def _geometric_heldout_mae(data, result, robust):
    samples = result.samples()
    folds = validation.leave_one_group_out(samples.group)
    predicted = validation.heldout_predictions(
        "geometric", samples, data.robot, folds, robust=robust
    )
    return metrics.axis_stats(predicted, samples.xyz)["mae_um"]["mean"]


def test_robust_geometric_model_on_a_faulty_recording(tmp_path):
    """All faults at once: held-out MAE within 1.3x of the clean recording's."""
    clean_data, clean_result, _ = _synchronised(tmp_path / "clean", simulate("paper", seed=34))
    rng = np.random.default_rng(5)
    rec = simulate("paper", seed=34, dropout=0.10, outliers=0.02, drift_ppm=100.0, stop=5.0)

    def damage(t, q):
        t, q = faults.duplicate_samples(rng, t, faults.wrap_joint(q), 0.01)
        return faults.swap_neighbours(rng, t, q, 0.005)

    data, result, _ = _synchronised(tmp_path / "faulty", rec, damage)
    clean = _geometric_heldout_mae(clean_data, clean_result, robust=False)
    faulty = _geometric_heldout_mae(data, result, robust=True)
    assert faulty <= 1.3 * clean, (faulty, clean)
    assert clean < 35.0  # near the simulated noise floor (about 26 um)
