"""Geometric calibration: nonlinear least squares on the x, y, z residuals.

Parameters (``calib_lib.calibrate.measurement``): the parametric chain (per joint
theta, d, a, alpha and Hayati's beta, regular for the UR's parallel joints
2-3-4; the tool point, i.e. the reflector), the robot-base to tracker
transform (rotation vector + translation) and, optionally, the gravity
compliance of the joints of ``gravity.compliance_joints`` (2 and 3 of a UR-type
arm; a level III, non-geometric option) and the
error terms of ``calib_lib.calibrate.terms``: joint-periodic errors
(``harmonics``, rad), a thermal coefficient (``temperature``, 1/K, with the
samples' ``temperature_c``) and a base drift (``drift``, rad/h and m/h, with
the samples' time). A model with temperature or drift predicts at given
conditions (``predict(q, temperature=..., time=...)``,
``calib_lib.calibrate.models.predict_samples``), at its reference (the
training mean) without them.

Gravity compliance on the real UR5 (Jacobi 2025 grid, all 1000 poses): c2
comes out negative (-3.1e-5 rad/(N m), c3 +3.4e-5), i.e. joint 2 would turn
against its gravity torque; it stays negative with the joint-periodic terms
(-3.0e-5), whatever the payload, and the upright mount fits best. The cause
is not in these data (README, "Beyond the paper"); ``parameters()`` flags it.

The identifiable subset is found numerically at the start point (nominal
chain, Kabsch registration) by ``identifiability.select`` in the priority
order of ``measurement.priority``; the other parameters are fixed at their
nominal values and reported with the reason. The free ones are fitted by
``scipy.optimize.least_squares`` (trust region reflective, analytic
Jacobian, x_scale of typical error sizes).

Full pose: when the samples carry a 6-DoF probe's orientation (option
``orientation``, by default whenever they do), the probe-to-flange rotation
is fitted with the rest and the position and orientation residuals are
stacked, weighted by their uncertainties (``calib_lib.calibrate.residuals``);
identifiability and standard errors come from the weighted stacked Jacobian.
The model still predicts positions (``predict``), and also probe
orientations (``predict_orientation``).

Standard errors: sigma^2 (J'J)^-1 when every sample is its own group (a
static dataset); when groups hold several samples (the dwells of a
recording, whose samples share the visit's error) the cluster-robust
sandwich by group (``identifiability.clustered_standard_errors``), which
does not count a dwell's samples as independent measurements.

Robust option: a soft-L1 or Huber loss with f_scale = 3 robust sigma (two
passes, sigma from the median absolute residual), then samples whose 3D
residual exceeds ``outlier_k`` robust sigma are flagged as outliers and the
final least-squares fit (and its standard errors) uses the others.

State: the model's structure (robot, R0, terms, reference conditions, P0) is
one ``MeasurementModel``; the fit (values, free mask, standard errors,
reasons, sigmas, outliers, loss) sits beside it. Files: ``geometric_file``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from calib_lib.calibrate import identifiability, plausibility, residuals, terms
from calib_lib.calibrate import orientation as orient
from calib_lib.calibrate.domain import Domain
from calib_lib.calibrate.measurement import MeasurementModel, priority, unit
from calib_lib.calibrate.models import geometric_file
from calib_lib.calibrate.models.base import require_samples
from calib_lib.calibrate.residuals import Residuals
from calib_lib.calibrate.terms import Terms
from calib_lib.errors import DatasetError, UsageError
from calib_lib.io import StaticSamples
from calib_lib.io.validate import check_spread
from calib_lib.robot import kinematics
from calib_lib.robot.geometry import matrix_quaternions
from calib_lib.robot.robots import Robot

if TYPE_CHECKING:
    import pandas as pd


@dataclass(frozen=True, eq=False)
class GeometricModel:
    """Calibrated geometric model: p = R fk(q + C tau(q), chain) + t in the tracker frame.

    Attributes:
        measurement: the structure: robot (with the dataset's tool point), R0,
            terms, reference conditions and P0 (``MeasurementModel``).
        values: the full parameter vector (``names``), fixed ones at nominal.
        free: (P,) bool, the identified parameters.
        std_errors: (P,) standard errors (NaN for fixed parameters).
        reasons: fixed parameter -> why.
        sigma_m: residual sigma per axis of the final fit (m).
        sigma_rad: orientation residual sigma per axis (rad); NaN without.
        n_fitted: samples of the final fit; outliers: indices (into the
            fitting samples) flagged as outliers (robust option).
        robust: the loss used ("" for plain least squares).
        domain: the joint ranges (and conditions) of the fitted samples
            (``calibrate.domain``); None for a file written before it.
    """

    measurement: MeasurementModel
    values: np.ndarray
    free: np.ndarray
    std_errors: np.ndarray
    reasons: dict
    sigma_m: float
    sigma_rad: float
    n_fitted: int
    outliers: np.ndarray
    robust: str
    domain: Domain | None = None
    method = "geometric"

    @property
    def robot(self) -> Robot:
        return self.measurement.robot

    @property
    def terms(self) -> Terms:
        return self.measurement.terms

    @property
    def conditions(self) -> tuple[str, ...]:
        """The sample conditions ``predict`` uses: "temperature", "time" or none."""
        return ("temperature",) * self.terms.temperature + ("time",) * self.terms.drift

    @property
    def names(self) -> list[str]:
        return self.measurement.names

    @classmethod
    def fit(
        cls,
        samples: StaticSamples,
        robot: Robot,
        robust: bool | str = False,
        compliance: bool = False,
        tol: float = identifiability.DEFAULT_TOL,
        outlier_k: float = 5.0,
        fixed=(),
        harmonics=(),
        temperature: bool = False,
        drift: bool = False,
        orientation: bool | None = None,
    ) -> GeometricModel:
        """Fit the identifiable parameters to static samples.

        Args:
            samples: static samples (q rad, xyz m in the tracker frame).
            robot: nominal robot with the tool point of the dataset.
            robust: False, True (soft_l1) or a loss name of ``residuals.LOSSES``.
            compliance: also fit the compliances of ``gravity.compliance_joints``
                (joints 2 and 3 of a UR-type arm).
            tol: identifiability threshold of ``identifiability.select``.
            outlier_k: robust option: flag samples beyond k robust sigma (3D).
            fixed: parameter names to keep at nominal whatever the data.
            harmonics: (joint, order) pairs of joint-periodic errors, e.g.
                ((1, 13), (2, 26)).
            temperature: fit kappa (needs the samples' temperature channel).
            drift: fit the base drift (needs the samples' time).
            orientation: also fit a 6-DoF probe's measured orientation: None
                (default) when the samples carry one, True to require it
                (DatasetError without), False to fit positions only.
        """
        loss = residuals.loss_name(robust)
        require_samples(samples, 3, "a geometric calibration")
        check_spread(kinematics.fk(robot, samples.q), samples.path)
        chosen = _terms(robot, compliance, harmonics, temperature, drift)
        model = MeasurementModel.registered(
            robot, samples.q, samples.xyz, terms=chosen, **_references(samples, chosen)
        )
        problem = Residuals.of_samples(model, samples, orientation)
        model = problem.model
        x0 = model.initial(samples.q, samples.xyz)
        selection = identifiability.select(
            problem.jacobian(x0),
            model.names,
            priority(robot, chosen, problem.full_pose),
            tol,
            always_fixed=tuple(fixed),
        )
        free = selection.free
        keep = np.arange(len(samples))
        x = x0
        if loss:
            scale = 3 * residuals.robust_sigma(problem.vector(x0))
            for _ in range(2):
                x = residuals.solve(problem, x, free, loss, scale)
                scale = 3 * max(residuals.robust_sigma(problem.vector(x)), 1e-7)
            norm = np.linalg.norm(problem.positions(x), axis=1)
            keep = np.flatnonzero(norm <= outlier_k * scale / 3)
            needed = int(free.sum()) // 3 + 3  # a third of the free parameters, plus 3
            if len(keep) < needed:
                raise DatasetError(
                    None,
                    f"robust fit: too few samples left after flagging outliers ({len(keep)}; "
                    f"{int(free.sum())} free parameters need {needed})",
                )
        problem = problem.subset(keep)
        x = residuals.solve(problem, x, free, "linear", 1.0)
        if problem.full_pose:  # weights from the residuals' own sizes, then the final fit
            problem = problem.reweighted(x, int(free.sum()))
            x = residuals.solve(problem, x, free, "linear", 1.0)
        errors = np.full(len(x), np.nan)
        groups = samples.group[keep]
        if len(np.unique(groups)) < len(groups):  # dwells of several samples: correlated
            rows = problem.sample_jacobian(x)[:, :, free]
            errors[free] = identifiability.clustered_standard_errors(
                rows, problem.per_sample(x), groups
            )
        else:
            errors[free], _ = identifiability.standard_errors(
                problem.jacobian(x)[:, free], problem.vector(x)
            )
        sigma, sigma_rad = problem.sigmas(x, int(free.sum()))
        return cls(
            measurement=model,
            values=x,
            free=free,
            std_errors=errors,
            reasons=dict(selection.reasons),
            sigma_m=sigma,
            sigma_rad=sigma_rad,
            n_fitted=len(keep),
            outliers=np.setdiff1d(np.arange(len(samples)), keep),
            robust=loss,
            domain=Domain.of(
                samples.q[keep],
                _kept(samples.channels.temperature, keep),
                _kept(samples.time, keep),
                used=("temperature",) * chosen.temperature + ("time",) * chosen.drift,
            ),
        )

    def predict(self, q, temperature=None, time=None) -> np.ndarray:
        """Tool positions (N, 3) in m in the tracker frame for q (N, n) in rad.

        temperature (N,) deg C and time (N,) s: the samples' conditions, used
        by the temperature and drift terms (default: the reference ones).
        """
        return self.measurement.predict(q, self.values, temperature, time, self.domain)

    def base_positions(self, q, temperature=None) -> np.ndarray:
        """Tool positions (N, 3) in m in the robot base frame (at T_ref by default)."""
        return self.measurement.base_positions(q, self.values, temperature, self.domain)

    def predict_orientation(self, q, time=None) -> np.ndarray:
        """Probe orientations (N, 4), unit quaternions (w, x, y, z; w >= 0) in the tracker frame.

        time (N,) s: the samples' time, for the drift term (default: the reference).

        Raises:
            ValueError: the model was fitted to positions only.
        """
        if self.measurement.probe_rotation0 is None:
            raise ValueError("predict_orientation: the model was fitted without orientation")
        q = np.atleast_2d(np.asarray(q, dtype=float))
        rotations = orient.predict(self.measurement, q, self.values, time, self.domain)
        return matrix_quaternions(rotations)

    def probe_rotation(self) -> np.ndarray:
        """R_probe (3, 3): the fitted probe-to-flange rotation (ValueError without orientation)."""
        if self.measurement.probe_rotation0 is None:
            raise ValueError("probe_rotation: the model was fitted without orientation")
        return orient.probe_rotation(self.measurement, self.values)

    @property
    def chain(self) -> np.ndarray:
        """The 5 n + 3 parameters of the parametric chain (``kinematics.param_names``)."""
        return self.measurement.split(self.values).chain

    @property
    def compliances(self) -> np.ndarray:
        """(k,) in rad per N m, one per ``terms.compliance_names`` (c2, c3 of a UR-type arm;
        zeros without the compliance option)."""
        return self.measurement.split(self.values).compliances

    def named_compliances(self) -> dict[str, float]:
        """The compliances (rad per N m) by name, ``c{j}`` of joint j (``compliances``)."""
        names = terms.compliance_names(self.robot)
        return dict(zip(names, self.compliances.tolist(), strict=True))

    def base_transform(self) -> tuple[np.ndarray, np.ndarray]:
        """(R, t) of p_tracker = R p_base + t."""
        parts = self.measurement.split(self.values)
        return parts.rotation, parts.translation

    def nominal_values(self) -> np.ndarray:
        """The nominal vector (chain of the robot; base and compliance as fitted)."""
        out = self.values.copy()
        out[: self.measurement.n_chain] = kinematics.param_vector(self.robot)
        return out

    def parameters(self) -> pd.DataFrame:
        """One row per parameter: value, nominal, delta, std_error, unit, identified, note, flag.

        ``flag``: why the value lies outside its physical range
        (``calib_lib.calibrate.plausibility``), "" when it is plausible.
        """
        import pandas as pd  # tables only: a model's fit and predictions need none

        nominal = self.nominal_values()
        nominal[self.measurement.n_chain :] = np.nan
        table = pd.DataFrame(
            {
                "value": self.values,
                "nominal": nominal,
                "delta": self.values - nominal,
                "std_error": self.std_errors,
                "unit": [unit(n) for n in self.names],
                "identified": self.free,
                "note": [self.reasons.get(n, "") for n in self.names],
                "flag": plausibility.flags(self.names, self.values, nominal, self.std_errors),
            },
            index=pd.Index(self.names, name="parameter"),
        )
        return table

    def thermal_growth(self) -> pd.DataFrame:
        """Growth per kelvin of each link length and the tool (um/K), from kappa (ppm/K)."""
        if not self.terms.temperature:
            raise ValueError("thermal_growth: the model has no temperature term")
        k = self.names.index(terms.THERMAL_NAMES[0])
        nominal = kinematics.param_vector(self.robot)
        return terms.thermal_table(nominal, self.values[k], self.std_errors[k])

    def to_dict(self) -> dict:
        """The model's spec of the current version (``geometric_file``)."""
        return geometric_file.to_dict(self)

    @classmethod
    def from_dict(cls, spec: dict) -> GeometricModel:
        """The model of ``to_dict`` (or of a file of version 1); ModelFileError for a value it
        cannot be."""
        return cls(**geometric_file.read(spec))


def _terms(robot: Robot, compliance, harmonics, temperature, drift) -> Terms:
    """The terms of a fit's options; UsageError for harmonics that are no (joint, order) pairs."""
    try:
        harmonics = terms.check_harmonics(harmonics, robot.n_joints)
    except ValueError as err:
        raise UsageError(str(err)) from None
    return Terms(
        compliance=bool(compliance),
        temperature=bool(temperature),
        drift=bool(drift),
        harmonics=harmonics,
    )


def _references(samples: StaticSamples, chosen: Terms) -> dict:
    """The reference conditions of the terms: the samples' mean temperature (deg C) and time
    (s), 0 for a term not chosen; DatasetError when the samples lack one that is."""
    t_ref = time_ref = 0.0
    if chosen.temperature:
        if samples.channels.temperature is None:
            raise DatasetError(
                samples.path,
                "the temperature term needs the samples' temperature (a temperature_c column)",
            )
        t_ref = float(np.mean(samples.channels.temperature))
    if chosen.drift:
        if samples.time is None:
            raise DatasetError(
                samples.path, "the drift term needs the samples' time (a time column)"
            )
        time_ref = float(np.mean(samples.time))
    return {"reference_temperature": t_ref, "reference_time": time_ref}


def _kept(values, keep):
    """values[keep], or None for a channel the samples lack."""
    return None if values is None else np.asarray(values)[keep]
