"""The orientation measurement of a 6-DoF probe (Leica T-Mac, T-Frame) on the flange.

A 6-DoF probe gives, beside its position, the rotation R_meas of its own
frame in the tracker frame (``StaticSamples.channels.orientation``, unit
quaternions). The model of ``calib_lib.calibrate.measurement`` predicts it as

    R_pred = D(t) R(w) R_flange(q_arm; chain) R_probe,   R_probe = exp([v]x) P0

with R(w) the base rotation of the position model, D(t) its drift rotation
at the sample's time (identity without the drift term), q_arm the arm's
joints (readings + compliance deflection + joint-periodic errors,
``MeasurementModel.joints``), R_flange the flange
rotation of the parametric chain (``kinematics.flange_rotation_params``) and
R_probe the fixed probe-to-flange rotation: a rotation vector v =
(``probe_rx``, ``probe_ry``, ``probe_rz``, rad, in the flange frame) on a
reference rotation P0 found before the fit by aligning the nominal flange
rotations to the measured ones (``probe_reference``), so that v stays small.

The residual of a sample is the rotation vector of R_pred' R_meas (rad, in
the probe frame; zero when prediction and measurement agree). Its Jacobian
is analytic: a parameter change that turns R_pred by exp([dphi]x) on the
left (dphi in the tracker frame) changes the residual by
-J_l(r)^-1 R_pred' dphi, J_l the left Jacobian of SO(3); dphi comes from
the chain's rotation axes (``kinematics.rotation_jacobian_params``), the
left Jacobian of the base, drift and probe rotation vectors, and, for the
terms that act through the joint angles (compliances, joint-periodic
errors), the joint axes times d q_arm / d parameter
(``MeasurementModel.fill_joint_terms``, shared with the position
Jacobian). Lengths, the tool
point, the thermal growth and the base translation do not turn the probe.

Weights: a position residual counts in units of its sample's sigma_pos (m;
per axis x, y, z when the samples carry sigma_xyz), an orientation residual
in units of sigma_rot (rad): the samples' channels where measured (or filled
from dataset.yaml), else ``DEFAULT_SIGMA_POS`` and ``DEFAULT_SIGMA_ROT``.
"""

from __future__ import annotations

import math

import numpy as np

from calib_lib.calibrate.measurement import PROBE_NAMES, MeasurementModel
from calib_lib.io import StaticSamples
from calib_lib.robot import kinematics
from calib_lib.robot.geometry import (
    left_jacobian,
    left_jacobian_inverse,
    left_jacobians,
    quaternion_matrices,
    rotation_vector_matrix,
    rotation_vectors,
)

#: 1-sigma per axis when a dataset states none: 15 um (a laser tracker's
#: position at a few metres, with the repeatability of a UR5's pose) and
#: 0.01 deg (the orientation accuracy of a T-Mac class 6-DoF probe)
DEFAULT_SIGMA_POS = 15e-6
DEFAULT_SIGMA_ROT = math.radians(0.01)


def measured_rotations(samples: StaticSamples) -> np.ndarray | None:
    """Measured probe rotations (N, 3, 3) in the tracker frame, or None without orientation."""
    quaternions = samples.channels.orientation
    return None if quaternions is None else quaternion_matrices(quaternions)


def sigmas(samples: StaticSamples) -> tuple[np.ndarray, np.ndarray]:
    """(sigma_pos (N,) or per axis (N, 3) m, sigma_rot (N,) rad) of the samples, the
    defaults where absent (the per-axis sigma_xyz before sigma_pos)."""
    n = len(samples)
    pos, rot = samples.channels.sigma_pos, samples.channels.sigma_rot
    if samples.channels.sigma_xyz is not None:
        pos = samples.channels.sigma_xyz
    return (
        np.full(n, DEFAULT_SIGMA_POS) if pos is None else np.asarray(pos, dtype=float),
        np.full(n, DEFAULT_SIGMA_ROT) if rot is None else np.asarray(rot, dtype=float),
    )


def _project(matrix) -> np.ndarray:
    """The rotation (3, 3) nearest a matrix in the Frobenius norm (det +1)."""
    u, _, vt = np.linalg.svd(matrix)
    return u @ np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))]) @ vt


