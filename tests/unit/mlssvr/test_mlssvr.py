"""MLS-SVR against the original toolbox (Octave outputs), the literal solver and sklearn."""

import json

import numpy as np
import pandas as pd
import pytest
from numpy.linalg import LinAlgError
from sklearn.utils.estimator_checks import check_estimator

from calib_lib.config import MLSSVR_POLYMER_DIR
from calib_lib.mlssvr import (
    KERNELS,
    MLSSVR,
    DualMLSSVR,
    grid_search,
    grid_search_reference,
    kernel_matrix,
    make_folds,
    predict_dual,
    solve_fast,
    solve_reference,
    toolbox_metrics,
)

SOLVERS = [solve_reference, solve_fast]
KERNEL_PARAMS = {  # (p, p2) per kernel, chosen so that every kernel matrix is well defined
    "linear": (1.0, 0.0),
    "poly": (1.5, 3.0),
    "rbf": (0.3, 0.0),
    "erbf": (1.2, 0.5),
    "sigmoid": (0.8, -0.2),
}


def assert_rel(actual, expected, rtol):
    """max |actual - expected| <= rtol * max |expected| (relative to the array's scale)."""
    actual, expected = np.asarray(actual), np.asarray(expected)
    assert actual.shape == expected.shape
    err = np.abs(actual - expected).max() / np.abs(expected).max()
    assert err <= rtol, f"relative error {err:.2e} > {rtol:.0e}"


@pytest.fixture(scope="module")
def polymer():
    """The toolbox's polymer data and its Octave outputs, by file stem."""
    files = sorted(MLSSVR_POLYMER_DIR.glob("*.csv"))
    assert len(files) == 10, f"the reference outputs in {MLSSVR_POLYMER_DIR} are incomplete"
    return {f.stem: np.loadtxt(f, delimiter=",", ndmin=2) for f in files}


def random_problem(kernel, n=30, d=4, m=3, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, d))
    Y = np.column_stack([np.sin(X @ rng.normal(size=d)) for _ in range(m)])
    return X, Y + 0.1 * rng.normal(size=Y.shape)


# --------------------------------------------------------------------------- toolbox values


@pytest.mark.parametrize("solver", SOLVERS)
def test_fit_matches_toolbox(polymer, solver):
    alpha, b = solver(polymer["trnX"], polymer["trnY"], gamma=0.5, lam=4, kernel="rbf", p=2)
    assert_rel(alpha, polymer["fit_alpha"], 1e-9)
    assert_rel(b, polymer["fit_b"].ravel(), 1e-9)
    pred = predict_dual(polymer["tstX"], polymer["trnX"], alpha, b, lam=4, kernel="rbf", p=2)
    assert_rel(pred, polymer["fit_predictY"], 1e-9)
    tse, r2 = toolbox_metrics(polymer["tstY"], pred)
    assert_rel(tse, polymer["fit_TSE"].ravel(), 1e-9)
    assert_rel(r2, polymer["fit_R2"].ravel(), 1e-9)


def test_estimator_matches_toolbox(polymer):
    model = MLSSVR(gamma=0.5, lam=4, kernel="rbf", p=2).fit(polymer["trnX"], polymer["trnY"])
    assert_rel(model.alpha_, polymer["fit_alpha"], 1e-9)
    assert_rel(model.b_, polymer["fit_b"].ravel(), 1e-9)
    assert_rel(model.predict(polymer["tstX"]), polymer["fit_predictY"], 1e-9)


def test_grid_matches_toolbox(polymer):
    result = grid_search(polymer["trnX"], polymer["trnY"], cv=10, folds="contiguous")
    expected = polymer["grid_cv_mse"]
    table = result.table
    assert list(table.columns) == ["log2_gamma", "log2_lam", "log2_p", "mse"]
    np.testing.assert_array_equal(table[["log2_gamma", "log2_lam", "log2_p"]], expected[:, :3])
    np.testing.assert_allclose(table["mse"], expected[:, 3], rtol=1e-6, atol=0)
    assert (result.best["gamma"], result.best["lam"], result.best["p"]) == (2.0, 2.0**-10, 2.0**-5)
    assert result.best["mse"] == pytest.approx(0.0050912910857184319, rel=1e-9)
    assert result.best_estimator().get_params()["p"] == 2.0**-5


