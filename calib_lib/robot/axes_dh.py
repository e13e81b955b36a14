"""Standard DH parameters of a chain given by its joint axes (the common-normal construction).

Input: every revolute joint's axis in the base frame with all joints at zero (a
point on it and its unit direction, positive rotation by the right-hand rule)
and the tip frame there. Frame i - 1 of standard DH has its z axis on joint i;
frame i's x axis lies on the common normal of axes i and i + 1, pointing from
i to i + 1, and its origin where that normal meets axis i + 1:

- skew axes: the unique common normal;
- intersecting axes: x along z_{i-1} x z_i (sign kept nearest x_{i-1}), origin at
  the intersection, a_i = 0;
- parallel axes: the normal through the origin of frame i - 1 (d_i = 0);
  collinear axes: x_i = x_{i-1}, the same origin.

Frame 0 has its origin at the foot of the base origin on axis 1 and x along
the base x axis projected off axis 1, so ``base`` is the identity whenever
axis 1 is the base z axis. The last frame's origin is the tip's origin (so the
tool point is zero); its x axis points there from the last axis, or, when the
tip lies on that axis, along the tip's x axis projected off it; its z axis is
the tip's z axis where that is perpendicular to x_n. Frame n is then the tip
frame itself when the tip's x axis is perpendicular to the last joint axis.
Lengths are rounded to 1e-12 m and angles within 1e-12 rad of a multiple of
pi/2 made exact, so that zero lengths and quarter turns are exact.
"""

from __future__ import annotations

import math

import numpy as np

#: axes closer than this to parallel (sine of the angle) or to meeting (m) are taken so
TOLERANCE = 1e-9
_ROUND = 1e-12


def _unit(v):
    return v / np.linalg.norm(v)


def _off_axis(v, axis):
    """The part of v perpendicular to the unit axis."""
    return v - (v @ axis) * axis


def _exact(value: float, angle: bool = False) -> float:
    """A length (m) made exactly 0, or an angle (rad) exactly a multiple of pi/2, within 1e-12."""
    if angle:
        k = round(value / (math.pi / 2))
        return k * (math.pi / 2) if abs(value - k * (math.pi / 2)) < _ROUND else value
    return round(value, 12) + 0.0  # to 1 pm; + 0.0 makes -0.0 plain 0.0


def _exact_entry(value: float) -> float:
    """A base entry (rotation or m) made exactly 0 or +-1 within 1e-12."""
    for exact in (0.0, 1.0, -1.0):
        if abs(value - exact) < _ROUND:
            return exact
    return value


def _next_frame(origin, x_prev, z_prev, point, z):
    """(origin, x axis) of the frame on axis (point, z) after the frame (origin, x_prev, z_prev)."""
    cross = np.cross(z_prev, z)
    if np.linalg.norm(cross) < TOLERANCE:  # parallel or collinear
        foot = point + ((origin - point) @ z) * z
        normal = foot - origin
        if np.linalg.norm(normal) < TOLERANCE:
            return origin, x_prev
        return foot, _unit(normal)
    w = origin - point
    b = z_prev @ z
    t_prev = (b * (z @ w) - z_prev @ w) / (1 - b * b)
    t_next = ((z @ w) - b * (z_prev @ w)) / (1 - b * b)
    on_prev, on_next = origin + t_prev * z_prev, point + t_next * z
    normal = on_next - on_prev
    if np.linalg.norm(normal) < TOLERANCE:  # intersecting
        x = _unit(cross)
        return on_next, (x if x @ x_prev >= 0 else -x)
    return on_next, _unit(normal)


def _row(frame_prev, origin, x, z):
    """(theta, d, a, alpha) of the standard DH link from frame_prev to (origin, x, z)."""
    o_prev, x_prev, y_prev, z_prev = frame_prev
    step = origin - o_prev
    theta = math.atan2(y_prev @ x, x_prev @ x)
    alpha = math.atan2(np.cross(z_prev, z) @ x, z_prev @ z)
    return (
        _exact(theta, angle=True),
        _exact(float(step @ z_prev)),
        _exact(float(step @ x)),
        _exact(alpha, angle=True),
    )


def dh_from_axes(points, directions, tip) -> dict:
    """Standard DH of revolute axes (points (n, 3) m, directions (n, 3)) and a tip (4, 4).

    Returns {"theta_offset", "d", "a", "alpha": tuples (rad, m), "base": 4x4 nested
    tuple, "tip_oriented": whether DH frame n has the tip's orientation}.
    """
    points = np.asarray(points, dtype=float)
    axes = np.array([_unit(np.asarray(v, dtype=float)) for v in directions])
    tip = np.asarray(tip, dtype=float)
    z0 = axes[0]
    origin = points[0] - (points[0] @ z0) * z0
    x0 = _off_axis(np.array([1.0, 0.0, 0.0]), z0)
    if np.linalg.norm(x0) < TOLERANCE:
        x0 = _off_axis(np.array([0.0, 1.0, 0.0]), z0)
    x0 = _unit(x0)
    frame = (origin, x0, np.cross(z0, x0), z0)
    base = np.eye(4)
    base[:3, :3] = np.column_stack(frame[1:])
    base[:3, 3] = origin
    rows = []
    for i in range(1, len(axes)):
        o, x = _next_frame(frame[0], frame[1], frame[3], points[i], axes[i])
        rows.append(_row(frame, o, x, axes[i]))
        frame = (o, x, np.cross(axes[i], x), axes[i])
    z_last = frame[3]
    lateral = _off_axis(tip[:3, 3] - frame[0], z_last)
    if np.linalg.norm(lateral) >= TOLERANCE:
        x = _unit(lateral)
    else:
        x = next(
            (
                _unit(v)
                for v in (_off_axis(tip[:3, k], z_last) for k in (0, 1))
                if np.linalg.norm(v) >= TOLERANCE
            ),
            frame[1],
        )
    z = _off_axis(tip[:3, 2], x)
    z = _unit(z) if np.linalg.norm(z) >= TOLERANCE else z_last
    rows.append(_row(frame, tip[:3, 3], x, z))
    oriented = bool(abs(tip[:3, 0] @ x - 1.0) < TOLERANCE and abs(tip[:3, 2] @ z - 1.0) < TOLERANCE)
    theta, d, a, alpha = (tuple(column) for column in zip(*rows, strict=True))
    return {
        "theta_offset": theta,
        "d": d,
        "a": a,
        "alpha": alpha,
        "base": tuple(tuple(_exact_entry(float(v)) for v in row) for row in base),
        "tip_oriented": oriented,
    }