def probe_reference(model: MeasurementModel, q, x, measured) -> np.ndarray:
    """P0 (3, 3): the probe rotation that best aligns R(w) R_flange(q) P0 with R_meas.

    The chordal mean of R_flange' R(w)' R_meas over the samples, projected on
    SO(3) (the rotation that minimises the sum of squared Frobenius distances).
    """
    parts = model.split(x)
    flange = kinematics.flange_rotation_params(model.joints(q, x), parts.chain)
    flange = parts.rotation @ kinematics.base_turned(model.robot, flange)
    return _project(np.einsum("nji,njk->ik", flange, measured))


def probe_rotation(model: MeasurementModel, x) -> np.ndarray:
    """R_probe (3, 3) = exp([v]x) P0 of a parameter vector x."""
    start = model.names.index(PROBE_NAMES[0])
    return rotation_vector_matrix(np.asarray(x)[start : start + 3]) @ model.probe_rotation0


def _drift(model: MeasurementModel, q, x, time) -> np.ndarray:
    """D(t) (N, 3, 3): the base drift rotation at the samples' time."""
    _, d_time = model.conditions(len(np.atleast_2d(q)), None, time)
    return model.drift_rotations(x, d_time)


def predict(model: MeasurementModel, q, x, time=None, measured=None) -> np.ndarray:
    """Probe rotations R_pred (N, 3, 3) in the tracker frame; time (N,) s or None; measured:
    the fitted model's Domain (``MeasurementModel.joints``)."""
    parts = model.split(x)
    flange = kinematics.flange_rotation_params(model.joints(q, x, measured), parts.chain)
    flange = kinematics.base_turned(model.robot, flange)
    return _drift(model, q, x, time) @ parts.rotation @ flange @ probe_rotation(model, x)


def residuals(predicted, measured) -> np.ndarray:
    """Rotation vectors (N, 3) rad of R_pred' R_meas (q and -q of a quaternion agree)."""
    return rotation_vectors(np.swapaxes(predicted, -1, -2) @ measured)


def spatial_jacobian(model: MeasurementModel, q, x, time=None) -> np.ndarray:
    """dphi / dx (N, 3, P): the tracker-frame turn of R_pred per unit of each parameter."""
    x = np.asarray(x, dtype=float)
    q = np.atleast_2d(np.asarray(q, dtype=float))
    parts = model.split(x)
    chain, rotation = parts.chain, parts.rotation
    blocks = model.blocks()
    q_act = model.joints(q, x)
    drift = _drift(model, q, x, time)
    flange = kinematics.base_turned(model.robot, kinematics.flange_rotation_params(q_act, chain))
    out = np.zeros((len(q_act), 3, len(model.names)))
    end = model.n_chain
    turns = kinematics.base_turned(model.robot, kinematics.rotation_jacobian_params(q_act, chain))
    out[:, :, :end] = drift @ rotation @ turns
    out[:, :, end : end + 3] = drift @ left_jacobian(x[end : end + 3])
    start = model.names.index(PROBE_NAMES[0])
    out[:, :, start : start + 3] = drift @ rotation @ flange @ left_jacobian(x[start : start + 3])
    model.fill_joint_terms(out, q)  # from the theta columns: dphi / d q_j of each joint
    if model.terms.drift:  # D = exp([r dt]x): turns by J_l(r dt) dt dr
        _, d_time = model.conditions(len(q), None, time)
        rate = x[blocks["drift"]][:3]
        begin = blocks["drift"].start
        out[:, :, begin : begin + 3] = (
            left_jacobians(rate * d_time[:, None]) * d_time[:, None, None]
        )
    return out


def residual_jacobian(model: MeasurementModel, q, x, measured, time=None) -> np.ndarray:
    """d residuals / d x (N, 3, P) rad per unit of each parameter."""
    predicted = predict(model, q, x, time)
    inverse = left_jacobian_inverse(residuals(predicted, measured))
    return -inverse @ np.swapaxes(predicted, -1, -2) @ spatial_jacobian(model, q, x, time)
