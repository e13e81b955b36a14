"""Compensation: joint angles that a calibrated model says reach a target.

``compensate_targets`` solves the problem of a program's targets: for
tool poses (position and commanded orientation) in the robot base frame as
the calibrated model defines it, the joints at which the model puts the tool
point at the target while the tool orientation of its chain is the commanded
one (6 equations, Newton's method from the nominal IK on the branch nearest
a seed), and the pose to command to a controller that uses the nominal
kinematics: the nominal forward kinematics of those joints. A UR-type arm
starts from its analytic IK; where that has no solution (beyond the nominal
reach, e.g. a nearly straight elbow of a longer calibrated arm), and for any
other chain, the start is the numeric IK (``calib_lib.robot.numeric_ik``)
from the seed: of the nominal robot for another chain, of the model itself
where the nominal robot cannot reach the target.

``nominal_joints`` is what the robot does without calibration: the nominal
IK (analytic for a UR-type arm, numeric otherwise) of tool-down poses at
tracker-frame targets mapped into the base frame by a registration.
``calib_lib.evaluate.compensation`` says what a simulated robot whose truth is
known actually reaches with the nominal and the compensated joints.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, fields

import numpy as np
from tqdm import tqdm

from calib_lib.calibrate.model_pose import (
    ORIENTATION_TOL,
    POSITION_TOL,
    asym,
    model_pose,
    newton,
    pose_jacobian,
)
from calib_lib.errors import UsageError
from calib_lib.robot import chain_ik, ik, kinematics, numeric_ik
from calib_lib.robot.geometry import matrix_rotation_vector, rotation_vector_matrix
from calib_lib.robot.robots import Robot
from calib_lib.robot.workspace import HOME_Q

TOOL_DOWN = np.array([math.pi, 0.0, 0.0])  # rad, the commanded rotation vector by default
CHUNK = 10_000  # targets solved at once: about 100 MB of intermediate arrays
#: smallest singular value of the 6 x 6 Jacobian (m/rad on rad/rad) below which a
#: pose is near a singularity: a 1 mm or 1 mrad change of target needs > 50 mrad of joints
SINGULAR = 0.02
JOINT_LIMIT = 2 * math.pi  # rad, the +-2 pi range of every UR joint
MAX_COORDINATE_M = 100.0  # a target coordinate beyond it is a unit mistake, not a pose
#: of a target not reached whose closest approach is a singular pose: the share of the
#: residual along the one direction the arm cannot move there above which the target lies
#: beyond the arm's reach (a straight elbow short of it), not a failure of the solver
BOUNDARY = 0.9
NULL_SHARE = 0.25  # a joint's share of the null direction for it to be named (unit vector)
OK, UNREACHABLE, SINGULARITY, LIMIT = "ok", "unreachable", "near a singularity", "joint limit"
#: the model kinds that compensate (a base frame and a tool orientation); mlssvr has neither
METHODS = ("geometric", "hybrid", "auto", "nominal")
STUCK = "singular"  # not reached from a start at a singularity: no joints, seed it nearer


def nominal_joints(robot: Robot, rotation, translation, targets, q_seed=None) -> np.ndarray:
    """Nominal IK (N, n) rad of tool-down poses at tracker-frame targets, NaN rows where the
    nominal robot has none.

    The targets are mapped into the base frame by p_base = R' (p - t). A
    UR-type arm: the analytic IK nearest the seed (default HOME_Q; ValueError
    for a target out of reach); any other chain: the numeric IK from the seed
    (default ``chain_ik.default_seed``) and from random starts
    (``chain_ik.nearest_numeric``).
    """
    base = (np.atleast_2d(targets) - translation) @ np.asarray(rotation)
    if chain_ik.is_ur_type(robot):
        return ik.ik(robot, ik.tool_down_pose(base), HOME_Q if q_seed is None else q_seed)
    seeds = chain_ik.as_seeds(robot, q_seed, len(base))
    rng = np.random.default_rng(0)
    return chain_ik.nearest_numeric(robot, ik.tool_down_pose(base), seeds, rng)[0]


def base_frame(model) -> tuple[np.ndarray, np.ndarray]:
    """(R, t) of the model's base frame, p_tracker = R p_base + t.

    UsageError for a model without one (mlssvr maps joints to tracker positions).
    """
    if model.method == "nominal":
        return model.rotation, model.translation
    if model.method in ("geometric", "hybrid", "auto"):
        return getattr(model, "geometric", model).base_transform()
    raise UsageError(
        f"compensation needs a {', '.join(METHODS[:-1])} or {METHODS[-1]} model; a "
        f"{model.method} model has no base frame and no tool orientation"
    )


def nearest_rotation_vector(rotation, reference) -> np.ndarray:
    """The rotation vector (3,) rad of ``rotation`` nearest to ``reference`` (3,).

    w and (|w| - 2 pi) w / |w| are the same rotation; near pi a controller
    reads either, and the one nearest the program's own keeps its spelling.
    """
    w = matrix_rotation_vector(rotation)
    angle = np.linalg.norm(w)
    if angle < 1e-12:
        return w
    other = w * (1 - 2 * math.pi / angle)
    return other if np.linalg.norm(other - reference) < np.linalg.norm(w - reference) else w


@dataclass(frozen=True)
class CompensationResult:
    """Compensated joints and poses of N targets (rows in the targets' order).

    Attributes:
        q: (N, n) rad, the joints at which the model reaches the target;
            NaN where unreachable.
        q_nominal: (N, n) rad, the nominal IK of the target (the start); NaN
            where the nominal robot cannot reach it, or not on the seed's
            branch where the model's numeric IK from the seed reaches it
            instead (``_compensate_chunk``).
        positions: (N, 3) m, the position to command in the base frame
            (nominal FK of q); NaN where unreachable.
        rotation_vectors: (N, 3) rad, the orientation to command (nominal FK of q).
        residual_m: (N,) the model's position error at q (at the last
            iterate where Newton's method from the nominal IK failed; NaN
            where unreachable without a nominal IK).
        orientation_residual_rad: (N,) the same for the orientation.
        sigma_min: (N,) smallest singular value of the pose Jacobian at q (m/rad on
            rad/rad); of a ``singular`` target, at the singular pose it started from or
            stopped at; NaN otherwise.
        singular_joints: (N,) the joints that move without moving the tool (to first order)
            where sigma_min is below SINGULAR, e.g. "q4 q6" at a UR wrist
            singularity; "" elsewhere.
        status: (N,) ``ok``, ``unreachable``, ``singular``, ``near a singularity`` or
            ``joint limit`` (docs/compensation.md).
    """

    q: np.ndarray
    q_nominal: np.ndarray
    positions: np.ndarray
    rotation_vectors: np.ndarray
    residual_m: np.ndarray
    orientation_residual_rad: np.ndarray
    sigma_min: np.ndarray
    singular_joints: np.ndarray
    status: np.ndarray


def target_problems(positions, rotation_vectors) -> np.ndarray:
    """Why each target (N, 3) m with a rotation vector (N, 3) rad is no pose, (N,) of str
    ('' where it is one)."""
    positions, vectors = np.atleast_2d(positions), np.atleast_2d(rotation_vectors)
    out = np.full(len(positions), "", dtype=object)
    with np.errstate(invalid="ignore", over="ignore"):
        turn = (np.max(np.abs(vectors), axis=1) > 2 * math.pi) | (
            np.linalg.norm(vectors, axis=1) > 2 * math.pi
        )
        out[turn] = "a rotation vector longer than 2 pi rad (in degrees?)"
        out[np.max(np.abs(positions), axis=1) > MAX_COORDINATE_M] = (
            f"a coordinate beyond {MAX_COORDINATE_M:g} m"
        )
    out[~np.isfinite(np.hstack([positions, vectors])).all(axis=1)] = "not a finite number"
    return out


def _as_targets(targets, rotation_vectors) -> tuple[np.ndarray, np.ndarray]:
    targets = np.atleast_2d(np.asarray(targets, dtype=float))
    if targets.ndim != 2 or targets.shape[1] != 3:
        raise ValueError(f"targets: expected shape (N, 3) in m, got {targets.shape}")
    if rotation_vectors is None:
        rotation_vectors = np.broadcast_to(TOOL_DOWN, targets.shape)
    rotation_vectors = np.atleast_2d(np.asarray(rotation_vectors, dtype=float))
    if rotation_vectors.shape != targets.shape:
        raise ValueError(
            f"rotation_vectors: expected shape {targets.shape}, got {rotation_vectors.shape}"
        )
    problems = target_problems(targets, rotation_vectors)
    if problems.any():
        k = int(np.flatnonzero(problems)[0])
        raise ValueError(f"target {k}: {problems[k]}")
    return targets, rotation_vectors


def to_base_frame(model, positions, rotation_vectors=None):
    """Tracker-frame targets (N, 3) m and rotation vectors (N, 3) rad -> the model's base frame."""
    positions, rotation_vectors = _as_targets(positions, rotation_vectors)
    rotation, translation = base_frame(model)
    turned = [
        matrix_rotation_vector(rotation.T @ rotation_vector_matrix(w)) for w in rotation_vectors
    ]
    return (positions - translation) @ rotation, np.array(turned).reshape(-1, 3)


