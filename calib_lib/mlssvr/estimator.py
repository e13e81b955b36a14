"""``MLSSVR``: the MLS-SVR as a scikit-learn estimator (fit, predict, score)."""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator, MultiOutputMixin, RegressorMixin
from sklearn.utils.validation import check_is_fitted, validate_data

from calib_lib.mlssvr.dual import linear_weights
from calib_lib.mlssvr.kernels import _check_kernel, _check_matrix, _check_positive
from calib_lib.mlssvr.solver import _linear_primal, predict_dual, solve_fast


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
        if model.kernel == "linear":
            model.coef_ = linear_weights(X_fit, alpha, model.lam)
        return model
