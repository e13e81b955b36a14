"""calib check: a dataset validated as a run validates it, and what it holds; nothing is run.

``check_dataset`` reads the dataset (``io.load_dataset``: spec, files, units),
synchronises a recording in memory, and makes the checks a run makes before
any notebook starts (``require_count``, ``require_calibratable``, shared with
``pipeline.preflight``): so it fails with the same one-line DatasetError as
``calib run``. It writes nothing and fits nothing. ``describe`` says what it
found: rows, groups, splits, channels, joint and position ranges, units, the
orientation form.
"""

from __future__ import annotations

import numpy as np

from calib_lib import io, sync
from calib_lib.errors import DatasetError
from calib_lib.evaluate import validation
from calib_lib.evaluate.iso9283 import iso_test
from calib_lib.io import StaticSamples
from calib_lib.io.validate import check_spread
from calib_lib.robot import kinematics
from calib_lib.workbook.settings import DEFAULTS, RunSettings
from calib_lib.workbook.steps import inputs

CHANNEL_NAMES = {
    "temperature": "temperature_c",
    "orientation": "probe orientation",
    "sigma_pos": "sigma_pos_mm",
    "sigma_rot": "sigma_rot_deg",
    "sigma_xyz": "sigma_x_mm, sigma_y_mm, sigma_z_mm",
}


def _source(dataset: io.Dataset):
    """The file a dataset's static samples come from (errors name it)."""
    return dataset.tracker.path if dataset.kind == "timeseries" else dataset.poses.path


def require_count(dataset: io.Dataset, found: int, settings: RunSettings) -> None:
    """DatasetError unless ``found`` static samples reach ``inputs.MIN_STATIC``."""
    needed = inputs.MIN_STATIC
    if found >= needed:
        return
    if dataset.kind == "timeseries":
        raise DatasetError(
            _source(dataset),
            f"found {found} static points (speed below {settings.threshold_mm_s} mm/s), "
            f"{needed} are needed",
        )
    raise DatasetError(
        _source(dataset),
        f"{found} static poses, fewer than the {needed} a calibration needs; measure more poses",
    )


def require_calibratable(dataset: io.Dataset, samples: StaticSamples, settings) -> str:
    """DatasetError unless the samples are spread in space and the held-out protocol's
    folds can be formed; returns the protocol."""
    source = _source(dataset)
    check_spread(kinematics.fk(dataset.robot, samples.q), source)
    protocol = inputs.protocol_of(dataset, samples, settings)
    try:
        validation.folds_for(samples, protocol, k=settings.cv, seed=settings.seed)
    except ValueError as err:
        raise DatasetError(source, f"held-out protocol {protocol!r}: {err}") from None
    return protocol


def check_dataset(path, settings: RunSettings = DEFAULTS) -> list[str]:
    """Validate a dataset folder as ``calib run`` would before its notebooks; the lines
    of ``describe``. DatasetError (one line, naming the file) for bad data."""
    dataset = io.load_dataset(path)
    test = iso_test(dataset)
    if dataset.kind == "timeseries":
        result = sync.synchronize(
            dataset.joints, dataset.tracker, dataset.robot, inputs.sync_settings(settings)
        )
        require_count(dataset, result.counts["static"], settings)
        samples = result.samples(dataset.tracker.path)
    else:
        samples = dataset.poses
        if test is None:
            require_count(dataset, len(samples), settings)
    if test is None:
        protocol = require_calibratable(dataset, samples, settings)
    else:  # an ISO 9283 test is evaluated, not calibrated: a run makes no such checks
        protocol = f"none (an ISO 9283 test: {len(test.pose_names)} poses)"
    return describe(dataset, samples, protocol)


def describe(dataset: io.Dataset, samples: StaticSamples, protocol: str) -> list[str]:
    """What a checked dataset holds, one fact per line (units: the file's, then SI)."""
    spec = dataset.spec
    lines = [
        f"{dataset.name}: {dataset.kind} dataset, {dataset.source}, robot {dataset.robot.name} "
        f"({dataset.robot.n_joints} joints), tool offset {_mm(dataset.robot.tool)} mm"
    ]
    if dataset.kind == "timeseries":
        joints, tracker = dataset.joints, dataset.tracker
        lines.append(
            f"joints: {joints.path.name} ({spec['joints'].get('format', 'csv')}, "
            f"{spec['joints'].get('angle_unit', 'rad')}), {len(joints.t)} samples over "
            f"{joints.t[-1] - joints.t[0]:.1f} s"
        )
        lines.append(
            f"tracker: {tracker.path.name} ({spec['tracker'].get('format', 'csv')}, "
            f"{spec['tracker']['length_unit']}), {len(tracker.t)} samples over "
            f"{tracker.t[-1] - tracker.t[0]:.1f} s"
        )
        lines.append(f"static samples after synchronisation: {len(samples)}")
    else:
        entry = spec["poses"]
        lines.append(
            f"poses: {samples.path.name} ({entry.get('format', 'csv')}; angles in "
            f"{entry['angle_unit']}, positions in {entry['length_unit']}), {len(samples)} rows"
        )
    groups = np.unique(samples.group)
    per_group = (
        "each row its own group"
        if len(groups) == len(samples)
        else (f"{len(samples) / len(groups):.1f} rows per group on average")
    )
    lines.append(f"groups: {len(groups)} ({per_group})")
    if samples.split is None:
        lines.append("split: none")
    else:
        train = int(np.sum(samples.split == "train"))
        lines.append(f"split: {train} train, {len(samples) - train} test")
    lines.append(f"held-out protocol: {protocol}")
    channels = [CHANNEL_NAMES[k] for k, v in samples.channels.as_dict().items() if v is not None]
    lines.append(f"channels: {', '.join(channels) if channels else 'none'}")
    if samples.channels.orientation is not None:
        lines.append(f"orientation: {_orientation_form(dataset)}")
    q = np.degrees(samples.q)
    lines.append(
        "joint ranges (deg): "
        + ", ".join(
            f"q{j + 1} {low:.1f}..{high:.1f}"
            for j, (low, high) in enumerate(zip(q.min(0), q.max(0), strict=True))
        )
    )
    xyz = samples.xyz * 1e3
    lines.append(
        "position ranges (mm, tracker frame): "
        + ", ".join(
            f"{axis} {low:.1f}..{high:.1f}"
            for axis, low, high in zip("xyz", xyz.min(0), xyz.max(0), strict=True)
        )
    )
    if samples.channels.sigma_xyz is not None:
        sigma = samples.channels.sigma_xyz * 1e3
        lines.append(
            "per-axis sigma (mm): "
            + ", ".join(
                f"{axis} {low:.4g}..{high:.4g}"
                for axis, low, high in zip("xyz", sigma.min(0), sigma.max(0), strict=True)
            )
        )
    return lines


def _orientation_form(dataset: io.Dataset) -> str:
    """The orientation convention of dataset.yaml, in words."""
    key = "tracker" if dataset.kind == "timeseries" else "poses"
    entry = dataset.spec[key].get("orientation")
    if not entry or entry.get("form") == "quaternion":
        return "quaternion (qw, qx, qy, qz)"
    if entry["form"] == "rotvec":
        return f"rotation vector ({entry['unit']})"
    return f"euler {entry['sequence']} {entry['axes']} ({entry['unit']})"


def _mm(vector) -> str:
    return "(" + ", ".join(f"{1e3 * v:.1f}" for v in vector) + ")"