def compensate_targets(
    model,
    targets,
    rotation_vectors=None,
    q_seed=None,
    joint_limit: float = JOINT_LIMIT,
    progress: bool = False,
) -> CompensationResult:
    """Compensated joints and commanded poses of tool targets in the model's base frame.

    Args:
        model: a geometric, hybrid, auto or nominal model (``METHODS``, ``base_frame``).
        targets: (N, 3) tool positions in m, in the base frame as the model
            defines it (``base_frame``).
        rotation_vectors: (N, 3) commanded tool orientations, UR rotation
            vectors in rad in the same frame (default: tool down, (pi, 0, 0)).
        q_seed: (n,) or (N, n) rad; the IK branch (and turn of each joint)
            nearest to it is used, and where the nominal analytic IK has no
            solution (or for a chain that is not UR-type) the numeric IK
            starts from it (default ``chain_ik.default_seed``: ``HOME_Q`` for a
            UR-type arm, the middle of the joint limits otherwise).
        joint_limit: |q| above it (rad) is the status ``joint limit``.
        progress: a progress bar on stderr when there is more than one chunk.

    The model puts the tool point at the target and the tool orientation is
    the commanded one to POSITION_TOL and ORIENTATION_TOL, or the status says
    why not; unreachable targets get NaN joints and poses, never a nearby pose.
    The targets are solved CHUNK at a time (memory bounded; each target's
    result does not depend on the others).
    """
    targets, rotation_vectors = _as_targets(targets, rotation_vectors)
    n = len(targets)
    seed = chain_ik.as_seeds(model.robot, q_seed, n)
    shown = progress and n > CHUNK
    parts = []
    with tqdm(total=n, desc="compensate", unit="target", file=sys.stderr, disable=not shown) as bar:
        for k in range(0, n, CHUNK):
            part = slice(k, k + CHUNK)
            parts.append(
                _compensate_chunk(
                    model, targets[part], rotation_vectors[part], seed[part], joint_limit
                )
            )
            bar.update(len(parts[-1].q))
    if len(parts) == 1:
        return parts[0]
    return CompensationResult(
        *(np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(CompensationResult))
    )