# --------------------------------------------------------------------------- fast == reference


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize(("n", "d", "m"), [(30, 4, 3), (20, 40, 2), (25, 3, 1), (40, 6, 5)])
def test_solvers_agree(kernel, n, d, m):
    X, Y = random_problem(kernel, n, d, m, seed=n + d + m)
    p, p2 = KERNEL_PARAMS[kernel]
    for gamma, lam in [(0.7, 3.0), (50.0, 0.1)]:
        ref = solve_reference(X, Y, gamma, lam, kernel, p, p2)
        fast = solve_fast(X, Y, gamma, lam, kernel, p, p2)
        assert_rel(fast[0], ref[0], 1e-9)
        assert_rel(fast[1], ref[1], 1e-9)
        X_test = X[:7] + 0.1
        assert_rel(
            predict_dual(X_test, X, *fast, lam, kernel, p, p2),
            predict_dual(X_test, X, *ref, lam, kernel, p, p2),
            1e-9,
        )


def test_linear_coef_is_papers_pi():
    X, Y = random_problem("linear", n=60, d=5, m=3)
    model = MLSSVR(gamma=10.0, lam=2.0, kernel="linear").fit(X, Y)
    Phi, A, m = X.T, model.alpha_, 3  # the paper's steps 4-6 with Phi (d, N)
    V = (m / 2.0) * Phi @ A
    pi0 = (Phi @ A).sum(axis=1, keepdims=True)
    assert_rel(model.coef_, pi0 + V, 1e-10)  # coef_ from the primal, alpha_ from its residuals
    assert_rel(model.predict(X), predict_dual(X, X, A, model.b_, 2.0, "linear"), 1e-10)


@pytest.mark.parametrize("kernel", KERNELS)
def test_kernel_formulas(kernel):
    """The toolbox's parameterisation, pair by pair."""
    rng = np.random.default_rng(3)
    X, Z = rng.normal(size=(5, 3)), rng.normal(size=(4, 3))
    p, p2 = KERNEL_PARAMS[kernel]
    formula = {
        "linear": lambda x, z: x @ z,
        "poly": lambda x, z: (x @ z + p) ** p2,
        "rbf": lambda x, z: np.exp(-p * np.sum((x - z) ** 2)),
        "erbf": lambda x, z: np.exp(-np.linalg.norm(x - z) / (2 * p**2)) + p2,
        "sigmoid": lambda x, z: np.tanh(p * (x @ z) / 3 + p2),
    }[kernel]
    expected = [[formula(x, z) for z in Z] for x in X]
    np.testing.assert_allclose(kernel_matrix(X, Z, kernel, p, p2), expected, rtol=1e-13)


# --------------------------------------------------------------------------- estimator


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.SkipTestWarning")
@pytest.mark.parametrize("kernel", ["rbf", "linear"])
def test_check_estimator(kernel):
    check_estimator(MLSSVR(kernel=kernel))


def test_estimator_shapes_and_params():
    X, Y = random_problem("rbf", n=30, d=4, m=3)
    model = MLSSVR(gamma=2.0, lam=0.5, kernel="erbf", p=1.5, p2=0.1)
    assert model.get_params() == {"gamma": 2.0, "lam": 0.5, "kernel": "erbf", "p": 1.5, "p2": 0.1}
    model.fit(X, Y)
    assert model.alpha_.shape == (30, 3) and model.b_.shape == (3,)
    assert not hasattr(model, "coef_")
    assert model.predict(X[:4]).shape == (4, 3)
    single = model.set_params(kernel="linear").fit(X, Y[:, 0])
    assert single.coef_.shape == (4, 1) and single.predict(X).shape == (30,)


# --------------------------------------------------------------------------- grid search


