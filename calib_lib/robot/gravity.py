"""Gravity torques of a serial arm from a lumped-mass model (N m), and the joints they bend.

Shared physics of the simulator (the true robot's joint compliance) and of
the calibration models (compliance parameters). The base stands upright:
gravity acts along -z of the robot's base frame. The gravity potential is
U = g sum m z over point masses and the torque on the joints is tau = -dU/dq.
Two models:

- a UR-type arm (``chain_ik.is_ur_type``): the UR lumped masses, the upper
  arm at the middle of a2, the forearm at the middle of a3, the wrist (links
  4-6 and the payload) at the wrist-1 centre, so z_elbow = d1 + a2
  sin(theta2), z_wrist = z_elbow + a3 sin(theta2 + theta3); only joints 2 and
  3 carry torque (joint 1 is vertical; the wrist is a point mass). Masses:
  ``LINK_MASS`` (UR5 published dynamics, the 170 g reflector) unless the
  robot states its own (links 2, 3 and 4 + 5 + 6 + payload);
- any other chain: one point mass per link i at the middle of the origins of
  DH frames i-1 and i, and the payload at the tool point; for a mass point
  p beyond joint j, dz/dq_j = (z_{j-1} x (p - o_{j-1}))_z with the axis
  z_{j-1} and origin o_{j-1} of DH frame j-1 in the base frame (exact).
  Masses: the robot's ``link_masses_kg`` and ``payload_kg`` where stated
  (the Panda's are published, ``arms.PANDA_LINK_MASSES_KG``), otherwise
  ``DEFAULT_KG_PER_M`` per metre of link length sqrt(a_i^2 + d_i^2) and a
  payload of ``DEFAULT_PAYLOAD_KG``.

``compliance_joints`` names the joints that get a compliance parameter and
that the simulator deflects: 2 and 3 of a UR-type arm; of another chain the
joints whose RMS gravity torque over ``SAMPLE_SIZE`` configurations within
the joint limits is at least ``COMPLIANCE_FRACTION`` of the largest (the
Panda: joints 2, 3, 4 at 1, 0.36, 0.33 of the largest, the others at most
0.04; the IRB 140: 2, 3). ``model_description`` says in words which model a
robot gets (reports, parameters.json, truth files).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from calib_lib.robot import chain_ik, ik
from calib_lib.robot.robots import Robot

#: default payload (kg) at the tool point: the 170 g tracker reflector
DEFAULT_PAYLOAD_KG = 0.170
_UR5_WRIST_KG = 1.219 + 1.219 + 0.1879  # links 4-6
#: UR5 link masses (kg) of the published dynamics: upper arm, forearm; the
#: wrist (links 4-6) plus the 170 g reflector lumped at the wrist centre
LINK_MASS = {"upper_arm": 8.393, "forearm": 2.275, "wrist": _UR5_WRIST_KG + DEFAULT_PAYLOAD_KG}
GRAVITY = 9.80665
#: default rule of a chain without stated masses: kg per metre of link length, about a
#: UR5's upper arm (8.4 kg over 0.425 m); a rough figure, so the fitted compliance is
#: only as physical as this guess (state the masses in the robot file for more)
DEFAULT_KG_PER_M = 20.0
#: joints whose RMS gravity torque is at least this fraction of the largest get a compliance
COMPLIANCE_FRACTION = 0.2
#: configurations (points 1.. of the Halton sequence: deterministic) of that RMS
SAMPLE_SIZE = 512
#: below this RMS torque (N m) no joint is loaded (every axis vertical): no compliance
MIN_RMS_TORQUE_NM = 1e-6
UR_COMPLIANCE_JOINTS = (2, 3)
_PRIMES = (2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37)  # Halton bases, one per joint


def gravity_torque(robot: Robot, q) -> np.ndarray:
    """Gravity torques (N, n) in N m on the joints of joint angles q (N, n) or (n,) rad."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if chain_ik.is_ur_type(robot):
        return _ur_torque(robot, q, masses(robot))
    return _chain_torque(robot, q)