def _model_ik(model, frame, targets, rotations, seed) -> np.ndarray:
    """The model's own numeric IK (N, n) rad from the seeds (its last iterate where it fails)."""
    return numeric_ik.solve(
        lambda q: model_pose(model, frame, q),
        lambda q: pose_jacobian(model, frame, q),
        targets,
        rotations,
        seed,
    ).q


def _compensate_chunk(model, targets, rotation_vectors, seed, joint_limit) -> CompensationResult:
    """``compensate_targets`` of checked targets (N, 3), vectors (N, 3) and seeds (N, n).

    Where the nominal IK is not on the seed's own branch (``chain_ik.nominal_ik``), the
    model's numeric IK from the seed is tried too, and kept where it reaches
    the target nearer the seed than Newton's method from the nominal IK.
    """
    frame = base_frame(model)
    n = len(targets)
    rotations = np.array([rotation_vector_matrix(w) for w in rotation_vectors]).reshape(n, 3, 3)
    poses = np.zeros((n, 4, 4))
    poses[:, :3, :3], poses[:, :3, 3], poses[:, 3, 3] = rotations, targets, 1.0
    reachable, own, q_nominal = chain_ik.nominal_ik(model.robot, poses, seed)
    q, q_start = q_nominal.copy(), q_nominal.copy()
    residual, turn = np.full(n, np.nan), np.full(n, np.nan)
    q[reachable], residual[reachable], turn[reachable] = newton(
        model, frame, q_nominal[reachable], targets[reachable], rotations[reachable]
    )
    reached = (residual < POSITION_TOL) & (turn < ORIENTATION_TOL)
    other = np.flatnonzero(~own)
    if other.size:
        start = _model_ik(model, frame, targets[other], rotations[other], seed[other])
        q_own, residual_own, turn_own = newton(
            model, frame, start, targets[other], rotations[other]
        )
        hit = (residual_own < POSITION_TOL) & (turn_own < ORIENTATION_TOL)
        nearer = np.sum((q_own - seed[other]) ** 2, axis=1) < np.sum(
            (q[other] - seed[other]) ** 2, axis=1
        )
        keep = hit & (nearer | ~reached[other])  # else the residuals of the nominal start
        k = other[keep]
        q[k], residual[k], turn[k], reached[k] = (
            q_own[keep],
            residual_own[keep],
            turn_own[keep],
            hit[keep],
        )
        q_nominal[k] = np.nan  # the nominal arm does not reach it on the seed's branch
    sigma = np.full(n, np.nan)
    if reached.any():
        jac = pose_jacobian(model, frame, q[reached])
        sigma[reached] = np.linalg.svd(jac, compute_uv=False)[:, -1]
    status = np.full(n, OK, dtype=object)
    status[sigma < SINGULAR] = SINGULARITY
    beyond = np.any(np.abs(q) > joint_limit, axis=1) | ~model.robot.within_limits(q)
    status[beyond & reached] = LIMIT
    status[~reached] = UNREACHABLE
    joints = np.full(n, "", dtype=object)
    stuck = np.flatnonzero(~reached)
    if stuck.size:
        found, low, named = _stuck_at_singularity(
            model, frame, q_start[stuck], q[stuck], targets[stuck], rotations[stuck]
        )
        status[stuck[found]], sigma[stuck[found]] = STUCK, low[found]
        joints[stuck[found]] = named[found]
    near = np.flatnonzero(status == SINGULARITY)
    if near.size:
        joints[near] = _null_joints(pose_jacobian(model, frame, q[near]))[1]
    q[~reached] = np.nan
    positions = np.full((n, 3), np.nan)
    vectors = np.full((n, 3), np.nan)
    if reached.any():
        commanded = kinematics.pose(model.robot, q[reached])
        positions[reached] = commanded[:, :3, 3]
        vectors[reached] = [
            nearest_rotation_vector(r, w)
            for r, w in zip(commanded[:, :3, :3], rotation_vectors[reached], strict=True)
        ]
    return CompensationResult(
        q=q,
        q_nominal=q_nominal,
        positions=positions,
        rotation_vectors=vectors,
        residual_m=residual,
        orientation_residual_rad=turn,
        sigma_min=sigma,
        singular_joints=joints,
        status=status,
    )


