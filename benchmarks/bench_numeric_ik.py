"""Numeric IK of 1000 targets of a 7-joint arm, vectorised against a per-target loop, in one run.

Goal (issue 27): 1000 targets of a 7-DoF arm compensated in under 2 s on this
machine. The arm is a KUKA-iiwa-like standard DH table with small link
offsets; the targets are the poses of 1000 random configurations, each seeded
0.05 rad (per joint, standard deviation) away from its own. Timed: the
numeric IK alone (``numeric_ik.ik_params``), the same function called once
per target (the reference), ``compensate_targets`` of a nominal model of the
arm (its nominal IK by the numeric IK, then Newton's method on the model),
and the analytic UR5 IK of 1000 poses for scale. Writes
reports/bench/numeric_ik.json.
"""

import math
import time

import numpy as np
from timing import best_time, write_result

from calib_lib.calibrate import compensation
from calib_lib.calibrate.models.nominal import NominalModel
from calib_lib.robot import ik, kinematics, numeric_ik
from calib_lib.robot.geometry import matrix_rotation_vector
from calib_lib.robot.robots import Robot, load_robot

N = 1000
GOAL_S = 2.0
ARM = Robot(
    "iiwa-like",
    d=(0.34, 0.0, 0.4, 0.0, 0.4, 0.0, 0.126),
    a=(0.0, 0.01, 0.0, -0.01, 0.0, 0.02, 0.0),
    alpha=(-math.pi / 2, math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, math.pi / 2, 0.0),
    theta_offset=(0.0, 0.1, 0.0, -0.2, 0.0, 0.0, 0.3),
    joint_names=tuple(f"joint_{i}" for i in range(1, 8)),
    tool=(0.01, -0.02, 0.1),
)


def main() -> None:
    rng = np.random.default_rng(27)
    q = rng.uniform(-2.5, 2.5, (N, 7))
    seeds = q + 0.05 * rng.standard_normal(q.shape)
    poses = kinematics.pose(ARM, q)
    params = kinematics.param_vector(ARM)
    numeric_ik.ik_params(params, poses[:10], seeds[:10])  # warm the generated code
    vectorised = best_time(lambda: numeric_ik.ik_params(params, poses, seeds), 3)
    start = time.perf_counter()
    for k in range(N):
        numeric_ik.ik_params(params, poses[k], seeds[k])
    loop = time.perf_counter() - start
    solved = numeric_ik.ik_params(params, poses, seeds)

    model = NominalModel(ARM, np.eye(3), np.zeros(3))
    vectors = np.array([matrix_rotation_vector(r) for r in poses[:, :3, :3]])
    targets = poses[:, :3, 3]
    compensation.compensate_targets(model, targets[:10], vectors[:10], seeds[:10])
    compensated = best_time(
        lambda: compensation.compensate_targets(model, targets, vectors, seeds), 3
    )
    status = compensation.compensate_targets(model, targets, vectors, seeds).status

    ur5 = load_robot("ur5").with_tool((0.0, 0.0, 0.1695))
    q6 = rng.uniform(-math.pi, math.pi, (N, 6))
    ur_poses = kinematics.pose(ur5, q6)
    analytic = best_time(lambda: ik.ik(ur5, ur_poses, q6), 3)

    result = {
        "n": N,
        "goal_s": GOAL_S,
        "numeric_ik_s": vectorised,
        "per_target_loop_s": loop,
        "speedup": loop / vectorised,
        "converged": int(solved.converged.sum()),
        "median_iterations": float(np.median(solved.iterations)),
        "compensate_7dof_nominal_s": compensated,
        "compensate_ok_or_singular": int(np.isin(status, ["ok", "near a singularity"]).sum()),
        "analytic_ur5_ik_s": analytic,
        "numeric_over_analytic": vectorised / analytic,
    }
    print(
        f"numeric IK, 7 joints: {N} targets in {vectorised * 1e3:.0f} ms, a per-target loop "
        f"{loop:.2f} s -> {loop / vectorised:.0f}x; {solved.converged.sum()} converged "
        f"(median {np.median(solved.iterations):.0f} iterations)"
    )
    print(
        f"compensate_targets, 7-joint nominal model: {compensated * 1e3:.0f} ms "
        f"(goal < {GOAL_S:g} s); {result['compensate_ok_or_singular']} solved"
    )
    print(
        f"analytic UR5 IK of {N} poses: {analytic * 1e3:.1f} ms "
        f"(numeric {vectorised / analytic:.0f}x slower)"
    )
    write_result("numeric_ik", result)


if __name__ == "__main__":
    main()
