"""Geometric calibration: nonlinear least squares on the x, y, z residuals.

Parameters (``calib_lib.calibrate.measurement``): the parametric chain (per joint
theta, d, a, alpha and Hayati's beta, regular for the UR's parallel joints
2-3-4; the tool point, i.e. the reflector), the robot-base to tracker
transform (rotation vector + translation) and, optionally, the gravity
compliance of joints 2 and 3 (a level III, non-geometric option) and the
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
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from calib_lib.calibrate import identifiability, plausibility, terms
from calib_lib.calibrate import orientation as orient
from calib_lib.calibrate.measurement import MeasurementModel, priority, unit
from calib_lib.calibrate.models import fields
from calib_lib.calibrate.models.base import require_samples
from calib_lib.calibrate.residuals import Residuals
from calib_lib.errors import DatasetError, UsageError
from calib_lib.io import StaticSamples
from calib_lib.io.validate import check_spread
from calib_lib.robot import kinematics
from calib_lib.robot.geometry import matrix_quaternions
from calib_lib.robot.robots import Robot, robot_to_dict

LOSSES = ("soft_l1", "huber")
MAD_SIGMA = 1.4826  # sigma of a normal distribution per median absolute deviation


def robust_sigma(residuals) -> float:
    """Robust per-axis sigma (m) of residuals (N, 3): 1.4826 x median |r|."""
    return float(MAD_SIGMA * np.median(np.abs(np.asarray(residuals))))


@dataclass(frozen=True, eq=False)
class GeometricModel:
    """Calibrated geometric model: p = R fk(q + C tau(q), chain) + t in the tracker frame.

    Attributes:
        robot: the nominal robot (with the dataset's tool point).
        rotation0: reference rotation of the base transform (see measurement).
        compliance: whether c2, c3 are part of the model.
        values: the full parameter vector (``names``), fixed ones at nominal.
        free: (P,) bool, the identified parameters.
        std_errors: (P,) standard errors (NaN for fixed parameters).
        reasons: fixed parameter -> why.
        sigma_m: residual sigma per axis of the final fit (m).
        n_fitted: samples of the final fit; outliers: indices (into the
            fitting samples) flagged as outliers (robust option).
        robust: the loss used ("" for plain least squares).
        harmonics: (joint, order) pairs of the joint-periodic errors.
        temperature: whether kappa is part of the model; reference_temperature:
            T_ref (deg C), the mean of the training samples.
        drift: whether the base drift is part of the model; reference_time:
            t_ref (s), the mean time of the training samples.
        probe_rotation0: reference rotation of a 6-DoF probe's rotation
            (see orientation), or None for a position-only fit.
        sigma_rad: orientation residual sigma per axis (rad); NaN without.
    """

    robot: Robot
    rotation0: np.ndarray
    compliance: bool
    values: np.ndarray
    free: np.ndarray
    std_errors: np.ndarray
    reasons: dict
    sigma_m: float
    n_fitted: int
    outliers: np.ndarray
    robust: str
    harmonics: tuple
    temperature: bool
    drift: bool
    reference_temperature: float
    reference_time: float
    probe_rotation0: np.ndarray | None
    sigma_rad: float
    method = "geometric"

    @property
    def measurement(self) -> MeasurementModel:
        return MeasurementModel(
            self.robot,
            self.rotation0,
            self.compliance,
            self.harmonics,
            self.temperature,
            self.drift,
            self.reference_temperature,
            self.reference_time,
            self.probe_rotation0,
        )

    @property
    def conditions(self) -> tuple[str, ...]:
        """The sample conditions ``predict`` uses: "temperature", "time" or none."""
        return ("temperature",) * self.temperature + ("time",) * self.drift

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
            robust: False, True (soft_l1) or a loss name of ``LOSSES``.
            compliance: also fit the compliances of joints 2 and 3.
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
        loss = _loss(robust)
        require_samples(samples, 3, "a geometric calibration")
        check_spread(kinematics.fk(robot, samples.q), samples.path)
        extra = _terms(samples, robot, harmonics, temperature, drift)
        model = MeasurementModel.registered(robot, samples.q, samples.xyz, compliance, **extra)
        problem = _problem(model, samples, orientation)
        model = problem.model
        x0 = model.initial(samples.q, samples.xyz)
        selection = identifiability.select(
            problem.jacobian(x0),
            model.names,
            priority(robot, compliance, problem.full_pose, **model.terms),
            tol,
            always_fixed=tuple(fixed),
        )
        free = selection.free
        keep = np.arange(len(samples))
        x = x0
        if loss:
            scale = 3 * robust_sigma(problem.vector(x0))
            for _ in range(2):
                x = _solve(problem, x, free, loss, scale)
                scale = 3 * max(robust_sigma(problem.vector(x)), 1e-7)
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
        x = _solve(problem, x, free, "linear", 1.0)
        if problem.full_pose:  # weights from the residuals' own sizes, then the final fit
            problem = problem.reweighted(x, int(free.sum()))
            x = _solve(problem, x, free, "linear", 1.0)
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
        outliers = np.setdiff1d(np.arange(len(samples)), keep)
        return cls(
            robot,
            model.rotation0,
            compliance,
            x,
            free,
            errors,
            dict(selection.reasons),
            sigma,
            len(keep),
            outliers,
            loss,
            probe_rotation0=model.probe_rotation0,
            sigma_rad=sigma_rad,
            **extra,
        )

    def predict(self, q, temperature=None, time=None) -> np.ndarray:
        """Tool positions (N, 3) in m in the tracker frame for q (N, n) in rad.

        temperature (N,) deg C and time (N,) s: the samples' conditions, used
        by the temperature and drift terms (default: the reference ones).
        """
        return self.measurement.predict(q, self.values, temperature, time)

    def base_positions(self, q, temperature=None) -> np.ndarray:
        """Tool positions (N, 3) in m in the robot base frame (at T_ref by default)."""
        return self.measurement.base_positions(q, self.values, temperature)

    def predict_orientation(self, q, time=None) -> np.ndarray:
        """Probe orientations (N, 4), unit quaternions (w, x, y, z; w >= 0) in the tracker frame.

        time (N,) s: the samples' time, for the drift term (default: the reference).

        Raises:
            ValueError: the model was fitted to positions only.
        """
        if self.probe_rotation0 is None:
            raise ValueError("predict_orientation: the model was fitted without orientation")
        q = np.atleast_2d(np.asarray(q, dtype=float))
        return matrix_quaternions(orient.predict(self.measurement, q, self.values, time))

    def probe_rotation(self) -> np.ndarray:
        """R_probe (3, 3): the fitted probe-to-flange rotation (ValueError without orientation)."""
        if self.probe_rotation0 is None:
            raise ValueError("probe_rotation: the model was fitted without orientation")
        return orient.probe_rotation(self.measurement, self.values)

    @property
    def chain(self) -> np.ndarray:
        """The 33 parameters of the parametric chain (``kinematics.param_names``)."""
        return self.measurement.split(self.values)[0]

    @property
    def compliances(self) -> np.ndarray:
        """(c2, c3) in rad per N m (zeros without the compliance option)."""
        return self.measurement.split(self.values)[3]

    def base_transform(self) -> tuple[np.ndarray, np.ndarray]:
        """(R, t) of p_tracker = R p_base + t."""
        _, rotation, translation, _ = self.measurement.split(self.values)
        return rotation, translation

    def nominal_values(self) -> np.ndarray:
        """The nominal vector (chain of the robot; base and compliance as fitted)."""
        out = self.values.copy()
        out[:33] = kinematics.param_vector(self.robot)
        return out

    def parameters(self) -> pd.DataFrame:
        """One row per parameter: value, nominal, delta, std_error, unit, identified, note, flag.

        ``flag``: why the value lies outside its physical range
        (``calib_lib.calibrate.plausibility``), "" when it is plausible.
        """
        nominal = self.nominal_values()
        nominal[33:] = np.nan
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
        if not self.temperature:
            raise ValueError("thermal_growth: the model has no temperature term")
        k = self.names.index(terms.THERMAL_NAMES[0])
        nominal = kinematics.param_vector(self.robot)
        return terms.thermal_table(nominal, self.values[k], self.std_errors[k])

    def to_dict(self) -> dict:
        return {
            "method": self.method,
            "robot": robot_to_dict(self.robot),
            "rotation0": self.rotation0.tolist(),
            "compliance": self.compliance,
            "names": self.names,
            "values": self.values.tolist(),
            "free": self.free.tolist(),
            "std_errors": [None if np.isnan(v) else float(v) for v in self.std_errors],
            "reasons": self.reasons,
            "sigma_m": self.sigma_m,
            "n_fitted": self.n_fitted,
            "outliers": self.outliers.tolist(),
            "robust": self.robust,
            "harmonics": [list(pair) for pair in self.harmonics],
            "temperature": self.temperature,
            "drift": self.drift,
            "reference_temperature_c": self.reference_temperature,
            "reference_time_s": self.reference_time,
            "probe_rotation0": None
            if self.probe_rotation0 is None
            else self.probe_rotation0.tolist(),
            "sigma_rad": None if np.isnan(self.sigma_rad) else self.sigma_rad,
        }

    @classmethod
    def from_dict(cls, spec: dict) -> GeometricModel:
        """The model of ``to_dict``; ModelFileError for a value it cannot be."""
        robot = fields.robot(spec)
        rotation0 = fields.rotation(spec, "rotation0")
        compliance = fields.flag(spec, "compliance")
        extra = _stored_terms(spec, robot)
        optional = {"outliers": [], "robust": "", "probe_rotation0": None, "sigma_rad": None} | spec
        probe = None
        if optional["probe_rotation0"] is not None:
            probe = fields.rotation(optional, "probe_rotation0")
        names = MeasurementModel(robot, rotation0, compliance, **extra, probe_rotation0=probe).names
        if fields.value(spec, "names") != names:
            raise fields.ModelFileError("names: do not match the geometric model's parameters")
        errors = fields.value(spec, "std_errors")
        fixed = False
        if isinstance(errors, list):  # None: a fixed parameter
            fixed = [v is None for v in errors]
            errors = [0.0 if v is None else v for v in errors]
        std_errors = fields.array({"std_errors": errors}, "std_errors", (len(names),))
        if np.any(std_errors < 0):
            raise fields.ModelFileError("std_errors: a standard error is negative")
        reasons = spec.get("reasons", {})
        if not isinstance(reasons, dict) or not all(isinstance(v, str) for v in reasons.values()):
            raise fields.ModelFileError("reasons: expected an object of texts")
        n_fitted = int(fields.integers(spec, "n_fitted", (), 0, 10**9))
        flagged = optional["outliers"]  # indices into the n_fitted + len(flagged) samples
        fitting = n_fitted + (len(flagged) if isinstance(flagged, list) else 0)
        sigma_rad = float("nan")
        if optional["sigma_rad"] is not None:
            sigma_rad = fields.number(optional, "sigma_rad", 0.0, np.pi)
        return cls(
            robot,
            rotation0,
            compliance,
            fields.array(spec, "values", (len(names),), fields.MAX_POSITION_M),
            fields.flags(spec, "free", len(names)),
            np.where(fixed, np.nan, std_errors),
            dict(reasons),
            fields.number(spec, "sigma_m", 0.0, fields.MAX_POSITION_M),
            n_fitted,
            fields.integers(optional, "outliers", (None,), 0, fitting - 1),
            fields.choice(optional, "robust", ("", *LOSSES)),
            probe_rotation0=probe,
            sigma_rad=sigma_rad,
            **extra,
        )


def _stored_terms(spec: dict, robot: Robot) -> dict:
    """The error-term fields of a model file (absent in files of earlier versions: none)."""
    optional = {
        "harmonics": [],
        "temperature": False,
        "drift": False,
        "reference_temperature_c": 0.0,
        "reference_time_s": 0.0,
    } | spec
    try:
        harmonics = terms.check_harmonics(fields.value(optional, "harmonics"), robot.n_joints)
    except ValueError as err:
        raise fields.ModelFileError(str(err)) from None
    return {
        "harmonics": harmonics,
        "temperature": fields.flag(optional, "temperature"),
        "drift": fields.flag(optional, "drift"),
        "reference_temperature": fields.number(optional, "reference_temperature_c", -273.15, 1e4),
        "reference_time": fields.number(optional, "reference_time_s", -1e12, 1e12),
    }


def _terms(samples: StaticSamples, robot: Robot, harmonics, temperature, drift) -> dict:
    """The error-term fields of a fit, references from the samples; DatasetError when absent."""
    try:
        harmonics = terms.check_harmonics(harmonics, robot.n_joints)
    except ValueError as err:
        raise UsageError(str(err)) from None
    t_ref = time_ref = 0.0
    if temperature:
        if samples.channels.temperature is None:
            raise DatasetError(
                samples.path,
                "the temperature term needs the samples' temperature (a temperature_c column)",
            )
        t_ref = float(np.mean(samples.channels.temperature))
    if drift:
        if samples.time is None:
            raise DatasetError(
                samples.path, "the drift term needs the samples' time (a time column)"
            )
        time_ref = float(np.mean(samples.time))
    return {
        "harmonics": harmonics,
        "temperature": bool(temperature),
        "drift": bool(drift),
        "reference_temperature": t_ref,
        "reference_time": time_ref,
    }


def _sample_conditions(samples: StaticSamples) -> dict:
    """temperature and time keyword arguments of the measurement model for samples."""
    return {"temperature": samples.channels.temperature, "time": samples.time}


def _loss(robust) -> str:
    if robust is True:
        return "soft_l1"
    if not robust:
        return ""
    if robust not in LOSSES:
        raise ValueError(
            f"robust: expected True, False or one of {', '.join(LOSSES)}, got {robust!r}"
        )
    return str(robust)


def _problem(model: MeasurementModel, samples: StaticSamples, wanted: bool | None) -> Residuals:
    """The residuals of a fit: positions only, or the full pose with the probe's P0 added."""
    measured = orient.measured_rotations(samples)
    conditions = _sample_conditions(samples)
    if wanted and measured is None:
        raise DatasetError(
            samples.path,
            "orientation=True: the samples carry no probe orientation (columns qw, qx, qy, qz)",
        )
    if measured is None or wanted is False:
        return Residuals(model, samples.q, samples.xyz, **conditions)
    x0 = model.initial(samples.q, samples.xyz)
    probe = orient.probe_reference(model, samples.q, x0, measured)
    sigma_pos, sigma_rot = orient.sigmas(samples)
    model = replace(model, probe_rotation0=probe)
    return Residuals(model, samples.q, samples.xyz, measured, sigma_pos, sigma_rot, **conditions)


def _solve(problem: Residuals, x, free, loss: str, f_scale: float) -> np.ndarray:
    """least_squares over the free parameters from x; returns the full vector."""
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