def _null_joints(jac) -> tuple[np.ndarray, np.ndarray]:
    """(smallest singular value (N,), the joints of its right singular vector (N,) str) of
    pose Jacobians (N, 6, n): the joints that move without moving the tool."""
    _, sigma, vt = np.linalg.svd(jac)
    share = np.abs(vt[:, -1])
    names = [" ".join(f"q{i + 1}" for i in np.flatnonzero(v >= NULL_SHARE)) for v in share]
    return sigma[:, -1], np.array(names, dtype=object)


def _stuck_at_singularity(model, frame, start, end, targets, rotations):
    """Of targets that Newton's method did not reach from ``start`` (N, n) rad, stopping at
    ``end``: (which are ``singular`` (N,) bool, their smallest singular value, the joints of
    its null direction).

    Singular: the start or the end is within SINGULAR of a singularity, unless the end
    is a singular pose whose residual lies along the one direction the arm cannot move
    there (share above BOUNDARY): that is the arm's closest approach to a target beyond its
    reach (a straight elbow), ``unreachable``.
    """
    n = len(targets)
    found, low, names = np.zeros(n, bool), np.full(n, np.inf), np.full(n, "", dtype=object)
    boundary = np.zeros(n, bool)
    for q, is_end in ((start, False), (end, True)):
        rows = np.flatnonzero(np.isfinite(q).all(axis=1))
        if not rows.size:
            continue
        jac = pose_jacobian(model, frame, q[rows])
        sigma, joints = _null_joints(jac)
        if is_end:
            u = np.linalg.svd(jac)[0][:, :, -1]
            p, r = model_pose(model, frame, q[rows])
            e = np.concatenate(
                [targets[rows] - p, asym(rotations[rows] @ np.swapaxes(r, -1, -2))], axis=1
            )
            along = np.abs(np.einsum("ni,ni->n", u, e)) / np.linalg.norm(e, axis=1)
            boundary[rows] = (sigma < SINGULAR) & (along > BOUNDARY)
        lower = sigma < np.minimum(low[rows], SINGULAR)
        k = rows[lower]
        found[k], low[k], names[k] = True, sigma[lower], joints[lower]
    return found & ~boundary, low, names


def explained(result: CompensationResult, k: int) -> str:
    """Target k's status, with the singularity's smallest singular value and joints where
    it is near one: 'singular (smallest singular value 0.00021 m/rad; q4 q6 move without
    moving the tool)'."""
    status = str(result.status[k])
    if not result.singular_joints[k]:
        return status
    return (
        f"{status} (smallest singular value {result.sigma_min[k]:.2g} m/rad; "
        f"{result.singular_joints[k]} move without moving the tool)"
    )