@pytest.mark.parametrize("kernel", ["rbf", "linear", "erbf"])
@pytest.mark.parametrize("folds", ["contiguous", "shuffled", "grouped"])
def test_grid_equals_reference_loop(kernel, folds):
    X, Y = random_problem(kernel, n=27, d=3, m=3, seed=7)
    groups = np.arange(27) // 3  # nine waypoints of three samples
    grid = {"gammas": [0.5, 8.0], "lams": [0.25, 4.0], "ps": [0.1, 1.0]}
    seed = 5 if folds == "shuffled" else None  # the other folds take no seed
    result = grid_search(X, Y, kernel, **grid, p2=0.3, cv=4, folds=folds, groups=groups, seed=seed)
    ps = grid["ps"] if kernel != "linear" else [1.0]
    test_folds = make_folds(27, 4, folds, groups, seed=seed)
    expected = grid_search_reference(
        X, Y, test_folds, kernel, grid["gammas"], grid["lams"], ps, 0.3
    )
    np.testing.assert_allclose(result.table["mse"], expected, rtol=1e-9)
    assert result.best["mse"] == pytest.approx(expected.min(), rel=1e-9)
    assert (result.best["p"] is None) == (kernel == "linear")
    assert result.table["log2_p"].isna().all() == (kernel == "linear")


def test_grid_progress_bar(capsys):
    X, Y = random_problem("rbf", n=12)
    grid_search(X, Y, gammas=[1.0], lams=[1.0], ps=[1.0], cv=3, progress=True)
    assert "MLS-SVR grid" in capsys.readouterr().err


def test_contiguous_folds_round_halves_away_from_zero():
    folds = make_folds(45, 10)  # fold bounds round(4.5 v): 0, 5, 9, 14, 18, 23, ...
    assert [len(f) for f in folds] == [5, 4, 5, 4, 5, 4, 5, 4, 5, 4]
    np.testing.assert_array_equal(np.concatenate(folds), np.arange(45))


def test_shuffled_and_grouped_folds():
    shuffled = make_folds(20, 4, "shuffled", seed=1)
    assert sorted(np.concatenate(shuffled)) == list(range(20))
    np.testing.assert_array_equal(shuffled[0], make_folds(20, 4, "shuffled", seed=1)[0])
    assert not np.array_equal(np.concatenate(shuffled), np.arange(20))
    groups = np.repeat(["a", "b", "c", "d", "e"], [6, 2, 5, 3, 4])
    grouped = make_folds(20, 3, "grouped", groups=groups)
    assert sorted(np.concatenate(grouped)) == list(range(20))
    assert all(not set(groups[f]) & set(groups[g]) for f in grouped for g in grouped if f is not g)


def test_result_table_is_pandas():
    X, Y = random_problem("rbf", n=15)
    result = grid_search(X, Y, gammas=[1.0, 4.0], lams=[1.0], ps=[0.5, 2.0], cv=3)
    assert isinstance(result.table, pd.DataFrame) and len(result.table) == 4
    assert list(result.table["log2_gamma"]) == [0.0, 0.0, 2.0, 2.0]  # loop order gamma, lam, p


# --------------------------------------------------------------------------- bad input