def masses(robot: Robot) -> dict[str, float]:
    """The model's masses (kg) by name: of a UR-type arm upper_arm, forearm, wrist
    (``LINK_MASS`` unless the robot states its own); otherwise link_1..link_n, payload
    (``point_masses``)."""
    if not chain_ik.is_ur_type(robot):
        values = point_masses(robot).tolist()
        return {f"link_{i}": m for i, m in enumerate(values[:-1], start=1)} | {
            "payload": values[-1]
        }
    if robot.link_masses_kg is None and robot.payload_kg is None:
        return LINK_MASS
    links = robot.link_masses_kg
    payload = DEFAULT_PAYLOAD_KG if robot.payload_kg is None else robot.payload_kg
    if links is None:
        return LINK_MASS | {"wrist": _UR5_WRIST_KG + payload}
    return {"upper_arm": links[1], "forearm": links[2], "wrist": sum(links[3:]) + payload}


def _ur_torque(robot: Robot, q: np.ndarray, mass: dict) -> np.ndarray:
    """The UR lumped-mass torques (module docstring), nonzero for joints 2 and 3."""
    out = np.zeros_like(q)
    a2, a3 = robot.a[1], robot.a[2]
    th2 = q[:, 1] + robot.theta_offset[1]
    th23 = th2 + q[:, 2] + robot.theta_offset[2]
    m2, m3, mw = mass["upper_arm"], mass["forearm"], mass["wrist"]
    du3 = GRAVITY * (0.5 * m3 + mw) * a3 * np.cos(th23)
    du2 = GRAVITY * (0.5 * m2 + m3 + mw) * a2 * np.cos(th2) + du3
    out[:, 1] = -du2
    out[:, 2] = -du3
    return out


def point_masses(robot: Robot) -> np.ndarray:
    """Masses (n + 1,) kg of the generic model: links 1..n, then the payload."""
    if robot.link_masses_kg is not None:
        links = np.array(robot.link_masses_kg)
    else:
        links = DEFAULT_KG_PER_M * np.hypot(robot.a, robot.d)
    payload = DEFAULT_PAYLOAD_KG if robot.payload_kg is None else robot.payload_kg
    return np.append(links, payload)


def frames(robot: Robot, q: np.ndarray) -> np.ndarray:
    """DH frames 0..n (N, n + 1, 4, 4) in the base frame (m) at joint angles q (N, n) rad."""
    out = np.empty((len(q), robot.n_joints + 1, 4, 4))
    out[:, 0] = robot.base_matrix()
    for i in range(robot.n_joints):
        link = ik.dh_link(q[:, i] + robot.theta_offset[i], robot.d[i], robot.a[i], robot.alpha[i])
        out[:, i + 1] = out[:, i] @ link
    return out


