"""Identifiability of a UR5 with position-only data: known unidentifiable directions and ranks."""

import dataclasses

import numpy as np
import pytest
from beyond_data import general_joints

from calib_lib.calibrate import identifiability, measurement, planning
from calib_lib.calibrate.terms import Terms
from calib_lib.robot import kinematics
from calib_lib.robot.geometry import rotation_vector_matrix
from calib_lib.robot.robots import load_robot

ON_AXIS = load_robot("ur5").with_tool([0.0, 0.0, 0.1695])
OFF_AXIS = load_robot("ur5").with_tool([0.05, -0.03, 0.15])
#: structurally redundant with position data and the reflector on the joint-6 axis
ON_AXIS_FIXED = {
    "theta1",  # a turn about the base axis: the base transform's
    "d1",  # a shift along the base axis: the base transform's
    "beta1",  # joints 1-2 are perpendicular: DH (theta2, d2) hold it
    "d2",  # joints 2-3-4 are parallel: only d2 + d3 + d4 acts
    "d3",
    "beta4",
    "beta5",
    "theta6",  # turning the reflector about its own axis moves nothing
    "d6",  # joint-6 terms: the tool point holds them
    "a6",
    "alpha6",
    "beta6",
    "a5",  # the reflector on axis 6: the tool point's x, y take a5 and alpha5
    "alpha5",
}


def jacobian(robot, q):
    return planning.identification_jacobian(robot, q)


def test_general_poses_with_the_reflector_on_axis_6():
    q = general_joints(np.random.default_rng(0), 200)
    jac, names = jacobian(ON_AXIS, q)
    selection = identifiability.select(jac, names, measurement.priority(ON_AXIS))
    assert set(selection.fixed_names) == ON_AXIS_FIXED
    assert identifiability.analyse(jac, names).rank == 25 == int(selection.free.sum())
    columns = identifiability.stacked(jac)
    index = {n: k for k, n in enumerate(names)}
    # independent checks of the reasons: the theta6 column is zero, and with the base at
    # identity, theta1 and base_rz (d1 and base_z) have the same column
    assert np.abs(columns[:, index["theta6"]]).max() < 1e-15
    np.testing.assert_allclose(
        columns[:, index["theta1"]], columns[:, index["base_rz"]], atol=1e-14
    )
    np.testing.assert_allclose(columns[:, index["d1"]], columns[:, index["base_z"]], atol=1e-14)
    assert "base_rz" in selection.reasons["theta1"]


def test_an_off_axis_reflector_identifies_27_parameters():
    """4 R + 6 - 3 = 27 (Everett and Hollerbach) for six revolute joints and a point target."""
    q = general_joints(np.random.default_rng(1), 200)
    jac, names = jacobian(OFF_AXIS, q)
    selection = identifiability.select(jac, names, measurement.priority(OFF_AXIS))
    assert int(selection.free.sum()) == 27 == identifiability.analyse(jac, names).rank
    assert set(selection.fixed_names) == ON_AXIS_FIXED - {"a5", "alpha5"}


def test_tool_down_program_loses_the_tool_point_and_the_wrist():
    """Tool-down poses, one tool orientation: rank 17; the reflector offset acts as a base shift."""
    q = planning.candidate_poses(ON_AXIS, 200, seed=2, orientation="tool-down")
    q = q + 5e-6 * np.random.default_rng(3).standard_normal(q.shape)  # encoder noise
    jac, names = jacobian(ON_AXIS, q)
    selection = identifiability.select(jac, names, measurement.priority(ON_AXIS))
    fixed = set(selection.fixed_names)
    assert int(selection.free.sum()) == 17 == identifiability.analyse(jac, names).rank
    assert {"t_x", "t_y", "t_z", "theta5", "d5"} <= fixed and ON_AXIS_FIXED <= fixed
    # the tool point's columns are those of a base translation: the flange never turns
    index = {n: k for k, n in enumerate(names)}
    a, _ = identifiability.column_scaled(jac)
    base = a[:, [index["base_x"], index["base_y"], index["base_z"]]]
    for name in ("t_x", "t_y", "t_z"):
        residual = a[:, index[name]] - base @ np.linalg.lstsq(base, a[:, index[name]])[0]
        assert np.linalg.norm(residual) < 1e-4


