"""Notebook 04's studies that depend on what the data are: the compensation of targets
(simulated: scored on the true robot; measured: targets inside the measured joint ranges,
with the recommended model) and the simulator's pose-count study (simulated data, or data
of the study's own robot)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from calib_lib.calibrate import compensation, planning
from calib_lib.evaluate import compensation as simulated_compensation
from calib_lib.evaluate import coverage, pose_count, recommendation
from calib_lib.plots import accuracy
from calib_lib.robot import chain_ik, kinematics
from calib_lib.robot.geometry import matrix_rotation_vector
from calib_lib.simulate.scenarios import scenario_config
from calib_lib.workbook.folder import RunFolder, save_csv, save_figure

#: fraction of each measured joint range left out at either end when drawing the joints of
#: measured data's compensation targets: the compensated joints (a few mrad away) stay inside
MARGIN = 0.1
#: models that compensation can use (a base frame and a tool orientation), simpler first
COMPENSABLE = ("nominal", "geometric", "geometric+compliance", "hybrid", "auto")


def _data_branch(robot, q) -> np.ndarray | None:
    """The IK seed of the compensation targets: the measured configuration (n,) rad nearest
    the mean tool position, so that the targets lie on the arm configuration (wrist and
    elbow branch) the calibration saw; None (HOME_Q) for a UR-type arm, whose analytic IK
    keeps the branch of the paper's programs."""
    if chain_ik.is_ur_type(robot):
        return None
    positions = kinematics.fk(robot, q)
    return q[np.argmin(np.linalg.norm(positions - positions.mean(axis=0), axis=1))]


def inside_joints(q_data, count: int, seed: int, margin: float = MARGIN) -> np.ndarray:
    """(count, n) rad drawn uniformly inside each joint's measured range [min, max] of
    q_data (N, n), ``margin`` of the range left out at either end."""
    low, high = q_data.min(axis=0), q_data.max(axis=0)
    span = high - low
    rng = np.random.default_rng(seed)
    return low + span * (margin + (1 - 2 * margin) * rng.random((count, q_data.shape[1])))


def compensation_model(holdout: dict) -> tuple[str, str]:
    """(label, why) of the model the report compensates with: the recommended one
    (``evaluate.recommendation``) when it has a base frame, else the recommended one of
    those that have; holdout: {label: held-out statistics}."""
    best = recommendation.recommended(holdout)
    if best in COMPENSABLE:
        return best, f"the recommended model ({best})"
    usable = recommendation.recommended({k: v for k, v in holdout.items() if k in COMPENSABLE})
    return usable, (
        f"{usable}, the best held out of the models with a base frame (the recommended {best} "
        "maps joints to positions: it has no tool orientation to compensate)"
    )


def measured_compensation(robot, fitted: dict, holdout: dict, folder: RunFolder, settings, q_data):
    """The note of the compensation of measured data: the nominal tool poses (the nominal
    model's, in the tracker frame) at joints drawn inside the measured joint ranges
    (``inside_joints``), compensated with
    ``compensation_model``; writes those joints (compensation_targets.csv) and the compensated
    ones (compensated_joints.csv: a joint that the data hardly moved can leave its range)
    into beyond/tables/."""
    label, why = compensation_model(holdout)
    q = inside_joints(q_data, settings.compensation_targets, settings.seed + 1)
    if label == "nominal":
        return (
            "the recommended model is nominal (no calibrated model predicts held-out poses "
            "better): there is nothing to compensate"
        )
    model = fitted[label]
    columns = [f"q{i}" for i in range(1, robot.n_joints + 1)]
    save_csv(
        pd.DataFrame(q, columns=columns),
        folder.beyond("tables", "compensation_targets.csv"),
        index=False,
    )
    poses, nominal = kinematics.pose(robot, q), fitted["nominal"]
    tracker = nominal.predict(q)  # where the uncalibrated robot goes, as registered
    rotation, translation = compensation.base_frame(model)
    turned = rotation.T @ nominal.rotation @ poses[:, :3, :3]  # in the model's base frame
    vectors = np.array([matrix_rotation_vector(r) for r in turned])
    result = compensation.compensate_targets(
        model, (tracker - translation) @ rotation, vectors, q_seed=q
    )
    path = folder.beyond("tables", "compensated_joints.csv")
    save_csv(pd.DataFrame(result.q, columns=columns), path, index=False)
    ok = np.isfinite(result.q).all(axis=1)
    error = np.linalg.norm(model.predict(q) - tracker, axis=1) * 1e6
    outside = int(coverage.outside_measured(q_data, result.q[ok]).sum())
    note = (
        f"{len(q)} targets: the nominal tool poses at joints drawn inside the measured joint "
        f"ranges (the middle {100 * (1 - 2 * MARGIN):.0f} % of each), compensated with {why}; "
        f"it predicts a mean 3D error of {error.mean():.1f} um for the nominal joints; "
        f"largest joint correction {np.abs(result.q[ok] - q[ok]).max() * 1e3:.3f} mrad; "
        f"{outside} of {int(ok.sum())} compensated joint sets outside the measured ranges"
        f"{_outside_joints(q_data, result.q[ok])}; "
        f"compensated joints in {folder.relative(path)}"
    )
    if not ok.all():
        note += f" ({int((~ok).sum())} not compensated: unreachable, singular or at a limit)"
    return note


