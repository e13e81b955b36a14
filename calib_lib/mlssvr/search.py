"""Cross-validation of the MLS-SVR: the folds and the toolbox's grid search (GridMLSSVR)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from numbers import Integral

import numpy as np
import pandas as pd
import scipy.linalg
from tqdm import tqdm

from calib_lib.mlssvr.estimator import MLSSVR
from calib_lib.mlssvr.kernels import (
    BLOCK_ELEMENTS,
    KERNELS_WITH_P,
    _check_grid,
    _check_kernel,
    _check_xy,
    _kernel,
)
from calib_lib.mlssvr.solver import (
    _centred_problem,
    _ridge_parameters,
    predict_dual,
    solve_reference,
)

#: The toolbox's default grid (GridMLSSVR): 2^(-5:2:15), 2^(-10:2:10), 2^(-15:2:3).
DEFAULT_GAMMAS = 2.0 ** np.arange(-5, 16, 2)
DEFAULT_LAMS = 2.0 ** np.arange(-10, 11, 2)
DEFAULT_PS = 2.0 ** np.arange(-15, 4, 2)

_FOLD_KINDS = ("contiguous", "shuffled", "grouped")
_AUTO_PROGRESS_SAMPLES = 2000  # progress bar by default from this many samples


def _contiguous_bounds(n: int, cv: int) -> np.ndarray:
    """Fold boundaries round(v n / cv), v = 0..cv, MATLAB round (halves away from zero)."""
    return (2 * np.arange(cv + 1) * n + cv) // (2 * cv)


def _grouped_folds(groups: np.ndarray, cv: int) -> list[np.ndarray]:
    """Each group whole in one fold; largest groups first, each to the smallest fold.

    scikit-learn's ``GroupKFold(cv)`` follows the same rule but takes groups of
    equal size last label first (this takes them first label first): on the
    default dataset none of the hybrid search's 3 folds would stay the same.
    """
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
    n: int, cv: int = 10, folds: str = "contiguous", groups=None, seed: int | None = None
) -> list[np.ndarray]:
    """Test-row indices of each of ``cv`` folds over ``n`` samples.

    folds="contiguous": the toolbox's rule without its random permutation: fold v
    (1-based) tests rows round((v-1) n/cv) + 1 .. round(v n/cv). "shuffled": the
    same on a permutation from ``numpy.random.default_rng(seed)`` (seed 0 when
    None). "grouped": every group of ``groups`` (n,) (e.g. waypoint ids) in one
    fold, the largest groups first, each to the fold with the fewest samples.
    Contiguous and grouped folds are deterministic: a seed for them is a
    ValueError, so that no caller believes a seed changes them.
    """
    if isinstance(cv, bool) or not isinstance(cv, Integral) or cv < 2:
        raise ValueError(f"cv must be an integer >= 2, got {cv!r}")
    if n < cv:
        raise ValueError(f"cv={cv} folds need at least {cv} samples, got {n}")
    if folds not in _FOLD_KINDS:
        raise ValueError(f"folds must be one of {_FOLD_KINDS}, got {folds!r}")
    if seed is not None and folds != "shuffled":
        raise ValueError(f"seed={seed!r}: {folds} folds are deterministic, only shuffled take one")
    if folds == "grouped":
        if groups is None or np.ndim(groups) != 1 or len(groups) != n:
            raise ValueError(f"groups must be a 1-D array of {n} labels for grouped folds")
        return _grouped_folds(np.asarray(groups), cv)
    order = np.arange(n)
    if folds == "shuffled":
        order = np.random.default_rng(0 if seed is None else seed).permutation(n)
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
    mean, _, sigma, Vt, targets_mean, projected = _centred_problem(X_tr, Y_tr)  # (r, 1 + m)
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
    seed: int | None = None,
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
    ps = _check_grid("ps", ps, DEFAULT_PS) if kernel in KERNELS_WITH_P else np.array([np.nan])
    test_folds = make_folds(len(X), cv, folds, groups, seed)
    sse = np.zeros((len(ps), len(gammas), len(lams)))
    show = len(X) >= _AUTO_PROGRESS_SAMPLES if progress is None else progress
    stack = max(1, BLOCK_ELEMENTS // len(X) ** 2)  # kernel widths handled at once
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


def grid_search_reference(
    X, Y, folds, kernel: str = "rbf", gammas=None, lams=None, ps=None, p2: float = 0.0
) -> np.ndarray:
    """The toolbox's GridMLSSVR loop with its literal solver: mse per grid point, for verification.

    The mse of :func:`grid_search`'s table, in its order (gamma, then lambda, then
    p), from one :func:`solve_reference` per point and fold of ``folds`` (test-row
    indices, e.g. :func:`make_folds`); one mN x mN LU each, so small problems only.
    """
    X, Y = _check_xy(X, Y)
    kernel, _, p2 = _check_kernel(kernel, 1.0, p2)
    gammas = _check_grid("gammas", gammas, DEFAULT_GAMMAS)
    lams = _check_grid("lams", lams, DEFAULT_LAMS)
    ps = _check_grid("ps", ps, DEFAULT_PS) if kernel in KERNELS_WITH_P else np.array([1.0])
    mse = []
    for gamma in gammas:
        for lam in lams:
            for p in ps:
                sse = 0.0
                for test in folds:
                    train = np.setdiff1d(np.arange(len(X)), test)
                    fit = solve_reference(X[train], Y[train], gamma, lam, kernel, p, p2)
                    predicted = predict_dual(X[test], X[train], *fit, lam, kernel, p, p2)
                    sse += ((predicted - Y[test]) ** 2).sum()
                mse.append(sse / Y.size)
    return np.array(mse)