def test_observability_indices_and_condition_from_the_singular_values():
    q = general_joints(np.random.default_rng(4), 60)
    jac, names = jacobian(OFF_AXIS, q)
    selection = identifiability.select(jac, names, measurement.priority(OFF_AXIS))
    result = identifiability.analyse(jac, names, selection.free)
    a = identifiability.stacked(jac)[:, selection.free]
    s = np.linalg.svd(a / np.linalg.norm(a, axis=0), compute_uv=False)
    np.testing.assert_allclose(result.singular_values, s, rtol=1e-10)
    assert result.indices["O1"] == pytest.approx(np.prod(s) ** (1 / len(s)) / np.sqrt(60))
    assert result.indices["O2"] == pytest.approx(s[-1] / s[0])
    assert result.indices["O3"] == pytest.approx(s[-1])
    assert result.indices["O4"] == pytest.approx(s[-1] ** 2 / s[0])
    assert result.condition == pytest.approx(s[0] / s[-1]) and result.rank == 27
    full = identifiability.analyse(jac, names)
    assert len(full.directions) == 39 - 27
    assert full.condition_all > 1e12  # rank-deficient as a whole


def test_standard_errors_of_a_linear_problem():
    """sigma^2 (J'J)^-1 against the textbook formula on an ordinary linear regression."""
    rng = np.random.default_rng(5)
    design = rng.normal(size=(300, 4)) * [1.0, 10.0, 0.1, 3.0]
    residual = rng.normal(0, 2.0, 300)
    errors, sigma = identifiability.standard_errors(design, residual)
    expected_sigma = np.sqrt(residual @ residual / (300 - 4))
    assert sigma == pytest.approx(expected_sigma)
    cov = expected_sigma**2 * np.linalg.inv(design.T @ design)
    np.testing.assert_allclose(errors, np.sqrt(np.diag(cov)), rtol=1e-10)


def test_compliance_columns_are_identifiable_with_general_poses():
    q = general_joints(np.random.default_rng(6), 200)
    jac, names = planning.identification_jacobian(ON_AXIS, q, compliance=True)
    order = measurement.priority(ON_AXIS, Terms(compliance=True))
    selection = identifiability.select(jac, names, order)
    assert {"c2", "c3"} <= set(selection.free_names)
    assert int(selection.free.sum()) == 27


def test_measurement_jacobian_matches_finite_differences():
    rng = np.random.default_rng(7)
    q = general_joints(rng, 15)
    model = measurement.MeasurementModel(
        OFF_AXIS, rotation_vector_matrix([0.3, -1, 2]), Terms(compliance=True)
    )
    x = model.initial(q, rng.normal(size=(15, 3))) + 1e-3 * rng.normal(size=41)
    x[-2:] = [4e-6, 6e-6]
    jac = model.jacobian(q, x)
    for j in range(41):
        h = 1e-9 if j >= 39 else 1e-7
        step = np.zeros(41)
        step[j] = h
        numeric = (model.predict(q, x + step) - model.predict(q, x - step)) / (2 * h)
        np.testing.assert_allclose(jac[:, :, j], numeric, atol=2e-6 if j >= 39 else 1e-7)
    assert kinematics.param_names() == model.names[:33]


@pytest.mark.parametrize("angle, kept", [(1.2e-3, True), (0.8e-3, False)])
def test_identifiability_tolerance_at_its_edge(angle, kept):
    """A column at an angle to the one before it: its new component is sin(angle),
    kept above the tolerance (1e-3) and fixed below it; the rank follows the same edge."""
    rng = np.random.default_rng(8)
    basis = np.linalg.qr(rng.normal(size=(30, 3)))[0]
    first, second, third = basis.T
    jac = np.column_stack(
        [first * 2.0, 5.0 * (np.cos(angle) * first + np.sin(angle) * second), third]
    )
    selection = identifiability.select(jac, ["a", "b", "c"])
    assert selection.residual[1] == pytest.approx(np.sin(angle), rel=1e-9)
    assert selection.free.tolist() == [True, kept, True]
    assert ("b" in selection.reasons) is not kept
    # singular values of the unit columns [e1, cos e1 + sin e2, e3]: sqrt(1 +- cos), 1
    ratio = np.sqrt((1 - np.cos(angle)) / (1 + np.cos(angle)))  # s_min / s_1
    assert identifiability.analyse(jac, ["a", "b", "c"], tol=ratio * 1.01).rank == 2
    assert identifiability.analyse(jac, ["a", "b", "c"], tol=ratio * 0.99).rank == 3


