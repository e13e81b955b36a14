"""The rule a candidate error term of ``auto`` must pass, and the record of every decision
(``selection``'s stages: the switches, the joint-periodic terms, the kernel residual)."""

from __future__ import annotations

import numpy as np
from scipy.special import ndtri  # the standard normal quantile, as scipy.stats.norm.ppf

MIN_GAIN = 0.01  # relative drop of the inner-CV error a term must bring
ALPHA = 0.05  # false-acceptance rate of one stage's step, over all its candidates


class Evidence:
    """The rule a candidate term must pass, and the record of every decision.

    A candidate is accepted when its held-out errors are lower than without
    it by at least ``min_gain`` (relative, mean 3D) and the improvement is
    significant across the groups: the per-group paired differences of the
    held-out errors have z = mean / (sd / sqrt(G)) above the one-sided
    normal quantile of ALPHA / (candidates tried) (Bonferroni: a stage that
    tries 240 joint-periodic candidates needs z >= 3.5). Samples of one
    group share its errors (one dwell), so groups, not samples, are counted.
    """

    def __init__(self, groups, min_gain: float):
        self.groups = np.unique(np.asarray(groups), return_inverse=True)[1]
        self.min_gain = min_gain
        self.steps: list[dict] = []

    def judge(
        self, stage: str, candidate, before, after, tried: int, min_gain: float | None = None
    ) -> bool:
        """Record and decide one candidate; before, after: per-sample held-out errors (m);
        min_gain: this candidate's own (default the evidence's)."""
        count = np.bincount(self.groups)
        d = np.bincount(self.groups, before - after) / count
        gain = float(np.mean(before - after) / np.mean(before))
        sd = float(np.std(d, ddof=1)) if len(d) > 1 else 0.0
        z = float(np.mean(d) / (sd / np.sqrt(len(d)))) if sd > 0 else 0.0
        needed = float(ndtri(1 - ALPHA / max(tried, 1)))
        min_gain = self.min_gain if min_gain is None else min_gain
        accepted = gain >= min_gain and z >= needed
        self.steps.append(
            {
                "stage": stage,
                "candidate": str(candidate),
                "error_um": float(np.mean(after)) * 1e6,
                "before_um": float(np.mean(before)) * 1e6,
                "gain": gain,
                "z": z,
                "z_needed": needed,
                "gain_needed": min_gain,
                "accepted": bool(accepted),
            }
        )
        return accepted
