"""The fitted clock of a synchronisation against the simulator's truth (shared by tests)."""

import numpy as np
import pytest

#: docs/pipeline.md claims the offset within 0.15 ms on the paper scenario seed 0; elsewhere
#: the clock must map every tracker sample to its robot time within 0.35 ms (with the
#: paper scenario's AT960 typical noise, 16.5 um at 3 m: 0.31 ms measured at worst)
CLOCK_S = 0.35e-3
#: with gross tracker blunders (0.5-5 mm, 2 % of the samples) the speed fit is biased:
#: measured 0.4-0.7 ms over a 77 s recording (seeds 31, 33); a known limitation, bounded here
BLUNDER_CLOCK_S = 0.8e-3


def assert_clock(result, rec, truth, within=CLOCK_S):
    """The fitted clock against the simulator's truth (truth.yaml and the true robot times).

    Offset and drift are judged by the time error they make over the recording
    (start and end), and the inverse map by every tracker sample's true robot time.
    """
    clock = result.clock
    assert clock.t_ref_s == pytest.approx(truth["t_ref_s"], abs=1e-9)
    span = rec.joint_t[-1] - rec.joint_t[0]
    for elapsed in (0.0, span):
        error = (clock.offset_s - truth["offset_s"]) + (
            clock.drift_ppm - truth["drift_ppm"]
        ) * 1e-6 * elapsed
        assert abs(error) < within, (elapsed, error)
    robot_t = clock.robot_time(rec.tracker_t)
    assert np.abs(robot_t - rec.tracker_robot_t).max() < within
    assert np.abs(clock.tracker_time(rec.tracker_robot_t) - rec.tracker_t).max() < within
    if span > 300:  # ten minutes pin the drift to about a ppm (0.85 ppm measured at worst)
        assert abs(clock.drift_ppm - truth["drift_ppm"]) < 1.0