def _unit_columns(*columns):
    return np.column_stack(columns).astype(float)


E = np.eye(6)


def test_reasons_of_fixed_parameters_in_words():
    """The reasons a report prints, for a zero column, a user's choice and a dependency."""
    d = (E[0] + E[1] + E[2] + 0.5 * E[3]) / np.sqrt(3.25)  # three large terms, one smaller
    jac = _unit_columns(E[0], E[1], np.zeros(6), E[2], 2.0 * E[3], 3.0 * d, E[4])
    names = ["a", "b", "zero", "c", "d", "mix", "user"]
    selection = identifiability.select(jac, names, always_fixed=("user",))
    assert selection.free_names == ["a", "b", "c", "d"]
    assert selection.fixed_names == ["zero", "mix", "user"]
    assert selection.reasons["zero"] == "no effect on the measured positions (zero column)"
    assert selection.reasons["user"] == "fixed by the user"
    assert selection.reasons["mix"] == (
        "not separable from the parameters before it (unexplained part 0.0e+00); its effect "
        "is that of a (+0.55), b (+0.55), c (+0.55) (unit-scaled columns)"
    )
    first = identifiability.select(jac[:, :1], ["a"], tol=2.0)  # nothing kept before it
    assert first.reasons == {"a": "no effect on the measured positions"}
    orthogonal = identifiability.select(_unit_columns(E[0], E[1]), ["a", "b"], tol=2.0)
    assert orthogonal.reasons["b"] == "no effect on the measured positions"
    with pytest.raises(dataclasses.FrozenInstanceError):
        selection.free = None


def test_column_scaling_of_small_and_zero_columns():
    jac = _unit_columns(0.25 * E[0], np.zeros(6), 4.0 * E[1])
    scaled, norms = identifiability.column_scaled(jac)
    np.testing.assert_array_equal(norms, [0.25, 0.0, 4.0])
    np.testing.assert_array_equal(scaled, _unit_columns(E[0], np.zeros(6), E[1]))
    cube = np.arange(24.0).reshape(2, 3, 4)
    np.testing.assert_array_equal(identifiability.stacked(cube), np.arange(24.0).reshape(6, 4))


def test_observability_of_degenerate_jacobians():
    """One parameter, a zero column and no effect at all: finite indices, never NaN."""
    one = identifiability.analyse(_unit_columns(3.0 * E[0]), ["a"], n_poses=4)
    assert one.indices == pytest.approx({"O1": 0.5, "O2": 1.0, "O3": 1.0, "O4": 1.0})
    assert one.rank == 1 and one.condition == 1.0 and one.condition_all == 1.0
    zero = {"O1": 0.0, "O2": 0.0, "O3": 0.0, "O4": 0.0}
    with_zero = identifiability.analyse(_unit_columns(E[0], np.zeros(6), E[1]), "abc")
    assert with_zero.indices == zero and with_zero.rank == 2
    assert with_zero.condition == 1.0 and with_zero.condition_all == float("inf")
    [direction] = with_zero.directions
    assert direction["singular_value"] == 0.0
    assert {k: abs(v) for k, v in direction["combination"].items()} == {"b": 1.0}
    nothing = identifiability.analyse(np.zeros((6, 2)), "ab")
    assert nothing.indices == zero and nothing.rank == 0 and nothing.condition == float("inf")
    assert nothing.condition_all == float("inf")
    assert identifiability.observability([], 3) == zero


