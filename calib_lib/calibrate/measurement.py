"""The measurement model of a geometric calibration: tracker positions from joints.

For joint angles q (N, n) rad of an n-joint arm and a full parameter vector x (see
``names``)::

    p_tracker = R(w) B fk_params(q + C tau(q), chain) + t,    R(w) = exp([w]x) R0

(B: the robot's base transform, DH frame 0 in its base frame, identity for
most arms; ``kinematics.base_points``)

- ``chain``: the 5 n + 3 parameters of the parametric chain of
  ``calib_lib.robot.kinematics`` (theta, d, a, alpha, Hayati's beta per joint, then
  the tool point t_x, t_y, t_z in the flange frame; 33 for a 6-joint arm);
- ``base_rx, base_ry, base_rz`` (rad): a rotation vector w applied on the
  left of a reference rotation R0 (the Kabsch registration of the nominal FK,
  so that w stays small and the parameterisation regular);
  ``base_x, base_y, base_z`` (m): the translation t; together the robot-base
  to tracker transform;
- optionally ``c{j}`` (rad per N m, ``terms.compliance_names``): joint compliances
  (1 / stiffness) of the joints j of ``gravity.compliance_joints`` (2 and 3 of
  a UR-type arm) under the gravity torque tau of ``calib_lib.robot.gravity``
  (C is diagonal, c_j on those joints and 0 elsewhere);
- optionally the error terms of ``calib_lib.calibrate.terms``, in this
  order: joint-periodic errors h (rad) added to the joint angles with the
  deflection, a thermal coefficient kappa (1/K) scaling the base-frame
  position by 1 + kappa (T - T_ref), and a base drift (rad/h, m/h)::

    q_arm = q + C tau(q) + sum_jk (a_jk sin(k q_j) + b_jk cos(k q_j)) e_j
    p_tracker = exp([r dt]x) R (1 + kappa dT) B fk_params(q_arm, chain) + t + v dt

  with dT = T - T_ref (K) and dt = (time - t_ref) / 3600 (h) per sample;
  without a given temperature or time, dT = dt = 0 (the reference
  conditions).
- with a 6-DoF probe, ``probe_rx, probe_ry, probe_rz`` (rad): the rotation
  vector of the probe-to-flange rotation on its reference rotation (the
  orientation model of ``calib_lib.calibrate.orientation``; positions do not
  depend on it).

The Jacobian is analytic: the chain part composes
``kinematics.jacobian_params`` with R; the rotation vector uses the left
Jacobian of SO(3), exact at any w; the compliance and joint-periodic columns
are the chain's theta column (d p / d q_j) times tau_j or sin / cos(k q_j)
(``MeasurementModel.fill_joint_terms``, which the orientation model shares);
no Python loop over poses.

A ``MeasurementModel`` is the structure of a model (robot, R0, terms,
reference conditions, P0); a fitted geometric model holds one beside its
fitted vector x (``models.geometric``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from calib_lib.calibrate import terms
from calib_lib.calibrate.terms import NO_TERMS, Terms
from calib_lib.robot import gravity, kinematics
from calib_lib.robot.geometry import (
    kabsch,
    left_jacobian,
    left_jacobians,
    rotation_vector_matrices,
    rotation_vector_matrix,
    skew,
)
from calib_lib.robot.robots import Robot
from calib_lib.robot.structure import parallel_next

BASE_NAMES = ("base_rx", "base_ry", "base_rz", "base_x", "base_y", "base_z")
PROBE_NAMES = ("probe_rx", "probe_ry", "probe_rz")
PER_JOINT = len(kinematics.JOINT_PARAMS)  # theta, d, a, alpha, beta


def chain_size(n_joints: int) -> int:
    """Parameters of the parametric chain of an n-joint arm: 5 per joint, then the tool point."""
    return PER_JOINT * n_joints + 3


def names(robot: Robot, chosen: Terms = NO_TERMS, probe: bool = False) -> list[str]:
    """Names of the full parameter vector of the robot: chain, base transform, then the
    terms' blocks (the probe rotation last)."""
    chain = kinematics.param_names(robot.n_joints)
    return chain + list(BASE_NAMES) + chosen.names(robot) + list(PROBE_NAMES) * probe


def is_angle(name: str) -> bool:
    """Whether a parameter is an angle (rad) rather than a length (m) or a compliance."""
    return name.startswith(("theta", "alpha", "beta", "base_r", "h", "probe_r"))


