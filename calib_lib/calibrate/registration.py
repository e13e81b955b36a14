"""Re-registration: a fitted model used in a later session, after the tracker was set up again.

A model fitted in one measurement session predicts positions in that session's
tracker frame. When the tracker is set up again (moved, re-levelled, a new
station), the robot, its tool and its mounting are the same, but every
prediction is off by the rigid change of frame. ``register`` fits only that
change, (R, t) with p_new = R p_old + t, to a few poses measured in the new
session, and gives the model followed by it: every kinematic parameter and
every error term (joint-periodic, compliance, thermal, the kernel residual of
a hybrid or auto model) is kept as fitted. The least-squares (R, t) between
the model's predictions at the new poses and their measured positions is the
Kabsch solution (``robot.geometry.kabsch``): exact, no iteration needed.

The registered model is a model of the same method, so every loader and
command takes its file (``apply``):

- geometric: the base rotation becomes R R_base (its rotation vector on the new
  reference, 0), the base translation R t_base + t; a drift term's rates
  (rad/h, m/h) are turned by R. The base's standard errors are those of the
  old session: unknown for the new one (NaN). Positions in the robot base
  frame do not change, so compensation is the same in the base frame and
  uses the new tracker frame with ``--frame tracker``;
- hybrid: its geometric part as above, and its kernel residual (fitted in the
  old tracker frame) turned by R (``HybridModel.residual_rotation``);
- auto: its fitted model as above;
- nominal: its rotation and translation; mlssvr: its coefficients and bias.

Poses: at least ``MIN_POSES`` (4: 12 coordinates for the 6 parameters of a
rigid transform, 6 left to judge the fit), spread so that the rotation is
determined. Points on a line leave the rotation about that line free; the
RMS spread of the predicted points across their main direction (the second
singular value of the centred cloud over sqrt(N)) must be at least
``MIN_CROSS_SPREAD_M`` (20 mm) and ``MIN_CROSS_RATIO`` (10 %) of the spread
along it. Points in a plane determine the rotation and are accepted.

Accuracy: the fitted frame carries its own error, about 2 / N of the residual
variance at N poses (6 parameters from 3 N coordinates): the registered
model predicts the new session about sqrt(1 + 2 / N) x less accurately than
its held-out error in the old one (1.15 x at 6 poses, 1.1 x at 10), more
where the model is worse at the registration poses (the edges of the work
volume). On simulated sessions (tests/unit/calibrate/test_registration.py)
6 well-spread poses gave 1.1-1.3 x, 12 gave 1.0-1.2 x.

Check: the residual per coordinate, sqrt(sum |r|^2 / (3 N - 6)) (the 6
fitted parameters taken out), is compared with the model's own fit residual
per axis (``sigma_m`` of the geometric part; for a hybrid that of its
geometric part, an upper bound of its own). Beyond ``WARN_RATIO`` times
it, the robot, the tool or the mounting changed, not only the tracker: a
warning says to recalibrate. Nominal and mlssvr models store no residual:
their session residuals are reported unjudged.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from calib_lib.calibrate.models.base import predict_samples
from calib_lib.errors import DatasetError
from calib_lib.io import StaticSamples
from calib_lib.robot.geometry import kabsch, matrix_rotation_vector

MIN_POSES = 4
MIN_CROSS_SPREAD_M = 0.02  # m, RMS spread across the main direction of the poses
MIN_CROSS_RATIO = 0.1  # of the RMS spread along it
WARN_RATIO = 3.0  # session residual per coordinate / the model's fit residual per axis
RECALIBRATE = "the robot, the tool or the mounting changed: recalibrate"


@dataclass(frozen=True)
class Registration:
    """The change of tracker frame fitted by ``register`` and how well it fits.

    Attributes:
        rotation: R (3, 3), translation: t (3,) m of p_new = R p_old + t.
        residuals_m: (N, 3) measured minus registered prediction per pose (m).
        rows: (N,) the poses' rows in the samples given.
        reference_m: the model's own fit residual per axis (m), NaN when not stored.
        dataset: the samples' file (or "<input>").
    """

    rotation: np.ndarray
    translation: np.ndarray
    residuals_m: np.ndarray
    rows: np.ndarray
    reference_m: float
    dataset: str

    @property
    def distances_um(self) -> np.ndarray:
        """(N,) the 3D residual of each pose in um."""
        return 1e6 * np.linalg.norm(self.residuals_m, axis=1)

    @property
    def sigma_m(self) -> float:
        """Residual per coordinate (m) with the 6 fitted parameters taken out."""
        r = self.residuals_m
        return float(np.sqrt(np.sum(r**2) / (r.size - 6)))

    @property
    def rotation_deg(self) -> float:
        """The angle of R in degrees."""
        return float(np.degrees(np.linalg.norm(matrix_rotation_vector(self.rotation))))

    @property
    def translation_mm(self) -> float:
        """|t| in mm: how far the old tracker frame's origin moved."""
        return float(1e3 * np.linalg.norm(self.translation))

    @property
    def inflation(self) -> float:
        """sqrt(1 + 2 / N): the expected growth of the model's error from the frame's own."""
        return float(np.sqrt(1.0 + 2.0 / len(self.residuals_m)))

    @property
    def ratio(self) -> float:
        """sigma_m over the model's fit residual (NaN when the model stores none)."""
        return self.sigma_m / self.reference_m if self.reference_m > 0 else float("nan")

    def warnings(self) -> list[str]:
        """One line when the session's residuals exceed WARN_RATIO x the model's own."""
        return [
            f"warning: {line}"
            for line in residual_warning(self.dataset, self.sigma_m, self.reference_m)
        ]

    def summary_lines(self) -> list[str]:
        """The residuals (mean, max, the largest poses') and the change of frame."""
        d = self.distances_um
        worst = np.argsort(d)[::-1][:5]
        judged = (
            f"{self.ratio:.2f} x the model's own fit residual"
            if np.isfinite(self.ratio)
            else "the model stores no fit residual to judge it by"
        )
        return [
            f"registered to {len(d)} poses of {self.dataset}: 3D residual mean {d.mean():.1f} "
            f"um, max {d.max():.1f} um; {1e6 * self.sigma_m:.1f} um per coordinate ({judged})",
            "largest residuals (row: um): "
            + ", ".join(f"{self.rows[i]}: {d[i]:.1f}" for i in worst),
            f"tracker frame changed by a rotation of {self.rotation_deg:.4f} deg and a "
            f"translation of {self.translation_mm:.3f} mm",
            f"the frame's own error from {len(d)} poses: expect about {self.inflation:.2f} x "
            "the model's held-out error in this session (more poses, spread across the work "
            "volume, shrink it)",
        ]

    def to_dict(self) -> dict:
        """The registration for the model file (lengths in m, residuals in um)."""
        return {
            "dataset": self.dataset,
            "rotation": self.rotation.tolist(),
            "translation_m": self.translation.tolist(),
            "rotation_deg": self.rotation_deg,
            "translation_mm": self.translation_mm,
            "rows": self.rows.tolist(),
            "residuals_um": self.distances_um.round(3).tolist(),
            "sigma_um": 1e6 * self.sigma_m,
            "reference_sigma_um": None if np.isnan(self.reference_m) else 1e6 * self.reference_m,
        }


