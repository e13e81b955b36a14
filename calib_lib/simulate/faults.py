"""Faults of real joint logs, applied to a simulated joint stream before it is written.

ur_rtde and ROS recorders repeat samples and deliver some out of order, and
controllers report angles wrapped to (-pi, pi]. Each function takes and
returns the stream as arrays t (N,) s and q (N, n) rad, in file order.
"""

from __future__ import annotations

import numpy as np


def duplicate_samples(rng: np.random.Generator, t, q, fraction: float):
    """Repeat a fraction of the samples right after themselves (same stamp, same angles)."""
    index = np.arange(len(t))
    twice = np.sort(rng.choice(len(t), int(round(fraction * len(t))), replace=False))
    order = np.sort(np.concatenate([index, twice]), kind="stable")
    return t[order], q[order]


def swap_neighbours(rng: np.random.Generator, t, q, fraction: float):
    """Swap a fraction of adjacent sample pairs, so their stamps run backwards."""
    order = np.arange(len(t))
    for i in rng.choice(len(t) - 1, int(round(fraction * len(t))), replace=False):
        order[i], order[i + 1] = order[i + 1], order[i]
    return t[order], q[order]


def wrap_joint(q, joint: int = 5):
    """Angles of one joint (0-based; default the wrist 3) shifted to cross +-pi, then wrapped.

    With the tool point on the wrist-3 axis the shift leaves every tool
    position unchanged, so the recording stays true while its angle jumps by
    2 pi wherever it crosses pi.
    """
    q = np.array(q, dtype=float)
    shifted = q[:, joint] + (np.pi - np.median(q[:, joint]))
    q[:, joint] = np.angle(np.exp(1j * shifted))
    return q