X_OK, Y_OK = random_problem("rbf", n=12)


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda: solve_fast(X_OK, Y_OK[:-1], 1, 1), "Y"),
        (lambda: solve_fast(np.where(X_OK > 1, np.nan, X_OK), Y_OK, 1, 1), "X"),
        (lambda: solve_reference(X_OK, np.where(Y_OK > 0.5, np.inf, Y_OK), 1, 1), "Y"),
        (lambda: solve_fast(X_OK, Y_OK, 0, 1), "gamma"),
        (lambda: solve_fast(X_OK, Y_OK, 1, -2), "lam"),
        (lambda: solve_fast(X_OK, Y_OK, 1, 1, "rbf", p=0), "p"),
        (lambda: solve_fast(X_OK, Y_OK, 1, 1, "cubic"), "kernel"),
        (lambda: solve_fast(X_OK, Y_OK, 1, 1, "poly", 1.0, p2=np.nan), "p2"),
        (lambda: kernel_matrix(X_OK, X_OK[:, :2]), "Z"),
        (lambda: predict_dual(X_OK[:, :2], X_OK, np.zeros((12, 3)), np.zeros(3), 1), "X_test"),
        (lambda: predict_dual(X_OK, X_OK, np.zeros((11, 3)), np.zeros(3), 1), "alpha"),
        (lambda: grid_search(X_OK, Y_OK, cv=13), "cv"),
        (lambda: grid_search(X_OK, Y_OK, gammas=[1.0, -1.0]), "gammas"),
        (lambda: grid_search(X_OK, Y_OK, folds="grouped"), "groups"),
        (lambda: grid_search(X_OK, Y_OK, folds="grouped", groups=np.arange(12) % 2), "groups"),
        (lambda: grid_search(X_OK, Y_OK, folds="random"), "folds"),
        (lambda: grid_search(X_OK, Y_OK, seed=0), "seed"),
        (lambda: make_folds(12, 3, "grouped", np.arange(12) % 4, seed=1), "seed"),
        (lambda: toolbox_metrics(Y_OK, Y_OK[:-1]), "Y_pred"),
        (lambda: MLSSVR(gamma=-1.0).fit(X_OK, Y_OK), "gamma"),
        (lambda: MLSSVR(kernel="linear", lam=0).fit(X_OK, Y_OK), "lam"),
        (lambda: MLSSVR(kernel="linear", p=np.inf).fit(X_OK, Y_OK), "p"),
        (lambda: MLSSVR(kernel="cubic").fit(X_OK, Y_OK), "kernel"),
        (lambda: MLSSVR.from_dual(X_OK, np.zeros((12, 3)), np.zeros(3), gamma=0), "gamma"),
        (lambda: MLSSVR(kernel="linear").fit(X_OK, Y_OK).predict(X_OK[:, :2]), "features"),
    ],
)
def test_bad_input_names_the_argument(call, name):
    with pytest.raises(ValueError, match=name):
        call()


@pytest.mark.parametrize("kernel", ["rbf", "erbf", "linear"])
def test_from_dual_rebuilds_the_fitted_model(kernel):
    """A model rebuilt from saved X_fit_, alpha_, b_ predicts what the original does."""
    X, Y = random_problem(kernel, n=40, d=4, m=3, seed=5)
    params = {"gamma": 8.0, "lam": 0.7, "kernel": kernel, "p": 0.4, "p2": 0.2}
    X_new = np.random.default_rng(6).normal(size=(25, 4))
    for y in (Y, Y[:, 0]):
        model = MLSSVR(**params).fit(X, y)
        saved = [model.X_fit_.tolist(), model.alpha_.tolist(), model.b_.tolist()]
        if y.ndim == 1:
            saved[1] = model.alpha_.ravel().tolist()
        again = MLSSVR.from_dual(*saved, **params)
        assert again.get_params() == model.get_params()
        assert again.predict(X_new).shape == model.predict(X_new).shape
        assert_rel(again.predict(X_new), model.predict(X_new), 1e-12)
        assert_rel(again.alpha_, model.alpha_, 0.0)
        if kernel == "linear":
            assert_rel(again.coef_, model.coef_, 1e-10)  # rebuilt by eq. (12)
    with pytest.raises(ValueError, match="features"):
        again.predict(X_new[:, :3])


@pytest.mark.parametrize("kernel", KERNELS)
def test_the_numpy_predictor_predicts_what_the_estimator_does_bit_for_bit(kernel):
    """DualMLSSVR (a model read from a file, no scikit-learn) against MLSSVR.from_dual."""
    X, Y = random_problem(kernel, n=40, d=4, m=3, seed=7)
    p, p2 = KERNEL_PARAMS[kernel]
    params = {"gamma": 8.0, "lam": 0.7, "kernel": kernel, "p": p, "p2": p2}
    model = MLSSVR(**params).fit(X, Y)
    saved = [model.X_fit_.tolist(), model.alpha_.tolist(), model.b_.tolist()]
    dual, again = DualMLSSVR(*saved, **params), MLSSVR.from_dual(*saved, **params)
    X_new = np.random.default_rng(8).normal(size=(25, 4))
    assert np.array_equal(dual.predict(X_new), again.predict(X_new))
    assert_rel(dual.predict(X_new), model.predict(X_new), 1e-10)  # linear: coef_ by eq. (12)
    assert (dual.gamma, dual.lam, dual.p) == (8.0, 0.7, p)
    with pytest.raises(ValueError, match="features"):
        dual.predict(X_new[:, :3])


