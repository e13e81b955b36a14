"""Small rigid-body geometry helpers (units follow the inputs, e.g. m)."""

from __future__ import annotations

import numpy as np


def kabsch(src, dst) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares rigid transform (R, t) with dst ~= src @ R.T + t.

    Args:
        src, dst: (N, 3) corresponding points, N >= 3 and not collinear.

    Returns:
        R (3, 3), a proper rotation (det +1), and t (3,).
    """
    src = np.asarray(src, dtype=float)
    dst = np.asarray(dst, dtype=float)
    if src.ndim != 2 or src.shape[1] != 3 or src.shape != dst.shape or len(src) < 3:
        raise ValueError(
            f"kabsch: expected two (N, 3) arrays with N >= 3, got {src.shape} and {dst.shape}"
        )
    src_mean, dst_mean = src.mean(axis=0), dst.mean(axis=0)
    u, _, vt = np.linalg.svd((src - src_mean).T @ (dst - dst_mean))
    flip = np.diag([1.0, 1.0, np.sign(np.linalg.det(vt.T @ u.T))])
    rotation = vt.T @ flip @ u.T
    return rotation, dst_mean - src_mean @ rotation.T
