"""Held-out error of each model against the number of measured waypoints (simulated).

For each waypoint count the simulator records the scenario's program with
that many waypoints (the duration scaled with the count, so moves keep the
paper's speed), the recording is synchronised as the pipeline does, and
every model is scored by grouped k-fold (random groups, ``seed``) beside the
noise floor (the true model on the same held-out samples).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from calib_lib import progress, sync
from calib_lib.evaluate import model_comparison, noise_floor, validation
from calib_lib.io.records import Channels, JointStream, StaticSamples, TrackerStream

FULL_COUNTS = (10, 20, 38, 75, 150, 200)
PAPER_WAYPOINTS, PAPER_DURATION = 38, 600.0


def recording_samples(rec) -> StaticSamples:
    """Static samples of an in-memory simulated recording (default synchronisation)."""
    source = Path(f"<simulated {rec.name}>")
    result = sync.synchronize(
        JointStream(rec.joint_t, rec.joint_q, source),
        TrackerStream(
            rec.tracker_t,
            rec.tracker_xyz,
            source,
            channels=Channels(
                orientation=rec.tracker_orientation, temperature=rec.tracker_temperature
            ),
        ),
        rec.robot,
    )
    return result.samples()


def simulate_count(scenario: str, seed: int, waypoints: int, **overrides):
    """(recording, samples) of a scenario with ``waypoints`` waypoints."""
    from calib_lib.simulate import simulate

    duration = PAPER_DURATION * waypoints / PAPER_WAYPOINTS
    rec = simulate(scenario, seed, waypoints=waypoints, duration=duration, **overrides)
    return rec, recording_samples(rec)


def study(
    counts,
    scenario: str = "paper",
    seed: int = 0,
    labels=("nominal", "mlssvr", "geometric", "hybrid"),
    k: int = 10,
) -> pd.DataFrame:
    """One row per (waypoints, model): held-out MAE and 3D statistics (um), with the floor."""
    rows = []
    for count in progress.each(counts, "pose-count study, counts"):
        rec, samples = simulate_count(scenario, seed, int(count))
        folds = min(k, len(np.unique(samples.group)))
        result = model_comparison.compare(
            samples,
            rec.robot,
            validation.random_group_folds(samples.group, folds, seed),
            cv=folds,
            seed=seed,
            labels=labels,
            true_model=noise_floor.from_recording(rec),
            training=False,  # the study shows held-out errors only
        )
        for label, parts in result.items():
            s = parts["holdout"]
            rows.append(
                {
                    "waypoints": int(count),
                    "samples": len(samples),
                    "model": label,
                    "mae_um": s["mae_um"]["mean"],
                    "mean3d_um": s["mean3d_um"],
                    "p95_um": s["p95_um"],
                }
            )
    return pd.DataFrame(rows)
