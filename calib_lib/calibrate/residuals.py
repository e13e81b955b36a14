"""The residual vector and Jacobian that a geometric fit minimises.

Positions only (no measured orientation): the x, y, z residuals
predicted - measured (m) of every sample, unweighted, as (3N,); when the
samples carry per-axis uncertainties (``sigma_x_mm, sigma_y_mm, sigma_z_mm``,
``Channels.sigma_xyz``) each divided by its axis's sigma (weighted least
squares, weights 1 / sigma), dimensionless.

Full pose (a 6-DoF probe): per sample, the position residuals divided by
its sigma_pos (per axis when the samples carry sigma_xyz), then the orientation residuals of
``calib_lib.calibrate.orientation`` divided by its sigma_rot, as (6N,)
dimensionless numbers; with the right sigmas their variance is 1, and the
residual sigma of the fit is the factor by which the stated uncertainties
are too small or too large. The geometric fit re-estimates that factor for
positions and orientations separately once (``reweighted``), so the two
kinds are weighed by the scatter they actually show.

``solve`` minimises them over the free parameters: Levenberg-Marquardt for
plain least squares, trust region reflective for a robust loss of
``LOSSES`` (soft-L1 or Huber, f_scale in the residuals' units).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import least_squares

from calib_lib.calibrate import orientation
from calib_lib.calibrate.measurement import MeasurementModel
from calib_lib.errors import DatasetError
from calib_lib.io import StaticSamples

LOSSES = ("soft_l1", "huber")
MAD_SIGMA = 1.4826  # sigma of a normal distribution per median absolute deviation


@dataclass(frozen=True, eq=False)
class Residuals:
    """Residuals of one model on samples q (N, 6) rad, xyz (N, 3) m.

    Attributes:
        measured: probe rotations (N, 3, 3) in the tracker frame, or None
            (positions only, unweighted).
        sigma_pos: (N,) 1-sigma per axis of a full-pose fit, or (N, 3) along x, y, z
            (m; the positions are divided by it), or None (positions unweighted).
        sigma_rot: (N,) 1-sigma per axis (rad) of a full-pose fit.
        temperature (N,) deg C, time (N,) s: the samples' conditions, or None
            (the model's reference conditions).
    """

    model: MeasurementModel
    q: np.ndarray
    xyz: np.ndarray
    measured: np.ndarray | None = None
    sigma_pos: np.ndarray | None = None
    sigma_rot: np.ndarray | None = None
    temperature: np.ndarray | None = None
    time: np.ndarray | None = None

    @classmethod
    def of_samples(cls, model: MeasurementModel, samples: StaticSamples, wanted: bool | None):
        """The residuals of a fit: positions only, or the full pose with the probe's P0 added.

        wanted: the fit's orientation option (None: the full pose when the
        samples carry a probe orientation; True: DatasetError without one).
        """
        measured = orientation.measured_rotations(samples)
        if wanted and measured is None:
            raise DatasetError(
                samples.path,
                "orientation=True: the samples carry no probe orientation (columns qw, qx, qy, qz)",
            )
        axes = samples.channels.sigma_xyz
        problem = cls(
            model=model,
            q=samples.q,
            xyz=samples.xyz,
            sigma_pos=None if axes is None else np.asarray(axes, dtype=float),
            temperature=samples.channels.temperature,
            time=samples.time,
        )
        if measured is None or wanted is False:
            return problem
        x0 = model.initial(samples.q, samples.xyz)
        probe = orientation.probe_reference(model, samples.q, x0, measured)
        sigma_pos, sigma_rot = orientation.sigmas(samples)
        return replace(
            problem,
            model=replace(model, probe_rotation0=probe),
            measured=measured,
            sigma_pos=sigma_pos,
            sigma_rot=sigma_rot,
        )

    @property
    def full_pose(self) -> bool:
        return self.measured is not None

    def subset(self, index) -> Residuals:
        """The same problem on the samples at an index array."""
        per_sample = ("q", "xyz", "measured", "sigma_pos", "sigma_rot", "temperature", "time")
        picked = {}
        for name in per_sample:
            values = getattr(self, name)
            picked[name] = None if values is None else values[index]
        return replace(self, **picked)

    def _position_sigmas(self) -> np.ndarray:
        """sigma_pos as (N, 1) or (N, 3) m, to divide position residuals (N, 3) by."""
        return self.sigma_pos[:, None] if self.sigma_pos.ndim == 1 else self.sigma_pos

    def positions(self, x) -> np.ndarray:
        """Position residuals (N, 3): m, or in units of sigma_pos when it is set."""
        residual = self.model.predict(self.q, x, self.temperature, self.time) - self.xyz
        return residual if self.sigma_pos is None else residual / self._position_sigmas()

    def per_sample(self, x) -> np.ndarray:
        """Residuals (N, 3) or (N, 6): a sample's position, then its orientation."""
        if not self.full_pose:
            return self.positions(x)
        predicted = orientation.predict(self.model, self.q, x, self.time)
        turns = orientation.residuals(predicted, self.measured) / self.sigma_rot[:, None]
        return np.concatenate([self.positions(x), turns], axis=1)

    def sample_jacobian(self, x) -> np.ndarray:
        """d per_sample / d x, (N, 3 or 6, P)."""
        jac = self.model.jacobian(self.q, x, self.temperature, self.time)
        if self.sigma_pos is not None:
            jac = jac / self._position_sigmas()[:, :, None]
        if not self.full_pose:
            return jac
        turns = orientation.residual_jacobian(self.model, self.q, x, self.measured, self.time)
        return np.concatenate([jac, turns / self.sigma_rot[:, None, None]], axis=1)

    def vector(self, x) -> np.ndarray:
        """The residual vector (3N,) or (6N,), sample after sample."""
        return self.per_sample(x).ravel()

    def jacobian(self, x) -> np.ndarray:
        """d vector / d x, (3N or 6N, P)."""
        jac = self.sample_jacobian(x)
        return jac.reshape(-1, jac.shape[-1])

    def reweighted(self, x, n_params: int) -> Residuals:
        """The problem with sigma_pos and sigma_rot scaled by the factors the residuals
        at x show (one variance component each: stated uncertainties that are off by a
        common factor, e.g. those of averaged dwells, would mis-weight the two kinds)."""
        rows = len(self.q) * 6
        dof = rows / max(rows - n_params, 1)
        weighted = self.per_sample(x)
        position = np.sqrt(np.mean(weighted[:, :3] ** 2) * dof)
        turn = np.sqrt(np.mean(weighted[:, 3:] ** 2) * dof)
        return replace(self, sigma_pos=self.sigma_pos * position, sigma_rot=self.sigma_rot * turn)

    def sigmas(self, x, n_params: int) -> tuple[float, float]:
        """(position sigma per axis in m, orientation sigma per axis in rad, NaN without).

        The root mean square of the unweighted residuals, corrected for the
        n_params fitted ones in proportion to the rows they use.
        """
        rows = len(self.q) * (6 if self.full_pose else 3)
        dof = np.sqrt(rows / max(rows - n_params, 1))
        position = self.model.predict(self.q, x, self.temperature, self.time) - self.xyz
        sigma_pos = float(np.sqrt(np.mean(position**2)) * dof)
        if not self.full_pose:
            return sigma_pos, float("nan")
        turns = orientation.residuals(
            orientation.predict(self.model, self.q, x, self.time), self.measured
        )
        return sigma_pos, float(np.sqrt(np.mean(turns**2)) * dof)