def mass_positions(robot: Robot, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(positions (N, n + 1, 3) m of the generic model's mass points, ``frames``)."""
    chain = frames(robot, q)
    origins = chain[:, :, :3, 3]
    tool = chain[:, -1, :3, :3] @ np.array(robot.tool) + origins[:, -1]
    middles = 0.5 * (origins[:, :-1] + origins[:, 1:])
    return np.concatenate([middles, tool[:, None]], axis=1), chain


def _chain_torque(robot: Robot, q: np.ndarray) -> np.ndarray:
    """tau_j = -g sum_i m_i dz_i/dq_j over the mass points i beyond joint j (point i < j
    sits on a link before joint j)."""
    masses = point_masses(robot)
    points, chain = mass_positions(robot, q)
    out = np.empty_like(q)
    for j in range(robot.n_joints):  # joint j + 1 turns about z of frame j, through its origin
        axis, origin = chain[:, j, :3, 2], chain[:, j, :3, 3]
        arm = points[:, j:] - origin[:, None]
        dz = axis[:, None, 0] * arm[..., 1] - axis[:, None, 1] * arm[..., 0]
        out[:, j] = -GRAVITY * dz @ masses[j:]
    return out


def halton(size: int, dims: int) -> np.ndarray:
    """Points 1..size (size, dims) in [0, 1) of the Halton sequence (radical inverses in the
    first dims primes)."""
    out = np.zeros((size, dims))
    for k, base in enumerate(_PRIMES[:dims]):
        index, scale = np.arange(1, size + 1), 1.0
        while index.any():
            scale /= base
            out[:, k] += scale * (index % base)
            index //= base
    return out


def sample_configurations(robot: Robot) -> np.ndarray:
    """``SAMPLE_SIZE`` joint angles (N, n) rad within the limits, each within [-pi, pi]."""
    lower, upper = robot.limit_arrays()
    low, high = np.maximum(lower, -np.pi), np.minimum(upper, np.pi)
    return low + halton(SAMPLE_SIZE, robot.n_joints) * (high - low)


@lru_cache(maxsize=64)
def compliance_joints(robot: Robot) -> tuple[int, ...]:
    """The joints (from 1) that get a compliance: 2 and 3 of a UR-type arm; otherwise those
    whose RMS gravity torque over ``sample_configurations`` is at least
    ``COMPLIANCE_FRACTION`` of the largest (none when none reaches ``MIN_RMS_TORQUE_NM``)."""
    if chain_ik.is_ur_type(robot):
        return UR_COMPLIANCE_JOINTS
    rms = np.sqrt(np.mean(gravity_torque(robot, sample_configurations(robot)) ** 2, axis=0))
    if rms.max() < MIN_RMS_TORQUE_NM:
        return ()
    return tuple(int(j) + 1 for j in np.flatnonzero(rms >= COMPLIANCE_FRACTION * rms.max()))


def compliance_torque(robot: Robot, q) -> np.ndarray:
    """Gravity torques (N, k) N m of the ``compliance_joints`` at joint angles q (N, n) rad."""
    columns = [j - 1 for j in compliance_joints(robot)]
    return gravity_torque(robot, q)[:, columns]


def deflection(robot: Robot, q, compliances) -> np.ndarray:
    """Joint deflections (N, n) rad: c_j tau_j on the ``compliance_joints``, 0 elsewhere.

    compliances: (k,) rad/(N m), one per compliance joint, or one value for all.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    out = np.zeros_like(q)
    columns = [j - 1 for j in compliance_joints(robot)]
    out[:, columns] = compliance_torque(robot, q) * compliances
    return out


def model_description(robot: Robot) -> str:
    """The gravity model of the robot in one line (for reports and truth files)."""
    joints = ", ".join(map(str, compliance_joints(robot))) or "none"
    if chain_ik.is_ur_type(robot):
        mass = masses(robot)
        stated = "stated" if mass is not LINK_MASS else "UR5 published, 170 g reflector"
        if mass is LINK_MASS and robot.name not in ("ur5", "ur5-paper"):  # said as not its own
            stated = f"a UR5's published, 170 g reflector: none stated for this {robot.name}"
        return (
            f"UR lumped masses ({stated}): upper arm {mass['upper_arm']:.3f} kg, forearm "
            f"{mass['forearm']:.3f} kg, wrist and payload {mass['wrist']:.3f} kg; "
            f"compliance joints {joints}"
        )
    rule = (
        "stated link masses"
        if robot.link_masses_kg is not None
        else f"default {DEFAULT_KG_PER_M:g} kg per m of link length"
    )
    points = point_masses(robot)
    return (
        f"point masses at the link middles ({rule}; {', '.join(f'{m:.3g}' for m in points[:-1])}"
        f" kg) and a {points[-1]:.3g} kg payload at the tool point; compliance joints {joints}"
    )
