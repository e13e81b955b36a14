"""Multi-output least-squares support vector regression (MLS-SVR) of Xu et al. (2013).

Generic machine learning: no robotics here. For inputs ``X`` (N, d) and outputs
``Y`` (N, m), MLS-SVR finds dual weights ``alpha`` (N, m) and biases ``b`` (m,)
from the linear system of the authors' MATLAB toolbox (MLSSVRTrain)::

    H = repmat(K, m, m) + (m/lambda) blockdiag(K, ..., K) + I/gamma     (mN x mN)
    P = blockdiag(1_N, ..., 1_N)                                         (mN x m)
    H eta = P,  H nu = y (outputs stacked column by column),  S = P' eta,
    b = S^-1 eta' y,  alpha = nu - eta b,

and predicts ``f(x) = repmat(sum_t K* alpha_t, 1, m) + (m/lambda) K* alpha + b'``.

The exact fast solution. With c = m/lambda, H = (11' + c I_m) kron K + I/gamma.
The m x m matrix 11' + c I has eigenvalue m + c on the output mean and c on the
m - 1 deviations from it, so H^-1 = (11'/m) kron A0^-1 + (I - 11'/m) kron A1^-1
with the two N x N LS-SVM matrices::

    A0 = (m + c) K + I/gamma,   A1 = c K + I/gamma.

Working the toolbox's steps through this inverse gives two independent LS-SVMs:
the row mean ybar of Y fitted with A0 and the deviations Y - ybar 1' fitted with
A1, each with the usual bias ``b = 1'A^-1 r / 1'A^-1 1`` and weights
``A^-1 (r - 1 b)``; then ``alpha = alpha_mean 1' + alpha_dev`` and
``b = b_mean + b_dev``. A single kernel fit factorises A0 and A1 in one N x N
buffer (Cholesky of the lower, then of the upper triangle); the linear kernel is
solved in feature space from a thin SVD of X, at a cost linear in N; the grid
search shares one eigendecomposition of K per fold and kernel width across all
(gamma, lambda).

References
----------
S. Xu, X. An, X. Qiao, L. Zhu, L. Li, "Multi-output least-squares support vector
regression machines", Pattern Recognition Letters 34 (2013) 1078-1084.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from numbers import Integral, Real

import numpy as np
import pandas as pd
import scipy.linalg
from numpy.linalg import LinAlgError
from scipy.spatial.distance import cdist
from sklearn.base import BaseEstimator, MultiOutputMixin, RegressorMixin
from sklearn.utils import check_array
from sklearn.utils.validation import check_is_fitted, validate_data
from threadpoolctl import threadpool_limits
from tqdm import tqdm

__all__ = [
    "DEFAULT_GAMMAS",
    "DEFAULT_LAMS",
    "DEFAULT_PS",
    "KERNELS",
    "MLSSVR",
    "GridSearchResult",
    "grid_search",
    "kernel_matrix",
    "make_folds",
    "predict_dual",
    "solve_fast",
    "solve_reference",
    "toolbox_metrics",
]

#: Kernels, with the toolbox's parameterisation (d = number of features)::
#:
#:     linear   x'z
#:     poly     (x'z + p)^p2
#:     rbf      exp(-p ||x - z||^2)
#:     erbf     exp(-||x - z|| / (2 p^2)) + p2
#:     sigmoid  tanh(p x'z / d + p2)
KERNELS = ("linear", "poly", "rbf", "erbf", "sigmoid")
_KERNELS_WITH_P = ("poly", "rbf", "erbf", "sigmoid")

#: The toolbox's default grid (GridMLSSVR): 2^(-5:2:15), 2^(-10:2:10), 2^(-15:2:3).
DEFAULT_GAMMAS = 2.0 ** np.arange(-5, 16, 2)
DEFAULT_LAMS = 2.0 ** np.arange(-10, 11, 2)
DEFAULT_PS = 2.0 ** np.arange(-15, 4, 2)

_FOLD_KINDS = ("contiguous", "shuffled", "grouped")
_BLOCK_ELEMENTS = 2**24  # kernel entries held at once (128 MB): predictions, grid widths
_AUTO_PROGRESS_SAMPLES = 2000  # progress bar by default from this many samples


# --------------------------------------------------------------------------- input checks


def _check_matrix(A, name: str) -> np.ndarray:
    """2-D finite float64 array with at least one row and column; ValueError naming it."""
    return check_array(A, dtype=np.float64, input_name=name)


def _check_xy(X, Y) -> tuple[np.ndarray, np.ndarray]:
    """X (N, d) and Y as (N, m): finite, matching rows."""
    X = _check_matrix(X, "X")
    Y = check_array(Y, dtype=np.float64, ensure_2d=False, input_name="Y")
    if Y.ndim == 1:
        Y = Y[:, None]
    if Y.ndim != 2:
        raise ValueError(f"Y must be 1-D or 2-D, got {Y.ndim} dimensions")
    if len(Y) != len(X):
        raise ValueError(f"Y has {len(Y)} rows but X has {len(X)}")
    return X, Y


def _check_positive(name: str, value) -> float:
    """A finite real > 0, else ValueError naming it."""
    if isinstance(value, bool) or not isinstance(value, Real) or not 0 < value < np.inf:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


def _check_kernel(kernel, p, p2) -> tuple[str, float, float]:
    """Kernel name and its two parameters, validated."""
    if kernel not in KERNELS:
        raise ValueError(f"kernel must be one of {KERNELS}, got {kernel!r}")
    if isinstance(p2, bool) or not isinstance(p2, Real) or not np.isfinite(p2):
        raise ValueError(f"p2 must be a finite number, got {p2!r}")
    return kernel, _check_positive("p", p), float(p2)


def _check_grid(name: str, values, default: np.ndarray) -> np.ndarray:
    """A non-empty 1-D grid of positive finite numbers (default when None)."""
    if values is None:
        return default
    grid = np.atleast_1d(np.asarray(values, dtype=np.float64))
    if grid.ndim != 1 or grid.size == 0 or not np.all(np.isfinite(grid) & (grid > 0)):
        raise ValueError(f"{name} must be a non-empty 1-D list of finite numbers > 0")
    return grid


# --------------------------------------------------------------------------- kernels


def _fill_kernel(out: np.ndarray, X: np.ndarray, Z: np.ndarray, kernel: str, p, p2) -> None:
    """Write k(X_i, Z_j) into ``out`` (len(X), len(Z)) in place, without N x N temporaries."""
    if kernel in ("rbf", "erbf"):
        cdist(X, Z, "sqeuclidean", out=out)  # exact differences, not |x|^2 + |z|^2 - 2x'z
        if kernel == "rbf":
            out *= -p
        else:
            np.sqrt(out, out=out)
            out *= -1.0 / (2.0 * p * p)
        np.exp(out, out=out)
        if kernel == "erbf":
            out += p2
        return
    np.matmul(X, Z.T, out=out)
    if kernel == "poly":
        out += p
        np.power(out, p2, out=out)
    elif kernel == "sigmoid":
        out *= p / X.shape[1]
        out += p2
        np.tanh(out, out=out)


def _kernel(X: np.ndarray, Z: np.ndarray, kernel: str, p: float, p2: float) -> np.ndarray:
    """Kernel matrix of validated inputs; ValueError when it is not finite."""
    out = np.empty((len(X), len(Z)))
    with np.errstate(invalid="ignore", over="ignore"):  # reported below
        _fill_kernel(out, X, Z, kernel, p, p2)
    if not np.isfinite(out.sum()):
        raise ValueError(
            f"the {kernel!r} kernel with p={p}, p2={p2} has non-finite values "
            "(poly: x'z + p < 0 with a non-integer degree p2, or overflow)"
        )
    return out


def kernel_matrix(X, Z=None, kernel: str = "rbf", p: float = 1.0, p2: float = 0.0) -> np.ndarray:
    """Kernel matrix K[i, j] = k(X[i], Z[j]), shape (len(X), len(Z)); Z defaults to X.

    The formulas are those of :data:`KERNELS` (the toolbox's Kerfun), with the
    first parameter ``p`` and the second ``p2``.
    """
    X = _check_matrix(X, "X")
    Z = X if Z is None else _check_matrix(Z, "Z")
    if Z.shape[1] != X.shape[1]:
        raise ValueError(f"Z has {Z.shape[1]} features but X has {X.shape[1]}")
    return _kernel(X, Z, *_check_kernel(kernel, p, p2))


# --------------------------------------------------------------------------- reference solver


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
    m = alpha.shape[1]
    rows = max(1, _BLOCK_ELEMENTS // len(X_train))
    out = np.empty((len(X_test), m))
    for start in range(0, len(X_test), rows):
        block = slice(start, start + rows)
        KA = _kernel(X_test[block], X_train, kernel, p, p2) @ alpha
        out[block] = KA.sum(axis=1, keepdims=True) + (m / lam) * KA + b
    return out


# --------------------------------------------------------------------------- fast exact solver


def _cholesky_pair(K: np.ndarray, gamma: float, systems) -> list[np.ndarray]:
    """Solve (a K + I/gamma) x = R for at most two (a, R), in the buffer K (destroyed).

    a K + I/gamma = a (K + I/(a gamma)): the first system is factorised in the lower
    triangle and the second in the upper one, which the first left untouched, so
    both share one N x N buffer. LinAlgError when a matrix is not positive definite.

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


def _centred_svd(X: np.ndarray):
    """(column means, U, singular values, V') of X with its column means removed."""
    mean = X.mean(axis=0)
    U, sigma, Vt = np.linalg.svd(X - mean, full_matrices=False)
    return mean, U, sigma, Vt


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
    mean, U, sigma, Vt = _centred_svd(X)
    ybar = Y.mean(axis=1, keepdims=True)
    targets = np.hstack([ybar, Y - ybar])
    targets_mean = targets.mean(axis=0)
    projected = U.T @ (targets - targets_mean)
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


# --------------------------------------------------------------------------- metrics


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


# --------------------------------------------------------------------------- estimator


class MLSSVR(MultiOutputMixin, RegressorMixin, BaseEstimator):
    """Multi-output least-squares support vector regression (Xu et al., 2013).

    Minimises ``1/2 |w0|^2 + lam/(2m) sum_t |v_t|^2 + gamma/2 sum_t |xi_t|^2``
    subject to ``y_t = phi(x)'(w0 + v_t) + b_t + xi_t`` for every output t: one
    shared weight vector plus one per output. Solved exactly by
    :func:`solve_fast`, equal to the toolbox's mN x mN system.

    Parameters
    ----------
    gamma : float, default=1.0
        Weight of the squared errors (> 0); larger fits the data more closely.
    lam : float, default=1.0
        The paper's lambda (> 0): weight of the output-specific parts v_t; larger
        ties the outputs together more.
    kernel : {"linear", "poly", "rbf", "erbf", "sigmoid"}, default="rbf"
        Kernel, with the toolbox's parameterisation (d = number of features):
        linear x'z; poly (x'z + p)^p2; rbf exp(-p |x - z|^2);
        erbf exp(-|x - z| / (2 p^2)) + p2; sigmoid tanh(p x'z / d + p2).
    p : float, default=1.0
        The kernel's first parameter (> 0); unused by the linear kernel.
    p2 : float, default=0.0
        The kernel's second parameter: the poly degree, the erbf and sigmoid
        offset; unused by linear and rbf.

    Attributes
    ----------
    alpha_ : ndarray of shape (n_samples, n_outputs)
        Dual weights (the Lagrange multipliers A of the paper).
    b_ : ndarray of shape (n_outputs,)
        Biases.
    coef_ : ndarray of shape (n_features, n_outputs)
        Linear kernel only: the primal weights Pi of the paper's eq. (12),
        ``Pi = (pi_0 + v_1, ..., pi_0 + v_m)``, so ``predict(X) = X @ coef_ + b_``.
    X_fit_ : ndarray of shape (n_samples, n_features)
        Training inputs, needed by the kernel at prediction.
    single_output_ : bool
        Whether y was 1-D, so that ``predict`` returns shape (n_samples,).
    n_features_in_ : int
        Number of features seen during fit.
    feature_names_in_ : ndarray of shape (n_features_in_,)
        Names of the features, when X has string column names.

    See Also
    --------
    sklearn.kernel_ridge.KernelRidge : Kernel ridge regression, one output at a time.
    grid_search : The toolbox's hyperparameter search by cross-validation.

    References
    ----------
    S. Xu, X. An, X. Qiao, L. Zhu, L. Li, "Multi-output least-squares support
    vector regression machines", Pattern Recognition Letters 34 (2013) 1078-1084.

    Examples
    --------
    >>> import numpy as np
    >>> from calib_lib.mlssvr import MLSSVR
    >>> rng = np.random.default_rng(0)
    >>> X = rng.normal(size=(50, 3))
    >>> Y = np.column_stack([X.sum(axis=1), X[:, 0] - X[:, 1]])
    >>> model = MLSSVR(gamma=100.0, lam=1.0, kernel="linear").fit(X, Y)
    >>> model.coef_.shape
    (3, 2)
    >>> round(model.score(X, Y), 3)
    1.0
    """

    def __init__(self, gamma=1.0, lam=1.0, kernel="rbf", p=1.0, p2=0.0):
        self.gamma = gamma
        self.lam = lam
        self.kernel = kernel
        self.p = p
        self.p2 = p2

    def _check_params(self) -> None:
        """ValueError naming a hyperparameter out of its range."""
        _check_positive("gamma", self.gamma)
        _check_positive("lam", self.lam)
        _check_kernel(self.kernel, self.p, self.p2)

    def fit(self, X, y):
        """Fit to X (n_samples, n_features) and y (n_samples,) or (n_samples, n_outputs)."""
        self._check_params()
        X, y = validate_data(self, X, y, dtype=np.float64, multi_output=True, y_numeric=True)
        self.single_output_ = y.ndim == 1
        if self.kernel == "linear":
            Y = y.reshape(len(y), -1)
            self.coef_, self.b_ = _linear_primal(X, Y, self.gamma, self.lam)
            self.alpha_ = self.gamma * (Y - X @ self.coef_ - self.b_)
        else:
            self.alpha_, self.b_ = solve_fast(
                X, y, self.gamma, self.lam, self.kernel, self.p, self.p2
            )
        self.X_fit_ = X
        return self

    def predict(self, X):
        """Predictions (n_samples, n_outputs), or (n_samples,) if fitted on 1-D y."""
        check_is_fitted(self)
        X = validate_data(self, X, dtype=np.float64, reset=False)
        if self.kernel == "linear":
            Y = X @ self.coef_ + self.b_
        else:
            Y = predict_dual(
                X, self.X_fit_, self.alpha_, self.b_, self.lam, self.kernel, self.p, self.p2
            )
        return Y.ravel() if self.single_output_ else Y

    @classmethod
    def from_dual(cls, X_fit, alpha, b, **params) -> MLSSVR:
        """A fitted model rebuilt from its saved state, e.g. read back from a file.

        Parameters
        ----------
        X_fit : array of shape (n_samples, n_features)
            The ``X_fit_`` of the fitted model.
        alpha : array of shape (n_samples, n_outputs), or (n_samples,) for a 1-D y
            Its ``alpha_`` (a 1-D alpha gives a model whose ``predict`` is 1-D).
        b : array of shape (n_outputs,)
            Its ``b_``.
        **params
            The hyperparameters it was fitted with (see the class).

        Returns
        -------
        The fitted model: ``predict`` gives the original's predictions (for the
        linear kernel ``coef_`` is rebuilt from the dual weights, equal to rounding).
        """
        model = cls(**params)
        model._check_params()
        X_fit = _check_matrix(X_fit, "X_fit")
        alpha = np.asarray(alpha, dtype=np.float64)
        single_output = alpha.ndim == 1
        alpha = alpha.reshape(len(alpha), -1)
        if len(alpha) != len(X_fit) or not np.all(np.isfinite(alpha)):
            raise ValueError(f"alpha must be finite with {len(X_fit)} rows, got {alpha.shape}")
        b = np.asarray(b, dtype=np.float64).ravel()
        if b.shape != (alpha.shape[1],) or not np.all(np.isfinite(b)):
            raise ValueError(f"b must be {alpha.shape[1]} finite numbers, got {b.shape}")
        model.X_fit_, model.alpha_, model.b_ = X_fit, alpha, b
        model.single_output_ = single_output
        model.n_features_in_ = X_fit.shape[1]
        if model.kernel == "linear":  # the paper's eq. (12): Pi = Phi (sum_t alpha_t 1' + c A)
            m = alpha.shape[1]
            model.coef_ = X_fit.T @ (alpha.sum(axis=1, keepdims=True) + (m / model.lam) * alpha)
        return model


# --------------------------------------------------------------------------- cross-validation


def _contiguous_bounds(n: int, cv: int) -> np.ndarray:
    """Fold boundaries round(v n / cv), v = 0..cv, MATLAB round (halves away from zero)."""
    return (2 * np.arange(cv + 1) * n + cv) // (2 * cv)


def _grouped_folds(groups: np.ndarray, cv: int) -> list[np.ndarray]:
    """Each group whole in one fold; largest groups first, each to the smallest fold."""
    labels, inverse, counts = np.unique(groups, return_inverse=True, return_counts=True)
    if len(labels) < cv:
        raise ValueError(f"groups has {len(labels)} distinct groups, fewer than cv={cv} folds")
    sizes = np.zeros(cv, dtype=int)
    fold_of_group = np.empty(len(labels), dtype=int)
    for g in np.argsort(-counts, kind="stable"):
        fold_of_group[g] = np.argmin(sizes)
        sizes[fold_of_group[g]] += counts[g]
    fold_of_sample = fold_of_group[inverse]
    return [np.flatnonzero(fold_of_sample == v) for v in range(cv)]


def make_folds(
    n: int, cv: int = 10, folds: str = "contiguous", groups=None, seed: int = 0
) -> list[np.ndarray]:
    """Test-row indices of each of ``cv`` folds over ``n`` samples.

    folds="contiguous": the toolbox's rule without its random permutation: fold v
    (1-based) tests rows round((v-1) n/cv) + 1 .. round(v n/cv). "shuffled": the
    same on a permutation from ``numpy.random.default_rng(seed)``. "grouped":
    every group of ``groups`` (n,) (e.g. waypoint ids) in one fold, the largest
    groups first, each to the fold with the fewest samples (deterministic).
    """
    if isinstance(cv, bool) or not isinstance(cv, Integral) or cv < 2:
        raise ValueError(f"cv must be an integer >= 2, got {cv!r}")
    if n < cv:
        raise ValueError(f"cv={cv} folds need at least {cv} samples, got {n}")
    if folds not in _FOLD_KINDS:
        raise ValueError(f"folds must be one of {_FOLD_KINDS}, got {folds!r}")
    if folds == "grouped":
        if groups is None or np.ndim(groups) != 1 or len(groups) != n:
            raise ValueError(f"groups must be a 1-D array of {n} labels for grouped folds")
        return _grouped_folds(np.asarray(groups), cv)
    order = np.random.default_rng(seed).permutation(n) if folds == "shuffled" else np.arange(n)
    bounds = _contiguous_bounds(n, cv)
    return [order[bounds[v] : bounds[v + 1]] for v in range(cv)]


@dataclass(frozen=True)
class GridSearchResult:
    """Cross-validated MSE over a (gamma, lambda, p) grid.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per grid point in the toolbox's loop order (gamma, then lambda,
        then p): columns log2_gamma, log2_lam, log2_p (NaN for the linear
        kernel) and mse, the squared test errors of all folds and outputs
        divided by n_samples * n_outputs.
    best : dict
        The first row with the smallest mse: gamma, lam, p (None for linear), mse.
    kernel : str
    p2 : float
    """

    table: pd.DataFrame
    best: dict
    kernel: str
    p2: float

    def best_estimator(self) -> MLSSVR:
        """An unfitted :class:`MLSSVR` with the best hyperparameters."""
        params = {"gamma": self.best["gamma"], "lam": self.best["lam"], "p2": self.p2}
        if self.best["p"] is not None:
            params["p"] = self.best["p"]
        return MLSSVR(kernel=self.kernel, **params)


@np.errstate(divide="ignore", invalid="ignore", over="ignore")  # singular points: inf
def _fold_sse(U, s, Z, Y_tr, Y_te, gammas, lams) -> np.ndarray:
    """Test SSE of one fold at every (p, gamma, lambda), shape (P, G, L).

    K_tr = U diag(s) U' with U (P, n_tr, r) and s (P, r) for each of P kernel
    widths, and Z = K_te U (P, n_te, r). In the eigenbasis every LS-SVM system is
    diagonal, w = 1/(a s + 1/gamma), so a grid point costs O(r (n_te + m)).
    Points whose system is singular to working precision get SSE inf.
    """
    (n_tr, m), (P, n_te, r), G, L = Y_tr.shape, Z.shape, len(gammas), len(lams)
    ybar = Y_tr.mean(axis=1, keepdims=True)
    t1 = U.sum(axis=-2)  # U'1 (P, r)
    T = np.swapaxes(U, -1, -2) @ np.hstack([ybar, Y_tr - ybar])  # U'[ybar, D] (P, r, 1 + m)
    pred = np.zeros((P, n_te, G, L, m))
    singular = np.zeros((P, G, L), dtype=bool)
    parts = [(m + m / lams, T[..., :1])]  # the mean, added to every output
    if m > 1:
        parts.append((m / lams, T[..., 1:]))  # the deviations, one per output
    for a, Tr in parts:  # a (L,), Tr (P, r, k)
        den = a[:, None] * s[:, None, None, :] + 1.0 / gammas[:, None, None]  # (P, G, L, r)
        size = np.abs(den)
        singular |= size.min(axis=-1) <= n_tr * np.finfo(float).eps * size.max(axis=-1)
        w = (1.0 / den).reshape(P, G * L, r)
        b = ((w * t1[:, None]) @ Tr) / (w @ (t1 * t1)[..., None])  # (P, G L, k)
        # K_te alpha = Z (w (Tr - t1 b')) = Z (w Tr) - (Z (w t1)) b', without (n_te, G L, r)
        wT = np.ascontiguousarray(np.swapaxes(w, 1, 2))  # (P, r, G L)
        k = Tr.shape[-1]
        weighted = (Tr[..., None] * wT[:, :, None, :]).reshape(P, r, k * G * L)
        fitted = np.swapaxes((Z @ weighted).reshape(P, n_te, k, G * L), 2, 3)
        fitted = fitted - (Z @ (wT * t1[..., None]))[..., None] * b[:, None]
        pred += a[:, None] * fitted.reshape(P, n_te, G, L, k) + b.reshape(P, 1, G, L, k)
    sse = ((pred - Y_te[:, None, None, :]) ** 2).sum(axis=(1, 4))
    sse[singular | ~np.isfinite(sse)] = np.inf
    return sse


def _linear_fold_sse(X_tr, Y_tr, X_te, Y_te, gammas, lams) -> np.ndarray:
    """Test SSE (1, G, L) of the linear kernel at every (gamma, lambda), in the primal.

    One SVD of the centred training features serves every grid point: each is
    two ridge regressions (see :func:`_linear_primal`), diagonal in that basis.
    """
    m = Y_tr.shape[1]
    mean, U, sigma, Vt = _centred_svd(X_tr)
    ybar = Y_tr.mean(axis=1, keepdims=True)
    targets = np.hstack([ybar, Y_tr - ybar])
    targets_mean = targets.mean(axis=0)
    projected = U.T @ (targets - targets_mean)  # (r, 1 + m)
    Z = (X_te - mean) @ Vt.T  # (n_te, r)
    ridge_mean, ridge_dev = _ridge_parameters(gammas[:, None], lams[None, :], m)  # (G, L)
    pred = np.broadcast_to(targets_mean[0] + targets_mean[1:], (len(X_te), 1, 1, m)).copy()
    for ridge, columns in ((ridge_mean, slice(0, 1)), (ridge_dev, slice(1, None))):
        filters = sigma / (sigma**2 + ridge[..., None])  # (G, L, r)
        pred = pred + np.einsum("nr,glr,rk->nglk", Z, filters, projected[:, columns])
    return ((pred - Y_te[:, None, None, :]) ** 2).sum(axis=(0, 3))[None]


def _spectra(X, folds, kernel, ps, p2):
    """Per fold (train, test, U, s, Z): K_train = U diag(s) U', Z = K_test U, stacked over ps."""
    K = np.stack([_kernel(X, X, kernel, p, p2) for p in ps])
    for test in folds:
        train = np.setdiff1d(np.arange(len(X)), test)
        s, U = scipy.linalg.eigh(K[:, train[:, None], train], overwrite_a=True)
        Z = K[:, test[:, None], train] @ U
        yield train, test, U, s, Z


def grid_search(
    X,
    Y,
    kernel: str = "rbf",
    gammas=None,
    lams=None,
    ps=None,
    p2: float = 0.0,
    cv: int = 10,
    folds: str = "contiguous",
    groups=None,
    seed: int = 0,
    progress: bool | None = None,
) -> GridSearchResult:
    """Pooled k-fold CV MSE at every (gamma, lambda, p), exact, as in the toolbox's GridMLSSVR.

    Parameters
    ----------
    X : array (N, d); Y : array (N, m) or (N,)
    kernel, p2 : see :data:`KERNELS`; p2 is held fixed.
    gammas, lams, ps : grids (> 0); None gives the toolbox's :data:`DEFAULT_GAMMAS`,
        :data:`DEFAULT_LAMS`, :data:`DEFAULT_PS`. ps is ignored for the linear kernel.
    cv, folds, groups, seed : the folds, see :func:`make_folds`.
    progress : show a progress bar (tqdm); None shows it from 2000 samples.

    One eigendecomposition of the training kernel per fold and p serves every
    (gamma, lambda). Grid points whose system is singular (indefinite kernels)
    get mse = inf, with a RuntimeWarning.
    """
    X, Y = _check_xy(X, Y)
    kernel, _, p2 = _check_kernel(kernel, 1.0, p2)  # p comes from the grid ps
    gammas = _check_grid("gammas", gammas, DEFAULT_GAMMAS)
    lams = _check_grid("lams", lams, DEFAULT_LAMS)
    ps = _check_grid("ps", ps, DEFAULT_PS) if kernel in _KERNELS_WITH_P else np.array([np.nan])
    test_folds = make_folds(len(X), cv, folds, groups, seed)
    sse = np.zeros((len(ps), len(gammas), len(lams)))
    show = len(X) >= _AUTO_PROGRESS_SAMPLES if progress is None else progress
    stack = max(1, _BLOCK_ELEMENTS // len(X) ** 2)  # kernel widths handled at once
    with tqdm(total=len(ps) * cv, desc="MLS-SVR grid", disable=not show) as bar:
        if kernel == "linear":
            for test in test_folds:
                train = np.setdiff1d(np.arange(len(X)), test)
                sse += _linear_fold_sse(X[train], Y[train], X[test], Y[test], gammas, lams)
                bar.update(1)
        for k in range(0, len(ps) if kernel != "linear" else 0, stack):
            widths = slice(k, k + stack)
            for train, test, U, s, Z in _spectra(X, test_folds, kernel, ps[widths], p2):
                sse[widths] += _fold_sse(U, s, Z, Y[train], Y[test], gammas, lams)
                bar.update(len(s))
    sse = np.moveaxis(sse, 0, -1)  # (G, L, P): the toolbox's loop order
    mse = (sse / Y.size).ravel()
    if np.isinf(mse).any():
        warnings.warn(
            f"{np.isinf(mse).sum()} grid points have singular systems; their mse is inf",
            RuntimeWarning,
            stacklevel=2,
        )
    G, L, P = np.meshgrid(np.log2(gammas), np.log2(lams), np.log2(ps), indexing="ij")
    table = pd.DataFrame(
        {"log2_gamma": G.ravel(), "log2_lam": L.ravel(), "log2_p": P.ravel(), "mse": mse}
    )
    i, j, k = np.unravel_index(np.argmin(mse), sse.shape)
    best = {
        "gamma": float(gammas[i]),
        "lam": float(lams[j]),
        "p": None if np.isnan(ps[k]) else float(ps[k]),
        "mse": float(mse.min()),
    }
    return GridSearchResult(table=table, best=best, kernel=kernel, p2=p2)