@pytest.mark.parametrize(
    "args, params, name",
    [
        ((X_OK, np.zeros((11, 3)), np.zeros(3)), {}, "do not fit"),
        ((X_OK, np.zeros((12, 3)), np.zeros(2)), {}, "do not fit"),
        ((X_OK, np.full((12, 3), np.nan), np.zeros(3)), {}, "alpha"),
        ((X_OK[:, 0], np.zeros((12, 3)), np.zeros(3)), {}, "X_fit"),
        ((X_OK, np.zeros((12, 3)), np.zeros(3)), {"gamma": 0.0}, "gamma"),
    ],
)
def test_the_numpy_predictor_checks_the_state(args, params, name):
    with pytest.raises(ValueError, match=name):
        DualMLSSVR(*args, **({"gamma": 1.0, "lam": 1.0} | params))


@pytest.mark.parametrize(
    "args, name",
    [
        ((X_OK, np.zeros((11, 3)), np.zeros(3)), "alpha"),
        ((X_OK, np.zeros((12, 3)), np.zeros(2)), "b"),
        ((X_OK, np.full((12, 3), np.nan), np.zeros(3)), "alpha"),
        ((X_OK[:, 0], np.zeros((12, 3)), np.zeros(3)), "2D"),
    ],
)
def test_from_dual_checks_the_state(args, name):
    with pytest.raises(ValueError, match=name):
        MLSSVR.from_dual(*args, kernel="rbf")


def test_no_private_scikit_learn_helpers():
    """Only public sklearn API, which pyproject's lower bound (1.6: validate_data) provides."""
    import ast
    from pathlib import Path

    import calib_lib.mlssvr as package

    trees = [ast.parse(path.read_text()) for path in Path(package.__file__).parent.glob("*.py")]
    names = [
        (node.module, alias.name)
        for tree in trees
        for node in ast.walk(tree)
        if isinstance(node, ast.ImportFrom) and node.module.startswith("sklearn")
        for alias in node.names
    ]
    assert names and not [
        n for n in names if any(p.startswith("_") for p in ".".join(n).split("."))
    ]


def test_non_finite_kernel_is_reported():
    with pytest.raises(ValueError, match="p2"):  # (x'z + p)^2.5 of negative numbers
        solve_fast(X_OK, Y_OK, 1, 1, "poly", p=0.1, p2=2.5)


def test_singular_system_is_reported_not_nan():
    """A0 = a K + I/gamma with an indefinite kernel, made exactly singular by gamma."""
    B, Y = random_problem("sigmoid", n=15, m=1)
    K = kernel_matrix(B, kernel="sigmoid", p=3.0, p2=-1.0)
    lowest = np.linalg.eigvalsh(K)[0]
    assert lowest < 0
    lam = 1.0
    gamma = 1.0 / ((1 + 1 / lam) * -lowest)  # a = m + m/lam with m = 1
    with pytest.raises(LinAlgError, match="singular"):
        solve_fast(B, Y, gamma, lam, "sigmoid", 3.0, -1.0)
    with pytest.raises(LinAlgError, match="singular"):
        MLSSVR(gamma=gamma, lam=lam, kernel="sigmoid", p=3.0, p2=-1.0).fit(B, Y)
    # Two contiguous folds of [B; B] both train on B: the same singular system.
    X, Y2 = np.vstack([B, B]), np.vstack([Y, Y])
    with pytest.warns(RuntimeWarning, match="singular"):
        result = grid_search(X, Y2, "sigmoid", [gamma, 1.0], [lam], [3.0], p2=-1.0, cv=2)
    assert list(np.isinf(result.table["mse"])) == [True, False]
    assert result.best["gamma"] == 1.0


def test_ill_conditioned_system_is_solved_stably():
    """gamma = 2^15, lambda = 2^-10, p = 2^-15: K is nearly 11', cond(H) about 1e9."""
    X, Y = random_problem("rbf", n=40, d=2, m=3)
    args = (2.0**15, 2.0**-10, "rbf", 2.0**-15)
    ref, fast = solve_reference(X, Y, *args), solve_fast(X, Y, *args)
    assert np.all(np.isfinite(fast[0])) and np.all(np.isfinite(fast[1]))
    X_test = X[:9] + 0.05
    assert_rel(
        predict_dual(X_test, X, *fast, *args[1:]), predict_dual(X_test, X, *ref, *args[1:]), 1e-6
    )


