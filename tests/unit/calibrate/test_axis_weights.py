"""Per-axis tracker uncertainties (sigma_x_mm, sigma_y_mm, sigma_z_mm) weigh the geometric fit."""

from dataclasses import replace

import numpy as np
from beyond_data import general_joints, true_robot
from scipy.optimize import least_squares

from calib_lib import io
from calib_lib.calibrate import models
from calib_lib.io import StaticSamples
from calib_lib.io.records import Channels


def _samples(seed: int, n: int = 60):
    """(robot, samples with per-axis sigmas (N, 3) m and noise of those sizes)."""
    rng = np.random.default_rng(seed)
    robot, true = true_robot(seed)
    q = general_joints(rng, n)
    sigma = rng.uniform(5e-6, 120e-6, (n, 3))
    xyz = true.predict(q) + sigma * rng.standard_normal((n, 3))
    return robot, StaticSamples(q, xyz, np.arange(n), channels=Channels(sigma_xyz=sigma))


def _reference(fit, samples):
    """Weighted least squares by scipy: residuals (predicted - measured) / sigma, numeric
    Jacobian, over the fit's free parameters from its start point."""
    model, free = fit.measurement, fit.free
    x0 = model.initial(samples.q, samples.xyz)
    sigma = samples.channels.sigma_xyz

    def full(z):
        x = x0.copy()
        x[free] = z
        return x

    def scaled(z):
        return ((model.predict(samples.q, full(z)) - samples.xyz) / sigma).ravel()

    result = least_squares(
        scaled, x0[free], x_scale=model.scales()[free], xtol=1e-15, ftol=1e-15, gtol=1e-15
    )
    return full(result.x), scaled


def test_weighted_fit_equals_scipy_on_scaled_residuals():
    robot, samples = _samples(0)
    fit = models.fit("geometric", samples, robot)
    x_ref, scaled = _reference(fit, samples)
    difference = fit.predict(samples.q) - fit.measurement.predict(samples.q, x_ref)
    assert np.abs(difference).max() < 1e-9  # m
    assert np.sum(scaled(fit.values[fit.free]) ** 2) <= np.sum(scaled(x_ref[fit.free]) ** 2) + 1e-6
    unweighted = models.fit("geometric", replace(samples, channels=Channels()), robot)
    shift = np.abs(unweighted.predict(samples.q) - fit.predict(samples.q)).max()
    assert shift > 2e-6  # the weights matter here: 2 um and more


def test_an_axis_with_a_huge_sigma_has_no_influence():
    robot, samples = _samples(1)
    sigma = samples.channels.sigma_xyz.copy()
    sigma[:, 2] = 1e3  # m: z carries no information
    samples = replace(samples, channels=Channels(sigma_xyz=sigma))
    rng = np.random.default_rng(2)
    moved = samples.xyz + np.array([0, 0, 1]) * rng.uniform(-5e-3, 5e-3, (len(samples), 1))
    fit = models.fit("geometric", samples, robot)
    other = models.fit("geometric", replace(samples, xyz=moved), robot)
    difference = fit.predict(samples.q)[:, :2] - other.predict(samples.q)[:, :2]
    assert np.abs(difference).max() < 1e-9  # m: x and y as if z had not moved by 5 mm
    equal = replace(samples, channels=Channels(sigma_xyz=np.full_like(sigma, 20e-6)))
    assert (
        np.abs(
            models.fit("geometric", equal, robot).predict(samples.q)[:, :2]
            - models.fit("geometric", replace(equal, xyz=moved), robot).predict(samples.q)[:, :2]
        ).max()
        > 1e-4
    )  # with equal weights the moved z pulls x and y by more than 0.1 mm


def test_equal_sigmas_give_the_unweighted_fit(tmp_path):
    """A constant per-axis sigma changes the weights by a common factor: the same fit
    (to rounding), and the file's columns reach the fit through load_dataset."""
    robot, samples = _samples(3)
    plain = models.fit("geometric", replace(samples, channels=Channels()), robot)
    sigma = np.full((len(samples), 3), 30e-6)
    path = io.write_poses(
        tmp_path / "poses.csv", samples.q, samples.xyz, channels=Channels(sigma_xyz=sigma)
    )
    read = io.read_poses(path, "rad", "mm")
    np.testing.assert_allclose(read.channels.sigma_xyz, sigma, rtol=1e-15)
    weighted = models.fit("geometric", read, robot)
    np.testing.assert_allclose(weighted.predict(samples.q), plain.predict(samples.q), atol=1e-10)


def test_weighted_residuals_and_jacobian_divide_each_axis_by_its_sigma():
    """Positions only and full pose: the position residuals are (predicted - measured) / sigma
    per axis, their Jacobian the model's divided the same way, and the whole Jacobian the
    derivative of the residual vector (central differences)."""
    from calib_lib.calibrate.measurement import MeasurementModel
    from calib_lib.calibrate.residuals import Residuals
    from calib_lib.robot import kinematics
    from calib_lib.robot.geometry import matrix_quaternions

    robot, samples = _samples(4, n=12)
    sigma = samples.channels.sigma_xyz
    model = MeasurementModel.registered(robot, samples.q, samples.xyz)
    chain = kinematics.param_vector(robot)
    flange = kinematics.base_turned(robot, kinematics.flange_rotation_params(samples.q, chain))
    probe = Channels(sigma_xyz=sigma, orientation=matrix_quaternions(flange))
    for channels in (samples.channels, probe):
        problem = Residuals.of_samples(model, replace(samples, channels=channels), None)
        assert problem.full_pose == (channels is probe)
        x = problem.model.initial(samples.q, samples.xyz) + 1e-4
        raw = problem.model.predict(samples.q, x) - samples.xyz
        np.testing.assert_allclose(problem.positions(x), raw / sigma, rtol=1e-12)
        rows = problem.sample_jacobian(x)[:, :3]
        expected = problem.model.jacobian(samples.q, x) / sigma[:, :, None]
        np.testing.assert_allclose(rows, expected, rtol=1e-12, atol=1e-300)
        analytic = problem.jacobian(x)
        steps = 1e-6 * np.maximum(np.abs(x), 1e-3)
        numeric = np.stack(
            [
                (problem.vector(x + h * e) - problem.vector(x - h * e)) / (2 * h)
                for h, e in zip(steps, np.eye(len(x)), strict=True)
            ],
            axis=1,
        )
        assert np.abs(analytic - numeric).max() <= 1e-6 * np.abs(analytic).max()