def robust_sigma(residuals) -> float:
    """Robust per-axis sigma of residuals (N, 3), in their unit: 1.4826 x median |r|."""
    return float(MAD_SIGMA * np.median(np.abs(np.asarray(residuals))))


def loss_name(robust) -> str:
    """The loss of a fit's robust option: "" (plain least squares) or one of ``LOSSES``."""
    if robust is True:
        return "soft_l1"
    if not robust:
        return ""
    if robust not in LOSSES:
        raise ValueError(
            f"robust: expected True, False or one of {', '.join(LOSSES)}, got {robust!r}"
        )
    return str(robust)


def solve(problem: Residuals, x, free, loss: str, f_scale: float) -> np.ndarray:
    """least_squares over the free parameters from x; returns the full vector.

    loss: "linear" (Levenberg-Marquardt) or one of ``LOSSES`` with f_scale.
    """
    x = np.array(x, dtype=float)
    fixed = x.copy()

    def full(z):
        out = fixed.copy()
        out[free] = z
        return out

    def residual(z):
        return problem.vector(full(z))

    def jacobian(z):
        return problem.jacobian(full(z))[:, free]

    result = least_squares(
        residual,
        x[free],
        jac=jacobian,
        method="lm" if loss == "linear" else "trf",
        x_scale=problem.model.scales()[free],
        loss=loss,
        f_scale=f_scale,
        xtol=1e-12,
        ftol=1e-12,
        gtol=1e-12,
        max_nfev=200,
    )
    return full(result.x)
