"""Derivation and code generation of a robot's kinematics: cold, then from the cache.

Goal (issue 27): a 7-DoF derivation and code generation complete in under a minute
on this machine, then come from the cache. For each robot, a child process with an
empty cache (``CALIB_CACHE``) derives and generates the robot's position, pose and
regressor functions and the parametric chain's position and Jacobian (``cold``),
and a second child with the same cache loads them (``cached``); the reference is
``python -c "import numpy, scipy.optimize"`` timed in the same run. Writes
reports/bench/derivation.json.
"""

import os
import subprocess
import sys
import tempfile
import time

from timing import write_result

ROBOTS = ("ur5", "kr6-r900", "panda")
GOAL_S = 60.0
WORK = """
import numpy as np
from calib_lib.robot import kinematics
from calib_lib.robot.robots import load_robot
robot = load_robot("{name}")
q = np.zeros((4, robot.n_joints))
kinematics.fk(robot, q), kinematics.pose(robot, q), kinematics.regressor_matrix(robot, q)
kinematics.jacobian_params(q, np.zeros(5 * robot.n_joints + 3))
print(kinematics.regressor_count(robot))
"""


def timed(code: str, env: dict) -> tuple[float, str]:
    """(wall time s, last stdout line) of ``python -c code`` in a child process."""
    start = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    return time.perf_counter() - start, out.stdout.strip().splitlines()[-1:]


def main() -> None:
    reference = min(timed("import numpy, scipy.optimize", dict(os.environ))[0] for _ in range(3))
    rows = {}
    for name in ROBOTS:
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, CALIB_CACHE=cache)
            cold, count = timed(WORK.format(name=name), env)
            cached = min(timed(WORK.format(name=name), env)[0] for _ in range(2))
        rows[name] = {
            "regressors": int(count[0]),
            "cold_s": round(cold, 2),
            "cached_s": round(cached, 2),
            "cached_over_reference": round(cached / reference, 2),
        }
        print(f"{name}: {rows[name]}")
    result = {"reference_s": round(reference, 3), "goal_cold_s": GOAL_S, "robots": rows}
    out = write_result("derivation", result, indent=1)
    print(f"reference (import numpy, scipy.optimize) {reference:.2f} s -> {out}")


if __name__ == "__main__":
    main()
