"""``DualMLSSVR``: a fitted MLS-SVR rebuilt from its saved state, to predict; numpy only.

A model read back from a file predicts with it (``calibrate.models.hybrid``), so
loading and predicting import no scikit-learn; ``MLSSVR.from_dual`` rebuilds the
scikit-learn estimator instead. Both predict with ``dual_values`` (the linear
kernel from its primal weights), so the numbers are the same, bit for bit.
"""

from __future__ import annotations

import numpy as np

from calib_lib.mlssvr.kernels import BLOCK_ELEMENTS, _check_kernel, _check_positive, _kernel


def dual_values(X_test, X_train, alpha, b, lam: float, kernel: str, p: float, p2: float):
    """The toolbox's MLSSVRPredict of validated inputs: (N_test, m) from alpha (N, m), b (m,).

    ``f = repmat(sum(K* alpha, 2), 1, m) + (m/lam) K* alpha + b'`` with
    K* = k(X_test, X_train), computed in row blocks to bound memory.
    """
    m = alpha.shape[1]
    rows = max(1, BLOCK_ELEMENTS // len(X_train))
    out = np.empty((len(X_test), m))
    for start in range(0, len(X_test), rows):
        block = slice(start, start + rows)
        KA = _kernel(X_test[block], X_train, kernel, p, p2) @ alpha
        out[block] = KA.sum(axis=1, keepdims=True) + (m / lam) * KA + b
    return out


def linear_weights(X_fit: np.ndarray, alpha: np.ndarray, lam: float) -> np.ndarray:
    """The linear kernel's primal weights (d, m) from its dual ones, the paper's eq. (12):
    Pi = Phi (sum_t alpha_t 1' + c A)."""
    m = alpha.shape[1]
    return X_fit.T @ (alpha.sum(axis=1, keepdims=True) + (m / lam) * alpha)


def _finite_matrix(A, name: str) -> np.ndarray:
    """A 2-D finite float64 array with a row and a column; ValueError naming it."""
    A = np.asarray(A, dtype=np.float64)
    if A.ndim != 2 or 0 in A.shape or not np.all(np.isfinite(A)):
        raise ValueError(f"{name} must be a finite 2-D array with rows and columns")
    return A


class DualMLSSVR:
    """A fitted MLS-SVR from ``X_fit`` (N, d), ``alpha`` (N, m) and ``b`` (m,), and the
    hyperparameters it was fitted with (see ``MLSSVR``); predict only.

    Its attributes have the estimator's names: gamma, lam, kernel, p, p2, X_fit_,
    alpha_, b_ (and coef_ for the linear kernel).
    """

    def __init__(self, X_fit, alpha, b, gamma, lam, kernel="rbf", p=1.0, p2=0.0):
        self.gamma, self.lam = gamma, lam
        self.kernel, self.p, self.p2 = kernel, p, p2
        _check_positive("gamma", gamma)
        _check_positive("lam", lam)
        _check_kernel(kernel, p, p2)
        self.X_fit_ = _finite_matrix(X_fit, "X_fit")
        self.alpha_ = _finite_matrix(alpha, "alpha")
        self.b_ = np.asarray(b, dtype=np.float64).ravel()
        if len(self.alpha_) != len(self.X_fit_) or self.b_.shape != (self.alpha_.shape[1],):
            raise ValueError(
                f"alpha {self.alpha_.shape} and b {self.b_.shape} do not fit "
                f"{len(self.X_fit_)} samples"
            )
        if not np.all(np.isfinite(self.b_)):
            raise ValueError("b must be finite")
        if kernel == "linear":
            self.coef_ = linear_weights(self.X_fit_, self.alpha_, lam)

    def predict(self, X) -> np.ndarray:
        """Predictions (n_samples, n_outputs) for X (n_samples, n_features)."""
        X = _finite_matrix(X, "X")
        if X.shape[1] != self.X_fit_.shape[1]:
            raise ValueError(f"X has {X.shape[1]} features, the model {self.X_fit_.shape[1]}")
        if self.kernel == "linear":
            return X @ self.coef_ + self.b_
        lam = _check_positive("lam", self.lam)
        kernel, p, p2 = _check_kernel(self.kernel, self.p, self.p2)
        return dual_values(X, self.X_fit_, self.alpha_, self.b_, lam, kernel, p, p2)