def unit(name: str) -> str:
    """The unit of a parameter's value."""
    if terms.is_compliance(name):
        return "rad/(N m)"
    if name in terms.THERMAL_NAMES:
        return "1/K"
    if name in terms.DRIFT_NAMES:
        return "rad/h" if name.startswith("drift_r") else "m/h"
    return "rad" if is_angle(name) else "m"


def priority(robot: Robot, chosen: Terms = NO_TERMS, probe: bool = False) -> list[str]:
    """Parameters in the order in which the identifiable set is chosen.

    First the base transform and the tool point (and the probe rotation), then per joint, in chain
    order, the parameters of a minimal chain: theta, d, a, alpha when the next
    axis is not parallel (standard DH), theta, a, alpha, beta when it is
    (Hayati); then the redundant-by-structure ones (beta of non-parallel
    joints, d of parallel ones); the terms' parameters last (``Terms.names``).
    A parameter is kept when it adds a direction that the ones before it do
    not span, so with a UR5 and position data theta1, d1 (the base transform
    absorbs them) and the joint-6 terms (the tool point absorbs them) are the
    first to go; the joint-periodic terms come after the compliances, so a
    first harmonic that the geometry already explains is the one fixed.
    """
    first, later = [], []
    for i, parallel in enumerate(parallel_next(robot.alpha), start=1):
        if parallel:
            first += [f"theta{i}", f"a{i}", f"alpha{i}", f"beta{i}"]
            later.append(f"d{i}")
        else:
            first += [f"theta{i}", f"d{i}", f"a{i}", f"alpha{i}"]
            later.append(f"beta{i}")
    head = list(BASE_NAMES) + ["t_x", "t_y", "t_z"] + list(PROBE_NAMES) * probe
    return head + first + later + chosen.names(robot)


class Parts(NamedTuple):
    """The blocks of a parameter vector x that every prediction uses."""

    chain: np.ndarray  # (5 n + 3,) the parametric chain (rad, m)
    rotation: np.ndarray  # (3, 3) R = exp([w]x) R0
    translation: np.ndarray  # (3,) t in m
    compliances: np.ndarray  # (k,) rad/(N m) of the compliance joints, zeros without the term