def test_analyse_a_subset_by_names_and_its_report():
    jac = _unit_columns(E[0], E[1], E[0] + 1e-9 * E[2])
    by_names = identifiability.analyse(jac, "abc", subset=["a", "c"])
    by_mask = identifiability.analyse(jac, "abc", subset=np.array([True, False, True]))
    assert by_names.names == by_mask.names == ("a", "c")
    np.testing.assert_array_equal(by_names.singular_values, by_mask.singular_values)
    assert by_names.rank == 1 and len(by_names.singular_values) == 2
    report = by_names.to_dict()
    assert report["parameters"] == ["a", "c"] and report["rank"] == 1
    assert report["singular_values"] == by_names.singular_values.tolist()
    assert report["condition"] == 1.0 and report["condition_all"] > 1e8
    assert report["observability"] == by_names.indices
    assert report["unidentifiable_directions"] == by_names.directions
    assert set(report) == {
        "parameters",
        "singular_values",
        "rank",
        "condition",
        "condition_all",
        "observability",
        "unidentifiable_directions",
    }
    with pytest.raises(dataclasses.FrozenInstanceError):
        by_names.rank = 2


def test_unidentifiable_direction_names_its_four_largest_components():
    """f is a combination of five columns: the null direction is (c, -1) normalised, c the
    least-squares coefficients of f's unit column on theirs (worked out here)."""
    weights = np.array([4.0, 3.0, 2.0, 1.0, 0.3])
    f = E[:, :5] @ weights
    jac = np.column_stack([E[:, :5], f])
    names = ["p1", "p2", "p3", "p4", "p5", "f"]
    analysis = identifiability.analyse(jac, names)
    assert analysis.rank == 5
    unit_f = f / np.linalg.norm(f)
    v = np.append(unit_f[:5], -1.0)
    v /= np.linalg.norm(v)
    top = np.argsort(-np.abs(v))[:4]
    expected = {names[i]: round(float(v[i]), 3) for i in top}
    [direction] = analysis.directions
    combination = direction["combination"]
    assert combination in (expected, {k: -x for k, x in expected.items()})
    assert list(combination) == list(expected)  # largest first
    assert direction["singular_value"] < 1e-12


def test_condition_of_every_parameter_and_of_the_kept_part():
    jac = np.column_stack([E[0], 0.5 * (E[0] + E[1]), E[2] + 0.1 * E[1]])
    s = np.linalg.svd(identifiability.column_scaled(jac)[0], compute_uv=False)
    analysis = identifiability.analyse(jac, "abc", tol=0.5)
    assert analysis.rank == int(np.sum(s > 0.5 * s[0])) == 2
    assert analysis.condition == pytest.approx(s[0] / s[1], rel=1e-12)
    assert analysis.condition_all == pytest.approx(s[0] / s[2], rel=1e-12)


def test_standard_errors_with_small_and_zero_columns_and_one_degree_of_freedom():
    rng = np.random.default_rng(9)
    design = rng.normal(size=(4, 3)) * [0.01, 0.002, 0.05]  # column norms below 1
    residual = rng.normal(0, 1.0, 4)
    errors, sigma = identifiability.standard_errors(design, residual)
    assert sigma == pytest.approx(np.sqrt(residual @ residual / 1))  # 4 - 3 = 1
    cov = sigma**2 * np.linalg.inv(design.T @ design)
    np.testing.assert_allclose(errors, np.sqrt(np.diag(cov)), rtol=1e-9)
    with_zero = np.column_stack([design, np.zeros(4)])
    errors, _ = identifiability.standard_errors(with_zero, residual, n_params=3)
    assert errors[3] == 0.0 and np.all(np.isfinite(errors))


def test_a_column_exactly_at_the_tolerance_is_fixed():
    """Kept only above the tolerance: at it exactly (the residual itself), fixed."""
    jac = np.array([[1.0, 3.0], [0.0, 4.0]])
    residual = identifiability.select(jac, "ab").residual[1]
    assert residual == pytest.approx(0.8, rel=1e-15)
    assert identifiability.select(jac, "ab", tol=residual).free.tolist() == [True, False]
    assert identifiability.select(jac, "ab", tol=residual * (1 - 1e-12)).free.all()
    # singular values counted only above tol * s_1: with tol = 1 none is
    assert identifiability.analyse(_unit_columns(E[0], E[1]), "ab", tol=1.0).rank == 0
