"""Held-out accuracy of every calibration method: the real UR5 and simulated scenarios.

Real UR5 (Jacobi 2025, data/raw/ur5-jacobi2025, 1000 measured poses): 10
random group folds, seed 0. Simulated ``paper`` and ``factory`` recordings
(seed 0), synchronised as the pipeline does: leave one waypoint out (the
workbook's protocol for recordings), beside the noise floor (the true
model's error on the same held-out measurements). Every figure is a
held-out one: each model, its hyperparameters and (``auto``) its terms are
chosen without the samples it is scored on.
Writes reports/bench/accuracy.json; prints a table (um).
"""

import time

from timing import write_result

from calib_lib import config, io
from calib_lib.calibrate.models import specs
from calib_lib.evaluate import model_comparison, noise_floor, pose_count, validation
from calib_lib.simulate import simulate

LABELS = specs.LABELS
KEYS = ("mean3d_um", "p95_um", "max_um")


def scored(samples, robot, folds, true_model=None) -> dict:
    """{label: held-out mean 3D, p95, max (um)} and the floor ratios with a true model."""
    result = model_comparison.compare(samples, robot, folds, LABELS, true_model=true_model)
    out = {label: {k: parts["holdout"][k] for k in KEYS} for label, parts in result.items()}
    if true_model is not None:
        floor = result["noise_floor"]["holdout"]
        for label in LABELS:
            out[label]["floor_ratio_mae"] = (
                result[label]["holdout"]["mae_um"]["mean"] / floor["mae_um"]["mean"]
            )
            out[label]["floor_ratio_mean3d"] = out[label]["mean3d_um"] / floor["mean3d_um"]
    return out


def real_ur5() -> dict:
    data = io.load_dataset(config.REAL_UR5_DIR)
    folds = validation.folds_for(data.poses, "group-kfold", k=10, seed=0)
    return scored(data.poses, data.robot, folds)


def simulated(scenario: str) -> dict:
    rec = simulate(scenario, seed=0)
    samples = pose_count.recording_samples(rec)
    folds = validation.folds_for(samples, "leave-one-group-out")
    return scored(samples, rec.robot, folds, noise_floor.from_recording(rec))


def main() -> None:
    results = {}
    for name, run in (
        ("real-ur5-jacobi2025", real_ur5),
        ("simulated-paper", lambda: simulated("paper")),
        ("simulated-factory", lambda: simulated("factory")),
    ):
        start = time.perf_counter()
        results[name] = run()
        results[name]["seconds"] = time.perf_counter() - start
        print(f"{name} ({results[name]['seconds']:.0f} s)")
        for label, row in results[name].items():
            if isinstance(row, dict):
                ratio = f"  floor x{row['floor_ratio_mae']:.3f}" if "floor_ratio_mae" in row else ""
                print(
                    f"  {label:22s} mean3d {row['mean3d_um']:8.1f}  p95 {row['p95_um']:8.1f}"
                    f"  max {row['max_um']:8.1f}{ratio}"
                )
    out = write_result("accuracy", results, indent=1)
    print(f"-> {out}")


if __name__ == "__main__":
    main()