@dataclass(frozen=True, eq=False)
class MeasurementModel:
    """p_tracker(q; x) of the module docstring for one robot structure.

    Attributes:
        robot: the nominal robot (structure, gravity model of the compliance).
        rotation0: reference rotation R0 (3, 3) of the base transform.
        terms: the error terms whose parameters x has (``Terms.names``; its
            kernel flag plays no part here).
        reference_temperature: T_ref (deg C) of the thermal term.
        reference_time: t_ref (s) of the drift term.
        probe_rotation0: reference rotation P0 (3, 3) of a 6-DoF probe's
            rotation (x then ends with probe_rx, probe_ry, probe_rz), or None.
    """

    robot: Robot
    rotation0: np.ndarray
    terms: Terms = NO_TERMS
    reference_temperature: float = 0.0
    reference_time: float = 0.0
    probe_rotation0: np.ndarray | None = None

    @property
    def names(self) -> list[str]:
        return names(self.robot, self.terms, self.probe_rotation0 is not None)

    @property
    def n_chain(self) -> int:
        """Parameters of the parametric chain, the first block of x."""
        return chain_size(self.robot.n_joints)

    def blocks(self) -> dict[str, slice]:
        """Slices of x per block: chain, base, compliance, harmonics, thermal, drift, probe."""
        chosen = self.terms
        sizes = {
            "chain": self.n_chain,
            "base": 6,
            "compliance": len(terms.compliance_names(self.robot)) * chosen.compliance,
            "harmonics": 2 * len(chosen.harmonics),
            "thermal": len(terms.THERMAL_NAMES) * chosen.temperature,
            "drift": len(terms.DRIFT_NAMES) * chosen.drift,
            "probe": len(PROBE_NAMES) * (self.probe_rotation0 is not None),
        }
        out, start = {}, 0
        for block, size in sizes.items():
            out[block] = slice(start, start + size)
            start += size
        return out

    def initial(self, q, xyz) -> np.ndarray:
        """Start vector: nominal chain, base from R0 (w = 0) and the best translation; terms 0."""
        chain = kinematics.param_vector(self.robot)
        p = kinematics.base_points(self.robot, kinematics.fk_params(q, chain)) @ self.rotation0.T
        x = np.concatenate([chain, np.zeros(3), np.mean(xyz - p, axis=0)])
        return np.concatenate([x, np.zeros(len(self.names) - len(x))])

    @classmethod
    def registered(cls, robot: Robot, q, xyz, **structure) -> MeasurementModel:
        """The model with R0 from the Kabsch registration of the nominal FK to xyz.

        ``structure``: the other fields (terms, their reference conditions).
        """
        rotation, _ = kabsch(kinematics.fk(robot, q), xyz)
        return cls(robot=robot, rotation0=rotation, **structure)

    def split(self, x) -> Parts:
        """The chain, rotation, translation and compliances of a parameter vector x."""
        x = np.asarray(x, dtype=float)
        if x.shape != (len(self.names),):
            raise ValueError(f"x: expected {len(self.names)} parameters, got {x.shape}")
        end = self.n_chain
        rotation = rotation_vector_matrix(x[end : end + 3]) @ self.rotation0
        if self.terms.compliance:
            comp = x[self.blocks()["compliance"]]
        else:
            comp = np.zeros(len(gravity.compliance_joints(self.robot)))
        return Parts(x[:end], rotation, x[end + 3 : end + 6], comp)

    def deflected(self, q, comp) -> np.ndarray:
        """q + C tau(q) (N, n) rad for compliances comp (k,) rad/(N m)."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if not self.terms.compliance:
            return q
        return q + gravity.deflection(self.robot, q, comp)

    def joints(self, q, x, measured=None) -> np.ndarray:
        """The arm's joint angles (N, n) in rad: readings + deflection + joint-periodic errors.

        measured: the fitted model's Domain, which holds the joint-periodic terms it does not
        admit outside its ranges (``terms.harmonic_angles``); None while fitting.
        """
        q = np.atleast_2d(np.asarray(q, dtype=float))
        arm = self.deflected(q, self.split(x).compliances)
        if self.terms.harmonics:
            arm = arm + terms.harmonic_angles(
                q, self.terms.harmonics, np.asarray(x)[self.blocks()["harmonics"]], measured
            )
        return arm

    def conditions(self, n: int, temperature=None, time=None) -> tuple[np.ndarray, np.ndarray]:
        """(dT (n,) K, dt (n,) h) about the references; zeros when not given or not modelled."""
        d_temp = terms.condition(
            temperature if self.terms.temperature else None,
            n,
            "temperature",
            self.reference_temperature,
        )
        d_time = terms.condition(
            time if self.terms.drift else None,
            n,
            "time",
            self.reference_time,
            terms.SECONDS_PER_HOUR,
        )
        return d_temp, d_time

    def growth(self, x, d_temp) -> np.ndarray:
        """(N,) thermal scale 1 + kappa dT of the base-frame positions."""
        if not self.terms.temperature:
            return np.ones(len(d_temp))
        return 1.0 + np.asarray(x)[self.blocks()["thermal"]][0] * d_temp

    def drift_rotations(self, x, d_time) -> np.ndarray:
        """(N, 3, 3) exp([r dt]x) of the base drift (identity without the drift option)."""
        if not self.terms.drift:
            return np.broadcast_to(np.eye(3), (len(d_time), 3, 3))
        rate = np.asarray(x)[self.blocks()["drift"]][:3]
        return rotation_vector_matrices(rate * d_time[:, None])

    def base_positions(self, q, x, temperature=None, measured=None) -> np.ndarray:
        """Tool positions (N, 3) in the robot base frame (m), at T_ref without a temperature;
        measured: the fitted model's Domain (``joints``)."""
        p = kinematics.fk_params(self.joints(q, x, measured), self.split(x).chain)
        p = kinematics.base_points(self.robot, p)
        d_temp, _ = self.conditions(len(p), temperature)
        return p * self.growth(x, d_temp)[:, None]

    def predict(self, q, x, temperature=None, time=None, measured=None) -> np.ndarray:
        """Tool positions (N, 3) in the tracker frame (m) at the samples' temperature and time;
        measured: the fitted model's Domain (``joints``)."""
        parts = self.split(x)
        base = self.base_positions(q, x, temperature, measured)
        _, d_time = self.conditions(len(base), temperature, time)
        p = np.einsum("nij,nj->ni", self.drift_rotations(x, d_time), base @ parts.rotation.T)
        if self.terms.drift:
            p = p + np.asarray(x)[self.blocks()["drift"]][3:] * d_time[:, None]
        return p + parts.translation

    def jacobian(self, q, x, temperature=None, time=None) -> np.ndarray:
        """d predict / d x, (N, 3, P) in m per unit of each parameter."""
        x = np.asarray(x, dtype=float)
        parts = self.split(x)
        chain, rotation = parts.chain, parts.rotation
        blocks = self.blocks()
        q = np.atleast_2d(np.asarray(q, dtype=float))
        q_act = self.joints(q, x)
        d_temp, d_time = self.conditions(len(q), temperature, time)
        scale = self.growth(x, d_temp)
        drift = self.drift_rotations(x, d_time)
        total = drift @ rotation  # (N, 3, 3)
        chain_jac = kinematics.jacobian_params(q_act, chain)  # (N, 3, 5 n + 3)
        chain_jac = kinematics.base_turned(self.robot, chain_jac)
        fk = kinematics.base_points(self.robot, kinematics.fk_params(q_act, chain))
        rotated = (fk * scale[:, None]) @ rotation.T  # R p_base, before the drift
        out = np.zeros((len(q), 3, len(self.names)))
        end = self.n_chain
        out[:, :, :end] = np.einsum("nij,njk->nik", total, chain_jac) * scale[:, None, None]
        jl = left_jacobian(x[end : end + 3])
        out[:, :, end : end + 3] = drift @ (-skew(rotated) @ jl)
        out[:, :, end + 3 : end + 6] = np.eye(3)
        self.fill_joint_terms(out, q)
        if self.terms.temperature:
            out[:, :, blocks["thermal"]] = (np.einsum("nij,nj->ni", total, fk) * d_temp[:, None])[
                :, :, None
            ]
        if self.terms.drift:
            drifted = np.einsum("nij,nj->ni", drift, rotated)
            rate = x[blocks["drift"]][:3]
            jr = -skew(drifted) @ left_jacobians(rate * d_time[:, None])
            start = blocks["drift"].start
            out[:, :, start : start + 3] = jr * d_time[:, None, None]
            out[:, :, start + 3 : start + 6] = np.eye(3) * d_time[:, None, None]
        return out

    def joint_columns(self, jac) -> np.ndarray:
        """d p / d q (N, 3, n) in m/rad from a ``jacobian``: the theta column of each joint."""
        return jac[:, :, [PER_JOINT * j for j in range(self.robot.n_joints)]]

    def fill_joint_terms(self, jac, q) -> None:
        """Write the compliance and joint-periodic columns of a Jacobian jac (N, 3, P).

        Both terms act through the arm's joint angles, so their columns are the
        chain's theta columns (d / d q_j of the quantity, ``joint_columns``)
        times d q_j / d parameter: the gravity torque tau_j for c_j, and
        sin(k q_j), cos(k q_j) for a joint-periodic pair (``terms.harmonic_columns``).
        q: (N, n) joint readings in rad. The position and the orientation
        Jacobians share it.
        """
        per_joint = self.joint_columns(jac)
        blocks = self.blocks()
        if self.terms.compliance:
            columns = [j - 1 for j in gravity.compliance_joints(self.robot)]
            tau = gravity.compliance_torque(self.robot, q)
            jac[:, :, blocks["compliance"]] = per_joint[:, :, columns] * tau[:, None, :]
        if self.terms.harmonics:
            columns = terms.harmonic_columns(per_joint, q, self.terms.harmonics)
            jac[:, :, blocks["harmonics"]] = columns

    def scales(self) -> np.ndarray:
        """Typical sizes of each parameter's error, for least_squares' x_scale.

        1e-4 rad for angles and 1e-4 m for lengths (0.1 mrad, 0.1 mm), 1e-6
        rad/(N m) for compliances (a stiffness of 1e6 N m/rad), 1e-5 rad for
        joint-periodic amplitudes, 1e-5 /K for kappa (10 ppm/K), 1e-5 rad/h
        and 1e-5 m/h for the drift rates.
        """
        special = dict.fromkeys(terms.compliance_names(self.robot), 1e-6)
        special |= dict.fromkeys(terms.harmonic_names(self.terms.harmonics), 1e-5)
        special |= dict.fromkeys((*terms.THERMAL_NAMES, *terms.DRIFT_NAMES), 1e-5)
        return np.array([special.get(n, 1e-4) for n in self.names])
