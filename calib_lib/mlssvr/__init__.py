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

Modules: ``kernels`` (the kernels and input checks), ``solver`` (the linear
systems), ``estimator`` (the scikit-learn estimator), ``dual`` (a saved model's
prediction, numpy only), ``search`` (folds and grid search), ``nystrom`` (the rbf
MLS-SVR through landmarks, for many samples).
"""

from calib_lib.lazy import entries

#: public name -> its module; each is imported on first use, so a model read from a
#: file predicts (``dual.DualMLSSVR``) without importing scikit-learn
_MODULES = {
    "MLSSVR": "estimator",
    "DualMLSSVR": "dual",
    "KERNELS": "kernels",
    "kernel_matrix": "kernels",
    "DEFAULT_GAMMAS": "search",
    "DEFAULT_LAMS": "search",
    "DEFAULT_PS": "search",
    "GridSearchResult": "search",
    "grid_search": "search",
    "grid_search_reference": "search",
    "make_folds": "search",
    "predict_dual": "solver",
    "solve_fast": "solver",
    "solve_reference": "solver",
    "toolbox_metrics": "solver",
}

__all__ = [
    "DEFAULT_GAMMAS",
    "DEFAULT_LAMS",
    "DEFAULT_PS",
    "DualMLSSVR",
    "KERNELS",
    "MLSSVR",
    "GridSearchResult",
    "grid_search",
    "grid_search_reference",
    "kernel_matrix",
    "make_folds",
    "predict_dual",
    "solve_fast",
    "solve_reference",
    "toolbox_metrics",
]


__getattr__, __dir__ = entries(__name__, {n: f"{__name__}.{m}" for n, m in _MODULES.items()})