def collinear_problem(n=80, seed=4):
    """Features like FK regressors: constant columns, exact and near collinearity."""
    rng = np.random.default_rng(seed)
    base = rng.normal(size=(n, 6))
    near = base[:, :2] @ rng.normal(size=(2, 3)) + 1e-9 * rng.normal(size=(n, 3))
    X = np.hstack([np.ones((n, 3)), base, base[:, :3] @ rng.normal(size=(3, 2)), near])
    Y = X @ rng.normal(size=(X.shape[1], 3)) + 0.5 + 1e-4 * rng.normal(size=(n, 3))
    return X, Y


@pytest.mark.parametrize("gamma, lam", [(2.0**15, 2.0**-10), (2.0**15, 2.0**-6), (1.0, 1.0)])
def test_linear_solvers_agree_on_collinear_features(gamma, lam):
    """Large gamma, small lambda, rank-deficient X: the primal path stays exact.

    The dual form amplifies rounding by about gamma * m / lam * |K|, so the
    reference's own predictions carry errors near 1e-10 here; the primal ones
    are compared with them, and the dual alpha only where it is well conditioned.
    """
    X, Y = collinear_problem()
    alpha, b = solve_reference(X, Y, gamma, lam, "linear")
    expected = predict_dual(X, X, alpha, b, lam, "linear")
    model = MLSSVR(gamma=gamma, lam=lam, kernel="linear").fit(X, Y)
    assert_rel(model.predict(X), expected, 1e-9)
    if gamma / lam < 1e3:
        fast = solve_fast(X, Y, gamma, lam, "linear")
        assert_rel(predict_dual(X, X, *fast, lam, "linear"), expected, 1e-9)


def test_linear_grid_on_collinear_features_equals_reference_loop():
    X, Y = collinear_problem(n=40)
    grid = {"gammas": [2.0**-3, 2.0**5, 2.0**15], "lams": [2.0**-10, 2.0**-2, 2.0**6]}
    result = grid_search(X, Y, "linear", **grid, cv=5, folds="shuffled", seed=1)
    folds = make_folds(40, 5, "shuffled", seed=1)
    expected = grid_search_reference(X, Y, folds, "linear", grid["gammas"], grid["lams"])
    np.testing.assert_allclose(result.table["mse"], expected, rtol=1e-6)
    assert result.best["mse"] == pytest.approx(expected.min(), rel=1e-6)


def test_regression_model_folds_tables_and_file(tmp_path):
    """The MLS-SVR model's search needs 2 folds (of groups for the grouped search), its
    coefficient table is Pi plus the bias row, and its file keeps no search table."""
    from beyond_data import general_joints, measure, true_robot

    from calib_lib.calibrate import models
    from calib_lib.errors import DatasetError
    from calib_lib.io import StaticSamples
    from calib_lib.robot import kinematics

    robot, true_model = true_robot(seed=12)
    measured = measure(true_model, general_joints(np.random.default_rng(13), 40))
    one_group = StaticSamples(measured.q, measured.xyz, np.zeros(40, dtype=int))
    message = r"search 'grouped': needs at least 2 folds, the groups allow 1$"
    with pytest.raises(DatasetError, match=message):
        models.fit("mlssvr", one_group, robot, search="grouped", cv=5)
    two_groups = StaticSamples(measured.q, measured.xyz, np.arange(40) % 2)
    model = models.fit("mlssvr", two_groups, robot, search="grouped", cv=5)
    assert model.search == "grouped" and len(model.search_table)
    table = model.coefficients()
    assert list(table.columns) == ["x_m", "y_m", "z_m"]
    assert list(table.index) == [*kinematics.regressor_names(robot), "bias b"]
    np.testing.assert_array_equal(table.to_numpy(), np.vstack([model.coef, model.bias]))
    again = models.load(models.save(model, tmp_path / "mlssvr.json"))
    assert again.search_table is None and again.gamma == model.gamma
    np.testing.assert_array_equal(again.predict(measured.q), model.predict(measured.q))
    spec = model.to_dict() | {"regressors": ["x"]}
    (tmp_path / "other.json").write_text(json.dumps(spec))
    with pytest.raises(DatasetError, match=r"\(regressors: do not match its robot's derivation\)$"):
        models.load(tmp_path / "other.json")


