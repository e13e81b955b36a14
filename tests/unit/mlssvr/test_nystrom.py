"""The Nystrom MLS-SVR against the exact one (the toolbox's literal solver and grid loop)."""

import numpy as np
import pytest

from calib_lib.mlssvr import MLSSVR, make_folds, nystrom, predict_dual
from calib_lib.mlssvr.kernels import kernel_matrix
from calib_lib.mlssvr.search import grid_search_reference
from calib_lib.mlssvr.solver import solve_reference

GAMMAS = 2.0 ** np.array([-3.0, 2.0, 7.0])
LAMS = 2.0 ** np.array([-4.0, 0.0, 5.0])
PS = 2.0 ** np.array([-1.0, 1.0])


def _data(n: int, seed: int = 3):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1.5, 1.5, (n, 4))
    clean = np.stack([np.sin(2 * X[:, 0]), np.cos(X[:, 1]) * X[:, 2], X[:, 3] ** 2], axis=1)
    return X, clean, clean + 0.05 * rng.standard_normal((n, 3))


@pytest.mark.parametrize(("gamma", "lam", "p"), [(4.0, 0.5, 1.0), (100.0, 8.0, 0.3)])
def test_with_every_sample_a_landmark_it_is_the_toolboxs_mlssvr(gamma, lam, p):
    X, _, Y = _data(120)
    alpha, b = nystrom.fit(X, Y, gamma, lam, p, landmarks=X)
    reference = predict_dual(
        X[:30] + 0.1, X, *solve_reference(X, Y, gamma, lam, "rbf", p), lam, "rbf", p
    )
    got = predict_dual(X[:30] + 0.1, X, alpha, b, lam, "rbf", p)
    assert np.max(np.abs(got - reference)) < 1e-8 * np.max(np.abs(reference))


def test_the_dual_on_the_landmarks_predicts_the_primal_features_model():
    X, _, Y = _data(200)
    landmarks = X[nystrom.landmark_rows(len(X), 40)]
    Phi, T = nystrom.features(X, landmarks, 0.7)
    W, b = nystrom.fit_primal(Phi, Y, 10.0, 2.0)
    alpha = nystrom.dual_on_landmarks(T, W, 2.0)
    primal = kernel_matrix(X, landmarks, "rbf", 0.7) @ T @ W + b
    assert np.allclose(predict_dual(X, landmarks, alpha, b, 2.0, "rbf", 0.7), primal, atol=1e-12)


def test_the_grid_with_every_sample_a_landmark_is_the_toolboxs_grid_loop():
    X, _, Y = _data(90)
    folds = make_folds(len(X), 3, "grouped", np.arange(len(X)) // 3)
    table = nystrom.grid_table(X, Y, folds, X, GAMMAS, LAMS, PS)
    reference = grid_search_reference(X, Y, folds, "rbf", GAMMAS, LAMS, PS)
    assert list(table.columns) == ["log2_gamma", "log2_lam", "log2_p", "mse"]
    assert np.allclose(table["mse"], reference, rtol=1e-8, atol=0)
    assert table.iloc[0][["log2_gamma", "log2_lam", "log2_p"]].tolist() == [-3.0, -4.0, -1.0]


def test_a_few_landmarks_lose_little_on_a_smooth_function():
    X, clean, Y = _data(1500)
    test, train = np.arange(1000, 1500), np.arange(1000)
    hp = {"gamma": 20.0, "lam": 1.0, "p": 0.5}
    exact = MLSSVR(kernel="rbf", **hp).fit(X[train], Y[train]).predict(X[test])
    landmarks = X[train][nystrom.landmark_rows(len(train), 500)]
    alpha, b = nystrom.fit(X[train], Y[train], **hp, landmarks=landmarks)
    few = predict_dual(X[test], landmarks, alpha, b, hp["lam"], "rbf", hp["p"])
    error = {
        k: np.sqrt(np.mean((v - clean[test]) ** 2)) for k, v in (("exact", exact), ("few", few))
    }
    assert error["exact"] < 0.04  # the exact fit recovers the function below the noise (0.05)
    assert error["few"] < 1.05 * error["exact"], error  # half the samples as landmarks


def test_landmark_rows_are_sorted_distinct_and_all_rows_when_there_are_few():
    rows = nystrom.landmark_rows(1000, 100, seed=4)
    assert len(np.unique(rows)) == 100 and np.all(np.diff(rows) > 0) and rows.max() < 1000
    assert np.array_equal(nystrom.landmark_rows(50, 100), np.arange(50))
