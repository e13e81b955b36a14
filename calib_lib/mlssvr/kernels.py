"""Kernels of the MLS-SVR, with the toolbox's parameterisation, and the input checks.

Every public function of the package validates its inputs here: matrices are
finite float64, hyperparameters finite and > 0, each failure a ValueError that
names the argument.
"""

from __future__ import annotations

from numbers import Real

import numpy as np
from scipy.spatial.distance import cdist

#: Kernels, with the toolbox's parameterisation (d = number of features)::
#:
#:     linear   x'z
#:     poly     (x'z + p)^p2
#:     rbf      exp(-p ||x - z||^2)
#:     erbf     exp(-||x - z|| / (2 p^2)) + p2
#:     sigmoid  tanh(p x'z / d + p2)
KERNELS = ("linear", "poly", "rbf", "erbf", "sigmoid")
KERNELS_WITH_P = ("poly", "rbf", "erbf", "sigmoid")

BLOCK_ELEMENTS = 2**24  # kernel entries held at once (128 MB): predictions, grid widths


def _check_matrix(A, name: str) -> np.ndarray:
    """2-D finite float64 array with at least one row and column; ValueError naming it."""
    from sklearn.utils import check_array  # its messages; a loaded model predicts without it

    return check_array(A, dtype=np.float64, input_name=name)


def _check_xy(X, Y) -> tuple[np.ndarray, np.ndarray]:
    """X (N, d) and Y as (N, m): finite, matching rows."""
    from sklearn.utils import check_array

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
