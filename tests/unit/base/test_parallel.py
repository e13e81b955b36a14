"""Folds on worker processes give what a serial loop gives, bit for bit."""

import numpy as np
import pytest

from calib_lib import parallel
from calib_lib.errors import DatasetError


def square_or_fail(x):
    if x < 0:
        raise DatasetError("/data/poses.csv", f"row {-x}: not a number")
    return np.arange(3.0) * x


def worker_pid(_):
    import os

    return os.getpid()


@pytest.fixture
def two_workers(monkeypatch):
    monkeypatch.setenv(parallel.WORKERS_VARIABLE, "2")


def test_results_keep_the_items_order_and_errors_reach_the_caller(two_workers):
    got = parallel.map_each(square_or_fail, [3, 1, 2], "squares")
    assert [g.tolist() for g in got] == [[0, 3, 6], [0, 1, 2], [0, 2, 4]]
    with pytest.raises(DatasetError, match=r"^/data/poses.csv: row 4: not a number$") as err:
        parallel.map_each(square_or_fail, [1, -4], "squares")
    assert err.value.message == "row 4: not a number"


def test_calls_inside_a_shared_pool_use_the_same_workers_and_it_ends_with_them(two_workers):
    import os

    with parallel.shared_pool():
        first = set(parallel.map_each(worker_pid, range(6), "pids"))
        second = set(parallel.map_each(worker_pid, range(6), "pids"))
        assert len(first | second) <= 2 and os.getpid() not in first
        with pytest.raises(DatasetError):  # an error leaves the pool usable
            parallel.map_each(square_or_fail, [1, -2, 3], "squares")
        assert set(parallel.map_each(worker_pid, range(4), "pids")) <= first | second
    assert "pool" not in parallel._state
    assert not set(parallel.map_each(worker_pid, range(4), "pids")) & (first | second)


def test_the_workers_variable(monkeypatch):
    monkeypatch.setenv(parallel.WORKERS_VARIABLE, "3")
    assert parallel.workers() == 3
    for bad in ("0", "two", "-1"):
        monkeypatch.setenv(parallel.WORKERS_VARIABLE, bad)
        with pytest.raises(ValueError, match="CALIB_WORKERS="):
            parallel.workers()


def test_heldout_folds_and_the_ablation_on_workers_equal_the_serial_ones(monkeypatch):
    from beyond_data import general_joints, measure, true_robot

    from calib_lib.evaluate import ablation, validation

    robot, truth = true_robot(seed=4, stiffness=2e5)
    samples = measure(truth, general_joints(np.random.default_rng(8), 60))
    folds = validation.folds_for(samples, "group-kfold", k=3)
    serial = validation.heldout_predictions("hybrid", samples, robot, folds)
    table, rows = ablation.ablation(samples, robot, folds, kernel=False)
    monkeypatch.setenv(parallel.WORKERS_VARIABLE, "2")
    assert np.array_equal(validation.heldout_predictions("hybrid", samples, robot, folds), serial)
    table2, rows2 = ablation.ablation(samples, robot, folds, kernel=False)
    assert table2.equals(table) and rows2.keys() == rows.keys()
    assert all(np.array_equal(rows2[k], rows[k], equal_nan=True) for k in rows)
