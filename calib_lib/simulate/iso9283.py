"""A simulated ISO 9283 test written as a static dataset with pose and cycle columns.

Each measured visit (every waypoint of an ``iso9283`` program but the first,
the pre-position P5) becomes one row of poses.csv: the commanded joints of the
program (rad), the mean of the tracker samples of its dwell whose true tool
speed is below the static threshold (mm), its pose name and cycle. A visit
whose dwell lost every static sample (beam breaks) has no row.

The truth file beside the dataset adds an ``iso9283`` block: the simulated
repeatability sigma, the per-axis sigma of the attained positions (the
repeatability and the tracker noise averaged over the dwell) and the RP_l it
implies. For isotropic Gaussian scatter of sigma per axis about a point, the
distance to it follows the Maxwell law: mean 2 sigma sqrt(2 / pi) and
variance sigma^2 (3 - 8 / pi). Distances to the barycentre of n visits scatter
like sigma sqrt((n - 1) / n), so

    RP_l = l̄ + 3 S_l ~ sigma sqrt((n - 1) / n) (2 sqrt(2 / pi) + 3 sqrt(3 - 8 / pi)),

3.6161 sigma sqrt((n - 1) / n), 3.5553 sigma for n = 30.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from calib_lib.files import staged_folder
from calib_lib.io import write_dataset_yaml
from calib_lib.io.poses import write_poses
from calib_lib.io.truth import write_truth
from calib_lib.robot.iso9283_cube import POSE_NAMES, cycle_order
from calib_lib.simulate import streams
from calib_lib.simulate.recording import Recording
from calib_lib.simulate.writer import OUTPUT_KIND, check_outputs, truth_dict

POSES_FILE = "poses.csv"
MAXWELL_RP_FACTOR = 2 * math.sqrt(2 / math.pi) + 3 * math.sqrt(3 - 8 / math.pi)


def expected_rp(sigma: float, n: int) -> float:
    """RP_l (same unit as sigma) of n visits scattered by sigma per axis (module docstring)."""
    return sigma * math.sqrt((n - 1) / n) * MAXWELL_RP_FACTOR


def visits(rec: Recording) -> dict:
    """Rows of the test: q (V, 6) rad, xyz (V, 3) m, pose (V,), cycle (V,), samples (V,)
    per visit, and the per-axis tracker sigma of each visit's mean (V,) m."""
    if rec.config.program != "iso9283":
        raise ValueError(f"recording {rec.name}: not an iso9283 program")
    order = cycle_order((len(rec.program.waypoints) - 1) // len(POSE_NAMES))
    static = rec.static_mask()
    dwell = rec.dwell_times
    rows = {"q": [], "xyz": [], "pose": [], "cycle": [], "samples": [], "sigma": []}
    for k, (pose, cycle) in enumerate(order, start=1):
        inside = (
            static & (rec.tracker_robot_t >= dwell[k, 0]) & (rec.tracker_robot_t <= dwell[k, 1])
        )
        if not inside.any():
            continue
        distance = np.linalg.norm(rec.tracker_p_base[inside] - rec.tracker_head, axis=1)
        sigma = streams.tracker_sigma(distance, rec.config.noise)
        rows["q"].append(rec.program.waypoint_q[k])
        rows["xyz"].append(rec.tracker_xyz[inside].mean(axis=0))
        rows["pose"].append(pose)
        rows["cycle"].append(cycle)
        rows["samples"].append(int(inside.sum()))
        rows["sigma"].append(float(np.sqrt(np.sum(sigma**2))) / inside.sum())
    return {key: np.array(values) for key, values in rows.items()}


def iso_truth(rec: Recording, rows: dict) -> dict:
    """The ``iso9283`` block of the truth file (m)."""
    repeat = rec.config.repeatability
    attained = math.sqrt(repeat**2 + float(np.mean(rows["sigma"] ** 2)))
    n = int(np.median([np.sum(rows["pose"] == name) for name in POSE_NAMES]))
    return {
        "repeatability_sigma_m": repeat,
        "attained_sigma_m": attained,
        "cycles_median": n,
        "expected_RP_l_m": expected_rp(attained, n),
        "expected_RP_l_formula": "sigma sqrt((n-1)/n) (2 sqrt(2/pi) + 3 sqrt(3 - 8/pi))",
        "samples_per_visit_mean": float(np.mean(rows["samples"])),
    }


def write_iso_test(rec: Recording, out_dir, overwrite: bool = False) -> Path:
    """Write DIR/<name>/ (a static dataset) and DIR/<name>.truth.yaml; returns the folder."""
    rows = visits(rec)
    final = Path(out_dir) / rec.name
    check_outputs(final, overwrite)
    spec = {
        "name": rec.name,
        "kind": "static",
        "robot": rec.config.robot,
        "tool_offset_m": list(rec.config.tool),
        "source": "simulated",
        "citation": f"calib_lib.simulate, scenario {rec.scenario}, seed {rec.seed}; "
        f"truth in ../{rec.name}.truth.yaml",
        "poses": {"file": POSES_FILE, "format": "csv", "angle_unit": "rad", "length_unit": "mm"},
    }
    truth = truth_dict(rec) | {"iso9283": iso_truth(rec, rows)}
    with staged_folder(final, OUTPUT_KIND, replace=overwrite) as tmp:
        write_poses(
            tmp / POSES_FILE, rows["q"], rows["xyz"], pose=rows["pose"], cycle=rows["cycle"]
        )
        write_dataset_yaml(tmp, spec)
        write_truth(final, truth)
    return final