def test_the_default_mlssvr_fit_is_the_toolboxs_10_fold_search():
    """models.fit("mlssvr") with its defaults: the shuffled 10-fold search (seed 0) over
    the toolbox's grid, the same table and choice as ``grid_search`` called directly."""
    from beyond_data import general_joints, measure, true_robot

    from calib_lib.calibrate import models
    from calib_lib.io import StaticSamples
    from calib_lib.robot import kinematics

    robot, true_model = true_robot(seed=12)
    measured = measure(true_model, general_joints(np.random.default_rng(13), 40))
    samples = StaticSamples(measured.q, measured.xyz, np.arange(40))
    model = models.fit("mlssvr", samples, robot)
    phi = kinematics.regressor_matrix(robot, measured.q)
    reference = grid_search(phi, measured.xyz, "linear", cv=10, folds="shuffled", seed=0)
    pd.testing.assert_frame_equal(model.search_table, reference.table)
    assert (model.gamma, model.lam) == (reference.best["gamma"], reference.best["lam"])


def test_the_mlssvr_search_names_its_choices_and_needs_two_folds(tmp_path, capsys):
    """choose_hyperparameters: an unknown search is an error listing the three; cv=2 is
    the fewest folds, cv=1 a one-line usage error. The given search needs both gamma and
    lam; values below 1 are kept in its model file. One sample allows no fold, two no fit;
    the search prints nothing."""
    from beyond_data import general_joints, measure, true_robot

    from calib_lib.calibrate import models
    from calib_lib.calibrate.models.regression import choose_hyperparameters
    from calib_lib.errors import DatasetError, UsageError
    from calib_lib.io import StaticSamples
    from calib_lib.robot import kinematics

    robot, true_model = true_robot(seed=12)
    measured = measure(true_model, general_joints(np.random.default_rng(13), 20))
    phi = kinematics.regressor_matrix(robot, measured.q)
    args = (phi, measured.xyz, np.arange(20))
    message = r"^search: expected one of shuffled, grouped, given, got 'bogus'$"
    with pytest.raises(ValueError, match=message):
        choose_hyperparameters(*args, "bogus", 10, 0)
    samples = StaticSamples(measured.q, measured.xyz, np.arange(20))
    given = models.fit("mlssvr", samples, robot, search="given", gamma=0.25, lam=0.5)
    assert given.search_table is None and (given.gamma, given.lam) == (0.25, 0.5)
    again = models.load(models.save(given, tmp_path / "given.json"))
    assert (again.search, again.gamma, again.lam) == ("given", 0.25, 0.5)
    for one in ({"gamma": 0.25}, {"lam": 0.5}):
        with pytest.raises(ValueError, match=r"^search 'given': pass gamma and lam$"):
            models.fit("mlssvr", samples, robot, search="given", **one)
    capsys.readouterr()
    gamma, lam, table = choose_hyperparameters(*args, "shuffled", 2, 0)
    assert capsys.readouterr() == ("", "")
    message = r"search 'shuffled': needs at least 2 folds, the samples allow 1$"
    with pytest.raises(DatasetError, match=message):
        choose_hyperparameters(phi[:1], measured.xyz[:1], [0], "shuffled", 10, 0)
    with pytest.raises(
        DatasetError, match=r"the MLS-SVR fit needs at least 3 static samples, got 2$"
    ):
        models.fit("mlssvr", samples.subset(np.arange(2)), robot)
    best = table.loc[table["mse"].idxmin()]
    assert (gamma, lam) == (2.0 ** best["log2_gamma"], 2.0 ** best["log2_lam"])
    with pytest.raises(UsageError, match=r"^cv=1: the search needs at least 2 folds$"):
        choose_hyperparameters(*args, "shuffled", 1, 0)
