"""Modified (Craig) DH tables, converted exactly to the standard DH model.

Craig's link transform is T_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i + q_i)
Tz(d_i): row i holds the twist and length of the link *before* joint i. A
flange at distance ``flange_d`` (m) along the last joint axis ends the chain.
Since Rx(alpha) and Tx(a) commute, the product regroups as

    Rx(alpha_0) Tx(a_0) * prod_i [Rz(theta_i + q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)] * Tz(flange_d)

with a_n = alpha_n = 0: a constant base transform Rx(alpha_0) Tx(a_0), the
standard rows (theta_i, d_i, a_i, alpha_i) that take a and alpha from the next
modified row, and the last row's d lengthened by the flange. No approximation.
"""

from __future__ import annotations

import math


def cos_sin(angle: float) -> tuple[float, float]:
    """cos and sin of an angle (rad), exact (0, +-1) for multiples of pi/2 to 1e-12 rad."""
    quarter = angle / (math.pi / 2)
    if abs(quarter - round(quarter)) < 1e-12:
        return ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))[int(round(quarter)) % 4]
    return math.cos(angle), math.sin(angle)


def base_transform(a0: float, alpha0: float) -> tuple[tuple[float, ...], ...]:
    """Rx(alpha0) Tx(a0) as a 4x4 nested tuple (translation in m)."""
    c, s = cos_sin(alpha0)
    return (
        (1.0, 0.0, 0.0, float(a0)),
        (0.0, c, -s, 0.0),
        (0.0, s, c, 0.0),
        (0.0, 0.0, 0.0, 1.0),
    )


def to_standard(rows, flange_d: float = 0.0) -> dict:
    """Standard DH of a modified table.

    Args:
        rows: per joint a mapping with ``a`` and ``alpha`` (of the link before
            the joint, m and rad), ``d`` (m) and ``theta_offset`` (rad).
        flange_d: distance from the last joint's frame to the flange along its
            axis (m).
    Returns:
        {"theta_offset", "d", "a", "alpha": tuples per joint, "base": 4x4 nested tuple}.
    """
    n = len(rows)
    d = [float(row.get("d", 0.0)) for row in rows]
    d[-1] += float(flange_d)
    return {
        "theta_offset": tuple(float(row.get("theta_offset", 0.0)) for row in rows),
        "d": tuple(d),
        "a": tuple(float(rows[i + 1].get("a", 0.0)) if i + 1 < n else 0.0 for i in range(n)),
        "alpha": tuple(
            float(rows[i + 1].get("alpha", 0.0)) if i + 1 < n else 0.0 for i in range(n)
        ),
        "base": base_transform(rows[0].get("a", 0.0), rows[0].get("alpha", 0.0)),
    }