def residual_warning(dataset: str, sigma_m: float, reference_m: float) -> list[str]:
    """One line when a session's registration residual per coordinate (m) exceeds WARN_RATIO
    x the model's own fit residual per axis (m; NaN: not stored, no line)."""
    ratio = sigma_m / reference_m if reference_m > 0 else float("nan")
    if not ratio > WARN_RATIO:
        return []
    return [
        f"{dataset}: the registered poses' residual ({1e6 * sigma_m:.1f} um per coordinate) "
        f"is {ratio:.1f} x the model's own fit residual ({1e6 * reference_m:.1f} um): "
        f"{RECALIBRATE}"
    ]


def stored_warning(entry: dict | None) -> list[str]:
    """``residual_warning`` of a model file's ``registration`` entry (``to_dict``; None for a
    model that was not registered: no line)."""
    if not entry or entry.get("reference_sigma_um") is None:
        return []
    return residual_warning(
        entry["dataset"], 1e-6 * entry["sigma_um"], 1e-6 * entry["reference_sigma_um"]
    )


def register(model, samples: StaticSamples, rows=None):
    """(model in the samples' tracker frame, Registration): only the frame is fitted.

    Args:
        model: a fitted model of any method (``calib_lib.calibrate.models``).
        samples: static samples measured in the new session (q rad, xyz m),
            at their own conditions (temperature, time) for a model with terms.
        rows: the samples' rows in their file, for the report (default 0..N-1).

    Raises:
        DatasetError naming the samples' file: fewer than MIN_POSES poses, a
        joint count other than the model's, or poses not spread to fix the rotation.
    """
    name = str(samples.path) if samples.path is not None else "<input>"
    if len(samples) < MIN_POSES:
        raise DatasetError(
            samples.path,
            f"a re-registration needs at least {MIN_POSES} static poses, got {len(samples)}",
        )
    if samples.q.shape[1] != model.robot.n_joints:
        raise DatasetError(
            samples.path,
            f"{samples.q.shape[1]} joints, the model's robot {model.robot.name!r} has "
            f"{model.robot.n_joints}",
        )
    predicted = predict_samples(model, samples)
    _check_spread(predicted, samples.path)
    rotation, translation = kabsch(predicted, samples.xyz)
    registered = apply(model, rotation, translation)
    residuals = samples.xyz - predict_samples(registered, samples)
    rows = np.arange(len(samples)) if rows is None else np.asarray(rows)
    return registered, Registration(rotation, translation, residuals, rows, _reference(model), name)


