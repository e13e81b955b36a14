"""Tool speeds (m/s) of the two streams: the tracker's differences and the robot's nominal FK."""

from __future__ import annotations

import numpy as np

from calib_lib.robot import kinematics


def _interp_positions(t_query, t, xyz):
    return np.column_stack([np.interp(t_query, t, xyz[:, k]) for k in range(3)])


def central_speed(t, xyz, max_span_s: float = 0.25) -> np.ndarray:
    """Speed (m/s) from the neighbours' positions; NaN where a neighbour is missing."""
    speed = np.full(len(t), np.nan)
    if len(t) < 3:
        return speed
    span = t[2:] - t[:-2]
    ok = span <= max_span_s
    distance = np.linalg.norm(xyz[2:] - xyz[:-2], axis=1)
    speed[1:-1][ok] = distance[ok] / span[ok]
    return speed


def static_speed(t, xyz, max_step_s: float = 0.15) -> np.ndarray:
    """Speed (m/s) for the static test: the smaller of the two one-sided speeds.

    At the first sample of a dwell the backward difference still sees the end
    of the move, the forward one does not; inside a move both are large.
    """
    step = np.diff(t)
    one_sided = np.linalg.norm(np.diff(xyz, axis=0), axis=1) / step
    one_sided[step > max_step_s] = np.nan
    backward = np.concatenate([[np.nan], one_sided])
    forward = np.concatenate([one_sided, [np.nan]])
    return np.fmin(backward, forward)


def local_speed(t_query, t, xyz, half_width_s: float, points: int = 7) -> np.ndarray:
    """Speed (m/s) at t_query: least-squares slope of xyz over +-half_width_s.

    For the dense joint stream: the slope over several samples keeps encoder
    noise small, the short window keeps the speed local in time.
    """
    u = np.linspace(-half_width_s, half_width_s, points)
    slope = sum(uj * _interp_positions(t_query + uj, t, xyz) for uj in u) / np.sum(u**2)
    return np.linalg.norm(slope, axis=1)


def _robot_speed(joints, robot, robot_t, half_width_s: float = 0.016) -> np.ndarray:
    """Nominal-FK tool speed (m/s) at robot times; NaN where the window leaves the stream."""
    speed = local_speed(robot_t, joints.t, kinematics.fk(robot, joints.q), half_width_s)
    inside = (robot_t - half_width_s >= joints.t[0]) & (robot_t + half_width_s <= joints.t[-1])
    speed[~inside] = np.nan
    return speed