def _outside_joints(q_data, q) -> str:
    """Which joints of joint sets q (M, n) rad leave the measured ranges of q_data (N, n):
    " (joint j: count, its measured range in mrad; ...)", or "" when none does."""
    low, high = q_data.min(axis=0), q_data.max(axis=0)
    counts = ((q < low) | (q > high)).sum(axis=0)
    parts = [
        f"joint {j + 1}: {n}, its measured range {1e3 * (high[j] - low[j]):.3g} mrad"
        for j, n in enumerate(counts)
        if n
    ]
    return f" ({'; '.join(parts)})" if parts else ""


def compensation_study(robot, fitted: dict, true_model, folder: RunFolder, settings, q_data):
    """(errors table, note, figure, summary) of simulated data: the joints that the geometric
    and hybrid models say reach tool-down targets on the configuration of the measured joints
    ``q_data``, and what the true robot reaches with them."""
    branch = _data_branch(robot, q_data)
    reachable = planning.candidate_poses(
        robot, settings.compensation_targets, settings.seed + 1, "tool-down", q_seed=branch
    )
    rotation, translation = fitted["geometric"].base_transform()
    targets = kinematics.fk(robot, reachable) @ rotation.T + translation
    summary, errors, left_out = {}, {}, {}
    for name in ("geometric", "hybrid"):
        study = simulated_compensation.simulation_study(
            fitted[name],
            fitted["nominal"],
            true_model,
            targets,
            None if branch is None else reachable,
        )
        ok = study["compensated"]
        if name == "geometric":  # the uncalibrated robot, on the same targets
            summary["nominal"] = study["errors"]["nominal"]
            reached = study["reached_nominal"]
            errors["nominal IK"] = np.linalg.norm(reached - targets[ok], axis=1) * 1e6
        summary[name] = study["errors"]["compensated"]
        reached = study["reached_compensated"]
        errors[f"compensated ({name})"] = np.linalg.norm(reached - targets[ok], axis=1) * 1e6
        left_out[name] = int((~ok).sum())
    figure = accuracy.compensation(errors)
    save_figure(figure, folder.beyond("figures", "compensation.png"))
    keys = ("mean3d_um", "p95_um", "max_um")
    table = pd.DataFrame({k: {key: v[key] for key in keys} for k, v in summary.items()}).T
    note = f"{len(targets)} tool-down targets; errors reached by the true robot (um)"
    if any(left_out.values()):
        note += "; not compensated (unreachable, singular or at a joint limit): " + ", ".join(
            f"{n} for {name}" for name, n in left_out.items()
        )
    return table, note, figure, summary


def pose_count_robot(data, settings) -> str | None:
    """The robot of the pose-count study when it belongs in this run, else None: it is a
    study of the simulator's ``pose_scenario``, shown for simulated data or for data of
    the scenario's own robot (and skipped with an empty ``pose_counts``)."""
    robot = scenario_config(settings.pose_scenario).robot
    if settings.pose_counts and (data.source == "simulated" or data.robot.name == robot):
        return robot
    return None


def pose_count_study(settings, folder: RunFolder, figures: dict) -> pd.DataFrame:
    """The pose-count study's table; writes it and its figure (added to ``figures``)."""
    counts = pose_count.study(settings.pose_counts, settings.pose_scenario, settings.seed)
    save_csv(counts, folder.beyond("tables", "pose_count_study.csv"), index=False)
    figures["pose_counts"] = accuracy.pose_count(counts)
    save_figure(figures["pose_counts"], folder.beyond("figures", "pose_count_study.png"))
    return counts


def pose_count_text(robot: str, scenario: str) -> str:
    """The pose-count study's heading and description (Markdown)."""
    return (
        f"## Pose-count study (simulated {robot}, scenario `{scenario}`)\n\n"
        "Held-out error of each model against the number of measured waypoints: the "
        f"simulated {robot} of the `{scenario}` scenario, its program with that many tool-down "
        "waypoints (duration scaled with the count), synchronised as the pipeline does, scored "
        "by grouped 10-fold CV beside the noise floor. The report runs a quick version; the "
        "parameter `pose_counts = [10, 20, 38, 75, 150, 200]` gives the full study."
    )