def _check_spread(points: np.ndarray, path) -> None:
    """DatasetError when the points (N, 3) m leave the rotation undetermined (module doc)."""
    spread = np.linalg.svd(points - points.mean(axis=0), compute_uv=False) / np.sqrt(len(points))
    if spread[1] < max(MIN_CROSS_SPREAD_M, MIN_CROSS_RATIO * spread[0]):
        raise DatasetError(
            path,
            f"the poses lie (nearly) on a line (RMS spread {1e3 * spread[0]:.1f} mm along it, "
            f"{1e3 * spread[1]:.1f} mm across): the rotation of a re-registration is not "
            f"determined; measure poses spread across the work volume (at least "
            f"{1e3 * MIN_CROSS_SPREAD_M:.0f} mm and {MIN_CROSS_RATIO:.0%} of the main spread)",
        )


def _reference(model) -> float:
    """The model's own fit residual per axis (m): its geometric part's sigma_m, else NaN."""
    geometric = getattr(model, "geometric", model)
    return float(getattr(geometric, "sigma_m", np.nan))


def apply(model, rotation, translation):
    """The model followed by p -> R p + t, as a model of the same method (module doc)."""
    rotation = np.asarray(rotation, dtype=float)
    translation = np.asarray(translation, dtype=float)
    if model.method == "geometric":
        return _geometric(model, rotation, translation)
    if model.method == "hybrid":
        turned = rotation if model.residual_rotation is None else rotation @ model.residual_rotation
        geometric = _geometric(model.geometric, rotation, translation)
        return replace(model, geometric=geometric, residual_rotation=turned)
    if model.method == "auto":
        return replace(model, model=apply(model.model, rotation, translation))
    if model.method == "nominal":
        return replace(
            model,
            rotation=rotation @ model.rotation,
            translation=rotation @ model.translation + translation,
        )
    if model.method == "mlssvr":
        return replace(
            model, coef=model.coef @ rotation.T, bias=model.bias @ rotation.T + translation
        )
    raise ValueError(f"apply: no re-registration for a {model.method} model")


def _geometric(model, rotation, translation):
    """A GeometricModel followed by p -> R p + t: its base (and drift) turned."""
    structure = model.measurement
    parts = structure.split(model.values)
    start = structure.n_chain
    values = model.values.copy()
    values[start : start + 3] = 0.0  # on the new reference rotation R R_base
    values[start + 3 : start + 6] = rotation @ parts.translation + translation
    if model.terms.drift:
        drift = structure.blocks()["drift"]
        rates = values[drift].reshape(2, 3)  # rotation rate rad/h, translation rate m/h
        values[drift] = (rates @ rotation.T).ravel()
    errors = model.std_errors.copy()
    errors[start : start + 6] = np.nan
    return replace(
        model,
        measurement=replace(structure, rotation0=rotation @ parts.rotation),
        values=values,
        std_errors=errors,
    )
