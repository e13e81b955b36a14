import math

import numpy as np
import pytest
from conftest import robot_positions

from calib_lib.robot import kinematics, symbolic
from calib_lib.robot.robots import builtin_names, load_robot


def _random_joints(rng, n, joints=6):
    return rng.uniform(-2 * math.pi, 2 * math.pi, (n, joints))


def _base_positions(robot, q):
    """The DH chain's positions (conftest's independent product) moved by the base transform."""
    base = np.array(robot.base)
    return robot_positions(robot, q) @ base[:3, :3].T + base[:3, 3]


@pytest.mark.parametrize("name", builtin_names())
def test_generated_fk_equals_matrix_chain(name, rng):
    robot = load_robot(name)
    q = _random_joints(rng, 10_000, robot.n_joints)
    assert np.abs(kinematics.fk(robot, q) - _base_positions(robot, q)).max() < 1e-12


@pytest.mark.parametrize("name", builtin_names())
def test_phi_times_coefficients_reproduces_fk(name, rng):
    robot = load_robot(name).with_tool([0.0, 0.0, 0.1695])
    q = _random_joints(rng, 10_000, robot.n_joints)
    phi = kinematics.regressor_matrix(robot, q)
    pi = kinematics.coefficient_matrix(robot)
    p = kinematics.regressor_count(robot)
    assert phi.shape == (10_000, p) and pi.shape == (p, 3)
    assert np.abs(phi @ pi - _base_positions(robot, q)).max() < 1e-12


def test_general_robot_with_offsets_twist_errors_and_side_tool(rng):
    robot = (
        load_robot("ur10e")
        .with_deltas(
            delta_theta=[1e-3, -2e-3, 3e-3, 0, 1e-4, -1e-4],
            delta_a=[1e-4, 2e-3, 0, 0, 1e-5, 3e-5],
            delta_alpha=[1e-3, 2e-3, -1e-3, 5e-4, 1e-4, 2e-4],
        )
        .with_tool([0.01, -0.02, 0.2])
    )
    q = _random_joints(rng, 2_000)
    expected = robot_positions(robot, q)
    assert np.abs(kinematics.fk(robot, q) - expected).max() < 1e-12
    phi = kinematics.regressor_matrix(robot, q)
    assert np.abs(phi @ kinematics.coefficient_matrix(robot) - expected).max() < 1e-12
    assert np.abs(kinematics.fk_params(q, kinematics.param_vector(robot)) - expected).max() < 1e-12


def test_pose_is_a_rigid_transform_with_tool_down_at_the_paper_pose():
    q = np.array([0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])
    T = kinematics.pose("ur5", q)
    assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-14)
    assert np.allclose(T[:3, 2], [0, 0, -1], atol=1e-14)  # flange z axis points down
    assert np.allclose(T[:3, 3], kinematics.fk("ur5", q), atol=1e-15)
    single = kinematics.fk("ur5", q)
    assert single.shape == (3,)


def test_parameter_jacobian_matches_central_differences(rng):
    q = _random_joints(rng, 200)
    params = kinematics.param_vector("ur5") + rng.normal(0, 1e-2, 33)
    jac = kinematics.jacobian_params(q, params)
    assert jac.shape == (200, 3, 33)
    step = 1e-6
    for k, name in enumerate(kinematics.param_names()):
        e = np.zeros(33)
        e[k] = step
        numeric = kinematics.fk_params(q, params + e) - kinematics.fk_params(q, params - e)
        assert np.abs(jac[:, :, k] - numeric / (2 * step)).max() < 1e-8, name


def test_joint_validation():
    with pytest.raises(ValueError, match=r"q: expected shape \(N, 6\)"):
        kinematics.fk("ur5", np.zeros((4, 5)))
    with pytest.raises(ValueError, match="q: contains NaN"):
        kinematics.fk("ur5", np.full((2, 6), np.nan))


# The corrected eq. (9)-(11), written out by hand from the paper with the two
# products of eq. (11) that the paper runs together separated.
CORRECTED = {
    "x": "s1*c5 s1 c1*c2*s3*c4 c1*c2*c3*c4*s5 c1*c2*s3*s4*s5 c1*c2*c3*s4 c1*c2*c3 c1*c2 "
    "c1*s2*s3*c4*s5 c1*s2*c3*c4 c1*s2*s3*s4 c1*s2*s3 c1*s2*c3*s4*s5 1",
    "y": "c1*c5 c1 s1*c2*s3*c4 s1*c2*c3*c4*s5 s1*c2*s3*s4*s5 s1*c2*c3*s4 s1*c2*c3 s1*c2 "
    "s1*s2*s3*c4*s5 s1*s2*c3*c4 s1*s2*s3*s4 s1*s2*s3 s1*s2*c3*s4*s5 1",
    "z": "s2*s3*s4*s5 s2*s3*c4 s2*c3*c4*s5 s2*c3*s4 s2*c3 s2 c2*s3*c4*s5 c2*s3*s4 c2*s3 "
    "c2*c3*s4*s5 c2*c3*c4 1",
}


@pytest.mark.parametrize("name", ["ur5", "ur5-paper"])
def test_ur5_regressors_equal_corrected_paper_equations(name):
    import sympy as sp

    deriv = symbolic.derive(name)
    symbols = {str(s): s for s in (*deriv.c, *deriv.s)}
    for axis, text in CORRECTED.items():
        expected = {sp.sympify(t, locals=symbols) for t in text.split()}
        assert set(deriv.regressors[axis]) == expected
        assert len(deriv.regressors[axis]) == len(expected)
    assert len(kinematics.regressor_names(name)) == 40


def test_errata_find_each_misprint():
    found = symbolic.errata()
    by_equation = {e.equation: e for e in found}
    assert len(found) == 2
    eq5 = by_equation["eq. (5)"]
    assert eq5.printed == "- d5*c2*s3*s4 + d5*c2*s3*s4" and eq5.derived == "d5*c2*s3*s4"
    eq11 = by_equation["eq. (11)"]
    assert eq11.printed == "c2*s3*s4*c2*s3" and eq11.note == "two regressors run together"
    assert set(eq11.derived.split(", ")) == {"c2*s3", "c2*s3*s4"}


def test_errata_detect_injected_misprints(monkeypatch):
    position = dict(symbolic.PAPER_POSITION)
    position["x"] = position["x"][1:] + ("-d6*c1*c2*s3*s4*s5", "a2*c1*s2")
    monkeypatch.setattr(symbolic, "PAPER_POSITION", position)
    notes = {(e.printed, e.note) for e in symbolic.errata() if e.equation == "eq. (3)"}
    assert ("(absent)", "term missing from the printed equation") in notes  # d4*s1 dropped
    assert (
        "+ d6*c1*c2*s3*s4*s5 - d6*c1*c2*s3*s4*s5",
        "a pair of terms with opposite signs cancels; the derivation keeps one",
    ) in notes
    assert ("+ a2*c1*s2", "term not in the derivation") in notes
