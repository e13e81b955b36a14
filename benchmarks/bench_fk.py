"""Generated FK against a per-sample loop of 4x4 products, in one run.

Goal (issue 2): at N = 100,000 random UR5 poses the generated vectorised FK is
at least 50x faster than the loop. Writes reports/bench/fk.json.
"""

import time

import numpy as np
from timing import best_time, write_result

from calib_lib.robot import kinematics

N = 100_000


def main() -> None:
    q = np.random.default_rng(0).uniform(-np.pi, np.pi, (N, 6))
    kinematics.fk("ur5", q[:10])  # generate (or load) the code outside the timing
    generated = best_time(lambda: kinematics.fk("ur5", q), repeats=5)
    start = time.perf_counter()
    reference = kinematics.fk_reference("ur5", q)
    loop = time.perf_counter() - start
    error = np.abs(kinematics.fk("ur5", q) - reference)
    result = {
        "n": N,
        "generated_s": generated,
        "loop_s": loop,
        "speedup": loop / generated,
        "goal_speedup": 50,
        "max_abs_difference_m": float(error.max()),
    }
    write_result("fk", result)
    print(
        f"FK at N={N}: generated {generated * 1e3:.1f} ms, loop of 4x4 products "
        f"{loop:.2f} s -> {loop / generated:.0f}x faster "
        f"(goal >= 50x); max |difference| {error.max():.1e} m"
    )


if __name__ == "__main__":
    main()
