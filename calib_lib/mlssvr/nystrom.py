"""The rbf MLS-SVR through M landmarks (Nystrom): cost linear in the number of samples.

The exact MLS-SVR factorises an N x N kernel matrix, O(N^3) time and O(N^2)
memory. With M landmarks L (rows of X), the kernel is approximated by
K ~ K_XL W^+ K_LX, W = k(L, L) = V diag(s) V': the features
phi(x) = k(x, L) V diag(s)^-1/2 (eigenvalues below M eps s_max dropped) give
K ~ Phi Phi', and the MLS-SVR with that kernel is the linear-kernel MLS-SVR on
the features: two ridge regressions (``solver._ridge_parameters``), solved here
from the eigendecomposition of the features' centred Gram matrix, O(N M^2).
The fitted model is written as an ordinary dual on the landmarks
(``dual_on_landmarks``), so ``predict_dual`` and the model files need nothing new.

Williams and Seeger, "Using the Nystrom method to speed up kernel machines",
NIPS 13 (2001).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import scipy.linalg

from calib_lib.mlssvr.kernels import _kernel
from calib_lib.mlssvr.solver import _ridge_parameters


def landmark_rows(n: int, m: int, seed: int = 0) -> np.ndarray:
    """Sorted indices of min(m, n) rows drawn without replacement (numpy default_rng(seed))."""
    if m >= n:
        return np.arange(n)
    return np.sort(np.random.default_rng(seed).choice(n, m, replace=False))


def features(X: np.ndarray, landmarks: np.ndarray, p: float) -> tuple[np.ndarray, np.ndarray]:
    """(Phi (N, r), T (M, r)): the rbf features of X on the landmarks, Phi = k(X, L) T."""
    s, V = scipy.linalg.eigh(_kernel(landmarks, landmarks, "rbf", p, 0.0), overwrite_a=True)
    keep = s > len(landmarks) * np.finfo(float).eps * s.max()
    T = V[:, keep] / np.sqrt(s[keep])
    return _kernel(X, landmarks, "rbf", p, 0.0) @ T, T


def _targets(Y: np.ndarray) -> np.ndarray:
    """[ybar, Y - ybar]: the output mean, then the deviations from it (N, 1 + m)."""
    ybar = Y.mean(axis=1, keepdims=True)
    return np.hstack([ybar, Y - ybar])


class _Ridge:
    """The centred ridge problems of training features Phi (n, r) and targets (n, k)."""

    def __init__(self, Phi: np.ndarray, targets: np.ndarray):
        self.mean = Phi.mean(axis=0)
        self.targets_mean = targets.mean(axis=0)
        centred = Phi - self.mean
        self.s, self.V = scipy.linalg.eigh(centred.T @ centred)
        self.s = np.maximum(self.s, 0.0)  # rounding below zero: the ridge regularises
        self.projected = self.V.T @ (centred.T @ (targets - self.targets_mean))  # (r, k)

    def weights(self, ridge: float, columns: slice) -> np.ndarray:
        """W (r, k') of the target columns at one ridge parameter."""
        return self.V @ (self.projected[:, columns] / (self.s + ridge)[:, None])


def fit_primal(Phi: np.ndarray, Y: np.ndarray, gamma: float, lam: float):
    """Weights W (r, m) and biases b (m,) of the linear MLS-SVR on features Phi (N, r)."""
    ridge = _Ridge(Phi, _targets(Y))
    ridge_mean, ridge_dev = _ridge_parameters(gamma, lam, Y.shape[1])
    W = np.hstack(
        [ridge.weights(ridge_mean, slice(0, 1)), ridge.weights(ridge_dev, slice(1, None))]
    )
    b = ridge.targets_mean - ridge.mean @ W
    return W[:, :1] + W[:, 1:], b[0] + b[1:]


def dual_on_landmarks(T: np.ndarray, W: np.ndarray, lam: float) -> np.ndarray:
    """alpha (M, m) on the landmarks whose toolbox prediction is k(x, L) T W + b.

    The toolbox predicts k(x, L) (alpha 1 1' + (m / lam) alpha) + b; with beta = T W,
    alpha = (lam / m) (beta - s 1'), s = lam beta 1 / (m (1 + lam)), gives exactly beta.
    """
    beta = T @ W
    m = beta.shape[1]
    s = lam * beta.sum(axis=1, keepdims=True) / (m * (1.0 + lam))
    return (lam / m) * (beta - s)


def fit(X, Y, gamma: float, lam: float, p: float, landmarks: np.ndarray):
    """(alpha (M, m), b (m,)) of the rbf MLS-SVR through the landmarks (M, d), for predict_dual."""
    Phi, T = features(X, landmarks, p)
    W, b = fit_primal(Phi, Y, gamma, lam)
    return dual_on_landmarks(T, W, lam), b


def grid_table(X, Y, folds, landmarks, gammas, lams, ps) -> pd.DataFrame:
    """CV mse at every (gamma, lambda, p), in grid_search's table layout and order.

    folds: test-row indices; mse = the squared test errors of all folds and outputs
    divided by Y.size, as ``grid_search``.
    """
    m = Y.shape[1]
    ridge_mean, ridge_dev = _ridge_parameters(gammas[:, None], lams[None, :], m)  # (G, L)
    ps = np.asarray(ps, dtype=float)
    sse = np.zeros((len(gammas), len(lams), len(ps)))
    for k, p in enumerate(ps):
        Phi, _ = features(X, landmarks, p)
        for test in folds:
            train = np.setdiff1d(np.arange(len(X)), test)
            ridge = _Ridge(Phi[train], _targets(Y[train]))
            Z = (Phi[test] - ridge.mean) @ ridge.V  # (n_te, r)
            pred = ridge.targets_mean[0] + ridge.targets_mean[1:]  # (m,)
            for parameter, columns in ((ridge_mean, slice(0, 1)), (ridge_dev, slice(1, None))):
                P = ridge.projected[:, columns]  # (r, k')
                weighted = P[None, None] / (ridge.s + parameter[..., None])[..., None]
                fitted = Z @ np.moveaxis(weighted, 2, 0).reshape(len(ridge.s), -1)
                pred = pred + fitted.reshape(len(test), *parameter.shape, P.shape[1])
            sse[:, :, k] += ((pred - Y[test][:, None, None, :]) ** 2).sum(axis=(0, 3))
    G, L, P = np.meshgrid(np.log2(gammas), np.log2(lams), np.log2(ps), indexing="ij")
    return pd.DataFrame(
        {
            "log2_gamma": G.ravel(),
            "log2_lam": L.ravel(),
            "log2_p": P.ravel(),
            "mse": (sse / Y.size).ravel(),
        }
    )
