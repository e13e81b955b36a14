"""Rotation helpers of calib_lib.robot.geometry against scipy.spatial.transform.Rotation."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from calib_lib.robot import geometry


def rotation_vectors(rng, n=50):
    """Random rotation vectors (n, 3) rad: generic, tiny and within 1e-7 of pi."""
    axes = rng.standard_normal((n, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate(
        [
            rng.uniform(0, math.pi, n - 20),
            [0.0, 1e-12, 1e-9, 3e-8, 1e-4],
            math.pi - np.logspace(-9, -3, 15),
        ]
    )
    return axes * angles[:, None]


def test_skew_is_the_cross_product(rng):
    v, u = rng.standard_normal((2, 20, 3))
    np.testing.assert_allclose(
        geometry.skew(v) @ u[..., None], np.cross(v, u)[..., None], atol=1e-15
    )
    assert geometry.skew(v).shape == (20, 3, 3)


def test_rotation_vector_matrix_is_scipys_from_rotvec(rng):
    for w in rotation_vectors(rng):
        np.testing.assert_allclose(
            geometry.rotation_vector_matrix(w), Rotation.from_rotvec(w).as_matrix(), atol=2e-15
        )


def test_matrix_rotation_vector_inverts_it(rng):
    for w in rotation_vectors(rng):
        rotation = Rotation.from_rotvec(w).as_matrix()
        got = geometry.matrix_rotation_vector(rotation)
        tol = 1e-6 if math.pi - np.linalg.norm(w) < 1e-6 else 1e-12
        np.testing.assert_allclose(got, Rotation.from_matrix(rotation).as_rotvec(), atol=tol)
        assert np.linalg.norm(got) <= math.pi + 1e-12
    # exactly pi: the axis is defined up to its sign; the rotation itself is exact
    half_turn = Rotation.from_rotvec([0.0, math.pi, 0.0]).as_matrix()
    w = geometry.matrix_rotation_vector(half_turn)
    np.testing.assert_allclose(np.abs(w), [0.0, math.pi, 0.0], atol=1e-12)
    np.testing.assert_allclose(Rotation.from_rotvec(w).as_matrix(), half_turn, atol=1e-12)


def test_left_jacobian_by_central_differences(rng):
    """exp([w + h e_i]x) exp([w]x)^-1 = exp([h J e_i]x) + O(h^2), from scipy's rotations."""
    h = 1e-6
    for w in rotation_vectors(rng, 25)[:-12]:  # away from pi, where the log map is regular
        numeric = np.empty((3, 3))
        for i in range(3):
            step = h * np.eye(3)[i]
            plus = Rotation.from_rotvec(w + step) * Rotation.from_rotvec(w).inv()
            minus = Rotation.from_rotvec(w - step) * Rotation.from_rotvec(w).inv()
            numeric[:, i] = (plus.as_rotvec() - minus.as_rotvec()) / (2 * h)
        np.testing.assert_allclose(geometry.left_jacobian(w), numeric, atol=1e-8)


def test_random_rotation_is_the_quaternion_of_four_normals():
    rotation = geometry.random_rotation(np.random.default_rng(3))
    w, x, y, z = np.random.default_rng(3).standard_normal(4)
    np.testing.assert_allclose(rotation, Rotation.from_quat([x, y, z, w]).as_matrix(), atol=1e-15)
    draws = np.array([geometry.random_rotation(np.random.default_rng(s)) for s in range(2000)])
    np.testing.assert_allclose(
        draws @ draws.transpose(0, 2, 1), np.broadcast_to(np.eye(3), draws.shape), atol=1e-14
    )
    np.testing.assert_allclose(np.linalg.det(draws), 1.0, atol=1e-14)
    # uniform over SO(3): each column is uniform on the sphere, mean 0 and E[x^2] = 1/3
    assert np.abs(draws.mean(axis=0)).max() < 0.06
    assert np.abs((draws**2).mean(axis=0) - 1 / 3).max() < 0.03


@pytest.mark.parametrize("axis", ["x", "y", "z"])
def test_rotate_about_an_axis(axis):
    for angle in (-2.5, -0.3, 0.0, 1e-9, 0.7, math.pi):
        out = geometry.rotate(axis, angle)
        np.testing.assert_allclose(
            out[:3, :3], Rotation.from_euler(axis, angle).as_matrix(), atol=1e-15
        )
        np.testing.assert_array_equal(out[3], [0, 0, 0, 1])
        np.testing.assert_array_equal(out[:3, 3], 0.0)


def test_translate():
    np.testing.assert_array_equal(geometry.translate(z=0.2)[:3, 3], [0.0, 0.0, 0.2])
    np.testing.assert_array_equal(geometry.translate(1, 2, 3) @ [0, 0, 0, 1], [1, 2, 3, 1])
    np.testing.assert_array_equal(geometry.translate(1, 2, 3)[:3, :3], np.eye(3))


def test_invert_transform_is_the_matrix_inverse(rng):
    transforms = np.zeros((4, 5, 4, 4))
    transforms[..., :3, :3] = Rotation.random(20, random_state=1).as_matrix().reshape(4, 5, 3, 3)
    transforms[..., :3, 3] = rng.uniform(-2, 2, (4, 5, 3))
    transforms[..., 3, 3] = 1.0
    np.testing.assert_allclose(
        geometry.invert_transform(transforms), np.linalg.inv(transforms), atol=1e-14
    )


def test_matrix_rpy_is_scipys_extrinsic_xyz(rng):
    """URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll), scipy's extrinsic 'xyz' angles."""
    rotations = Rotation.random(200, random_state=2).as_matrix()
    for rotation in rotations:
        rpy = geometry.matrix_rpy(rotation)
        np.testing.assert_allclose(rpy, Rotation.from_matrix(rotation).as_euler("xyz"), atol=1e-12)
        rebuilt = (
            geometry.rotate("z", rpy[2])
            @ geometry.rotate("y", rpy[1])
            @ geometry.rotate("x", rpy[0])
        )
        np.testing.assert_allclose(rebuilt[:3, :3], rotation, atol=1e-12)
