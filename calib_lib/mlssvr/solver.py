"""The MLS-SVR's linear systems: the toolbox's literal solver and the exact fast one.

``solve_reference`` builds the toolbox's mN x mN system; ``solve_fast`` gives the
same alpha (N, m) and b (m,) as two LS-SVMs (see the package docstring), and
for the linear kernel from the primal (two ridge regressions from one SVD);
``predict_dual`` is the toolbox's prediction and ``toolbox_metrics`` its test
metrics.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from numpy.linalg import LinAlgError
from sklearn.utils import check_array
from threadpoolctl import threadpool_limits

from calib_lib.mlssvr.dual import dual_values
from calib_lib.mlssvr.kernels import (
    _check_kernel,
    _check_matrix,
    _check_positive,
    _check_xy,
    _kernel,
)


def solve_reference(
    X, Y, gamma: float, lam: float, kernel: str = "rbf", p: float = 1.0, p2: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """The toolbox's MLSSVRTrain, literally: one mN x mN system. For verification only.

    Parameters
    ----------
    X : array (N, d); Y : array (N, m) or (N,)
    gamma, lam : the regularisation parameters gamma and lambda (> 0).
    kernel, p, p2 : see :data:`KERNELS`.

    Returns
    -------
    alpha : (N, m) dual weights; b : (m,) biases.
    """
    X, Y = _check_xy(X, Y)
    gamma, lam = _check_positive("gamma", gamma), _check_positive("lam", lam)
    K = _kernel(X, X, *_check_kernel(kernel, p, p2))
    n, m = Y.shape
    H = np.empty((m * n, m * n), order="F")  # LAPACK's order: factorised in place
    for s in range(m):
        for t in range(m):
            H[s * n : (s + 1) * n, t * n : (t + 1) * n] = (1 + m / lam) * K if s == t else K
    H[np.diag_indices(m * n)] += 1.0 / gamma
    P = np.kron(np.eye(m), np.ones((n, 1)))
    y = Y.ravel(order="F")
    # H \ P and H \ y of the toolbox: one LU with partial pivoting for both.
    lu = scipy.linalg.lu_factor(H, overwrite_a=True, check_finite=False)
    sol = scipy.linalg.lu_solve(lu, np.column_stack([P, y]), check_finite=False)
    eta, nu = sol[:, :m], sol[:, m]
    S = P.T @ eta
    b = np.linalg.solve(S, eta.T @ y)
    alpha = (nu - eta @ b).reshape(n, m, order="F")
    return alpha, b


def predict_dual(
    X_test,
    X_train,
    alpha,
    b,
    lam: float,
    kernel: str = "rbf",
    p: float = 1.0,
    p2: float = 0.0,
) -> np.ndarray:
    """The toolbox's MLSSVRPredict: (N_test, m) predictions from alpha (N, m) and b (m,).

    ``f = repmat(sum(K* alpha, 2), 1, m) + (m/lam) K* alpha + b'`` with
    K* = k(X_test, X_train), computed in row blocks to bound memory.
    """
    X_test, X_train = _check_matrix(X_test, "X_test"), _check_matrix(X_train, "X_train")
    if X_test.shape[1] != X_train.shape[1]:
        raise ValueError(
            f"X_test has {X_test.shape[1]} features but X_train has {X_train.shape[1]}"
        )
    alpha = np.asarray(alpha, dtype=np.float64)
    if alpha.ndim != 2 or len(alpha) != len(X_train):
        raise ValueError(f"alpha must have shape ({len(X_train)}, m), got {alpha.shape}")
    b = np.asarray(b, dtype=np.float64).ravel()
    if b.shape != (alpha.shape[1],):
        raise ValueError(f"b must have {alpha.shape[1]} entries, got {b.size}")
    lam = _check_positive("lam", lam)
    kernel, p, p2 = _check_kernel(kernel, p, p2)
    return dual_values(X_test, X_train, alpha, b, lam, kernel, p, p2)


def _cholesky_pair(K: np.ndarray, gamma: float, systems) -> list[np.ndarray]:
    """Solve (a K + I/gamma) x = R for at most two (a, R), in the buffer K (destroyed).

    a K + I/gamma = a (K + I/(a gamma)): the first system is factorised in the lower
    triangle and the second in the upper one, which the first left untouched, so
    both share one N x N buffer. LinAlgError when a matrix is not positive definite,
    also when its smallest pivot is below N eps times its trace (singular to rounding).

    The factorisation runs on one thread: OpenBLAS's threaded dpotrf (0.3.30 in
    scipy's wheels) segfaults from N of about 16000 with two threads (as in
    OpenMathLib/OpenBLAS#2562), and below that it ran 2-10x slower than one
    thread on the 2-core machine this was measured on.
    """
    Kf = K.T  # Fortran-ordered view (K is symmetric): LAPACK works on it in place
    diag = np.diag(Kf).copy()
    solutions = []
    for index, (a, R) in enumerate(systems):
        np.fill_diagonal(Kf, diag + 1.0 / (a * gamma))
        with threadpool_limits(1, user_api="blas"):
            factor = scipy.linalg.cho_factor(
                Kf, lower=index == 0, overwrite_a=True, check_finite=False
            )
        pivots = np.diag(factor[0]) ** 2  # whether rounding let a singular matrix through:
        if pivots.min() <= len(diag) * np.finfo(float).eps * pivots.sum():  # N eps trace
            raise LinAlgError("a K + I/gamma is not positive definite to working precision")
        solutions.append(scipy.linalg.cho_solve(factor, R, check_finite=False) / a)
    return solutions


def _spectral_pair(U: np.ndarray, s: np.ndarray, gamma: float, systems) -> list[np.ndarray]:
    """Solve (a K + I/gamma) x = R for each (a, R), with K = U diag(s) U'.

    U (N, r) is orthonormal; when r < N, K is zero on the complement of U (the
    linear kernel's thin SVD) and the inverse there is gamma I. LinAlgError when a
    matrix is singular to working precision (possible for indefinite kernels).
    """
    solutions = []
    for a, R in systems:
        den = a * s + 1.0 / gamma
        scale = max(np.abs(den).max(), 1.0 / gamma)
        if np.abs(den).min() <= len(U) * np.finfo(float).eps * scale:
            raise LinAlgError(f"a K + I/gamma is singular for gamma={gamma}, a={a}")
        T = U.T @ R
        x = U @ (T / den[:, None])
        if U.shape[1] < U.shape[0]:
            x += gamma * (R - U @ T)
        solutions.append(x)
    return solutions


def _kernel_pair(X: np.ndarray, gamma: float, kernel: str, p: float, p2: float, systems):
    """Solve the LS-SVM systems of a kernel: Cholesky in place, eigh when not definite."""
    try:
        return _cholesky_pair(_kernel(X, X, kernel, p, p2), gamma, systems)
    except LinAlgError:  # indefinite kernel (poly, sigmoid): the factorisation broke K
        s, U = scipy.linalg.eigh(_kernel(X, X, kernel, p, p2), overwrite_a=True)
        return _spectral_pair(U, s, gamma, systems)


def _lssvm(solution: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weights and biases of LS-SVMs from [A^-1 1, A^-1 R]: b = 1'A^-1 R / 1'A^-1 1."""
    u, V = solution[:, 0], solution[:, 1:]
    s = u.sum()
    if not np.isfinite(s) or s == 0.0:
        raise LinAlgError("1' A^-1 1 = 0: the biases are not determined (S is singular)")
    b = V.sum(axis=0) / s
    return V - np.outer(u, b), b


def _solve_split(solve_systems, Y: np.ndarray, lam: float) -> tuple[np.ndarray, np.ndarray]:
    """MLS-SVR as two LS-SVMs: the output mean with A0, the deviations with A1."""
    n, m = Y.shape
    c = m / lam
    ones = np.ones((n, 1))
    ybar = Y.mean(axis=1, keepdims=True)
    systems = [(m + c, np.hstack([ones, ybar]))]
    if m > 1:
        systems.append((c, np.hstack([ones, Y - ybar])))
    solutions = solve_systems(systems)
    alpha_mean, b_mean = _lssvm(solutions[0])
    alpha, b = np.repeat(alpha_mean, m, axis=1), np.repeat(b_mean, m)
    if m > 1:
        alpha_dev, b_dev = _lssvm(solutions[1])
        alpha += alpha_dev
        b += b_dev
    if not (np.all(np.isfinite(alpha)) and np.all(np.isfinite(b))):
        raise LinAlgError(f"the MLS-SVR system is numerically singular (lam={lam})")
    return alpha, b


def _centred_problem(X: np.ndarray, Y: np.ndarray):
    """The linear kernel's two ridge regressions in the basis of one thin SVD.

    Returns (column means of X, U, singular values, V', target means, U' times the
    centred targets): the SVD is that of X with its column means removed, the
    targets are [ybar, Y - ybar] (the output mean, then the deviations from it).
    """
    mean = X.mean(axis=0)
    U, sigma, Vt = np.linalg.svd(X - mean, full_matrices=False)
    ybar = Y.mean(axis=1, keepdims=True)
    targets = np.hstack([ybar, Y - ybar])
    targets_mean = targets.mean(axis=0)
    return mean, U, sigma, Vt, targets_mean, U.T @ (targets - targets_mean)


def _ridge_parameters(gamma, lam, m: int):
    """Ridge parameters of the mean output and of the deviations, for the linear kernel.

    In the primal, minimising over w0 leaves |w_mean|^2 lam / (1 + lam) / 2 +
    lam / (2m) sum_t |w_t - w_mean|^2: with the data term gamma/2 sum_t |xi_t|^2
    the mean output is a ridge regression with parameter lam / ((1 + lam) m gamma)
    and each deviation one with lam / (m gamma), biases unpenalised.
    """
    return lam / ((1.0 + lam) * m * gamma), lam / (m * gamma)


def _linear_primal(X: np.ndarray, Y: np.ndarray, gamma: float, lam: float):
    """Primal weights W (d, m) and biases b (m,) of the linear-kernel MLS-SVR.

    Two ridge regressions on the centred features, solved from one SVD, so the
    condition number is never squared: exact and stable also for nearly
    collinear features (such as FK regressors) and large gamma.
    """
    m = Y.shape[1]
    mean, _, sigma, Vt, targets_mean, projected = _centred_problem(X, Y)
    W = np.empty((X.shape[1], 1 + m))
    for columns, ridge in zip(
        (slice(0, 1), slice(1, None)), _ridge_parameters(gamma, lam, m), strict=True
    ):
        W[:, columns] = Vt.T @ ((sigma / (sigma**2 + ridge))[:, None] * projected[:, columns])
    b = targets_mean - mean @ W
    return W[:, :1] + W[:, 1:], b[0] + b[1:]


def solve_fast(
    X, Y, gamma: float, lam: float, kernel: str = "rbf", p: float = 1.0, p2: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """The same alpha (N, m) and b (m,) as :func:`solve_reference`, without the mN x mN H.

    Two N x N factorisations in one buffer (peak memory one kernel matrix); for
    the linear kernel the primal, two ridge regressions from one SVD of the
    centred X, O(N d^2). Parameters as in
    :func:`solve_reference`. LinAlgError if the system is singular.
    """
    X, Y = _check_xy(X, Y)
    gamma, lam = _check_positive("gamma", gamma), _check_positive("lam", lam)
    kernel, p, p2 = _check_kernel(kernel, p, p2)
    if kernel == "linear":
        W, b = _linear_primal(X, Y, gamma, lam)
        return gamma * (Y - X @ W - b), b  # KKT: alpha = gamma xi
    return _solve_split(lambda systems: _kernel_pair(X, gamma, kernel, p, p2, systems), Y, lam)


def toolbox_metrics(Y_true, Y_pred) -> tuple[np.ndarray, np.ndarray]:
    """The toolbox's test metrics per output, each (m,).

    TSE: total squared error sum_i (pred - true)^2. R2: squared Pearson
    correlation of prediction and truth (not the coefficient of determination);
    NaN where either column is constant, as in the toolbox.
    """
    Y_true = check_array(Y_true, dtype=np.float64, ensure_2d=False, input_name="Y_true")
    Y_pred = check_array(Y_pred, dtype=np.float64, ensure_2d=False, input_name="Y_pred")
    if Y_true.shape != Y_pred.shape:
        raise ValueError(f"Y_pred has shape {Y_pred.shape} but Y_true has {Y_true.shape}")
    Y_true, Y_pred = Y_true.reshape(len(Y_true), -1), Y_pred.reshape(len(Y_pred), -1)
    tse = ((Y_pred - Y_true) ** 2).sum(axis=0)
    dt, dp = Y_true - Y_true.mean(axis=0), Y_pred - Y_pred.mean(axis=0)
    norms = (dt**2).sum(axis=0) * (dp**2).sum(axis=0)
    cov = (dt * dp).sum(axis=0)
    r2 = np.full(len(tse), np.nan)
    np.divide(cov**2, norms, out=r2, where=norms > 0)
    return tse, r2
