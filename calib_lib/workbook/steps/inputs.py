"""What the steps share: the run's dataset and folder, and earlier steps' results.

A step that needs an earlier step's output gets it here: loaded from the run
folder when its key file says it was made from the same inputs and settings
(``workbook.cache``), computed and saved when it was not. So every notebook
also runs on its own, and one run by hand with other settings recomputes.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np

from calib_lib import config, io, sync
from calib_lib.calibrate.models import specs
from calib_lib.evaluate import validation
from calib_lib.files import write_text
from calib_lib.io import StaticSamples
from calib_lib.workbook import cache
from calib_lib.workbook.folder import RunFolder, save_csv
from calib_lib.workbook.provenance import input_hashes
from calib_lib.workbook.settings import RunSettings

DEFAULT_DATASET = "sim-paper-seed0"  # the paper scenario, seed 0
DEFAULT_ISO_TEST = "sim-iso9283-seed0"  # the simulated ISO 9283 test, seed 0
MIN_STATIC = 10  # fewest static samples a run calibrates (the hybrid's residual fit needs 10)


def default_dataset() -> Path:
    """The default dataset (paper scenario, seed 0), simulated into data/raw/ if missing
    or written by another version of the simulator."""
    from calib_lib.simulate import write_recording

    return _simulated_default(DEFAULT_DATASET, "paper", "the default dataset", write_recording)


def default_iso_test() -> Path:
    """The default ISO 9283 test (simulated, seed 0), simulated into data/raw/ if missing
    or written by another version of the simulator."""
    from calib_lib.simulate.iso9283 import write_iso_test

    return _simulated_default(
        DEFAULT_ISO_TEST, "iso9283", "the default ISO 9283 test", write_iso_test
    )


def _simulated_default(name: str, scenario: str, what: str, write) -> Path:
    """data/raw/<name>: the scenario's seed 0, written by ``write`` when it is missing or
    another simulator wrote it."""
    from calib_lib.simulate import simulate

    folder = config.RAW_DIR / name
    if _needs_simulation(folder):
        print(f"simulating {what} into {folder}")
        write(simulate(scenario, seed=0), config.RAW_DIR, overwrite=True)
    return folder


def _needs_simulation(folder: Path) -> bool:
    """Whether a simulated default dataset is missing or its truth names another simulator."""
    from calib_lib.io.truth import truth_path
    from calib_lib.reading import load_yaml
    from calib_lib.simulate.writer import simulator_fingerprint

    truth = truth_path(folder)
    if not (folder / "dataset.yaml").is_file() or not truth.is_file():
        return True
    spec = load_yaml(truth, "truth file")
    return (
        not isinstance(spec, dict) or spec.get("simulator_fingerprint") != simulator_fingerprint()
    )


def open_run(dataset="", output_dir="", default=default_dataset) -> tuple[io.Dataset, RunFolder]:
    """The dataset and run folder of a notebook's parameters.

    dataset: a dataset folder, or "" for ``default()``; output_dir: the run
    folder, or "" for ``reports/<dataset name>``.
    """
    data = io.load_dataset(dataset or default())
    return data, RunFolder(Path(output_dir) if output_dir else config.REPORTS_DIR / data.name)


def sync_settings(settings: RunSettings) -> sync.SyncSettings:
    """The synchronisation settings of a run (``RunSettings.sync_values``)."""
    return sync.SyncSettings(**settings.sync_values())


def synchronised(data: io.Dataset, folder: RunFolder, settings: RunSettings) -> sync.SyncResult:
    """The recording's synchronisation: loaded from ``static/`` when made from these input
    files with these settings (its key ``static.key.json``), else computed and saved there."""
    wanted = sync_settings(settings)
    key = {"sync": asdict(wanted), "inputs": input_hashes(data)}
    if cache.fresh(folder.static, key):
        return sync.load(folder.static)
    cache.forget(folder.static)
    result = sync.synchronize(data.joints, data.tracker, data.robot, wanted)
    sync.save(result, data, folder.static)
    cache.remember(folder.static, key)
    return result


def static_samples(
    data: io.Dataset, folder: RunFolder, settings: RunSettings
) -> tuple[io.Dataset, StaticSamples]:
    """(static dataset, its samples): a static dataset itself, a recording's ``static/``."""
    if data.kind == "static":
        return data, data.poses
    synchronised(data, folder, settings)
    static = io.load_dataset(folder.static)
    return static, static.poses


def samples_of(data: io.Dataset, settings: RunSettings) -> StaticSamples:
    """Static samples of a dataset in memory: a recording is synchronised, nothing written."""
    if data.kind == "static":
        return data.poses
    result = sync.synchronize(data.joints, data.tracker, data.robot, sync_settings(settings))
    return result.samples(data.tracker.path)


def mlssvr_skip_reason(robot, samples: StaticSamples) -> str:
    """Why the paper's MLS-SVR cannot be fitted to these samples, or "" when it can.

    Its linear model has one coefficient per FK regressor (40 for a UR5): with
    fewer static samples than regressors they are not identifiable.
    """
    from calib_lib.robot import kinematics

    needed = len(kinematics.regressor_names(robot))
    if len(samples) >= needed:
        return ""
    return (
        f"MLS-SVR not identifiable: {len(samples)} static samples, fewer than its "
        f"{needed} regressors; skipped (the geometric models need fewer poses)"
    )


def fitting_rows(samples: StaticSamples) -> np.ndarray:
    """Rows a model is fitted to: the "train" rows when there is a split, else all."""
    if samples.split is None:
        return np.arange(len(samples))
    return np.flatnonzero(samples.split == "train")


def protocol_of(data: io.Dataset, samples: StaticSamples, settings: RunSettings) -> str:
    """The held-out protocol: the settings', else by dataset kind."""
    recording = data.kind == "timeseries"
    return settings.protocol or validation.default_protocol(samples, recording, settings.cv)


def model_key(method: str, options: dict, samples: StaticSamples, robot) -> dict:
    """The cache key of a model fitted to ``samples`` (``models.fit(method, ..., **options)``)."""
    return {
        "method": method,
        "options": options,
        "samples": cache.digest(samples),
        "robot": cache.digest(robot),
    }


def heldout_key(label: str, samples: StaticSamples, robot, folds, settings: RunSettings) -> dict:
    """The cache key of a label's held-out predictions on ``folds`` of ``samples``."""
    method, options = specs.label_options(label, settings.seed, settings.cv)
    key = model_key(method, options, samples, robot)
    return {"label": label, **key, "folds": cache.digest(_folds_json(folds))}


def heldout_predictions(
    label: str, samples: StaticSamples, robot, folds, folder: RunFolder, settings: RunSettings
) -> np.ndarray:
    """Held-out predictions (N, 3) m of a model label; NaN rows were never held out.

    Read from ``heldout/<label>.csv`` when its key (``heldout_key``: the label's
    options, the samples, the robot and the folds) matches, else computed
    (``validation.heldout_predictions``) and saved with its folds and key.
    """
    import pandas as pd  # the held-out tables only: calib fit needs none

    key = heldout_key(label, samples, robot, folds, settings)
    if cache.fresh(folder.heldout(label), key):
        return pd.read_csv(folder.heldout(label)).to_numpy(dtype=float)
    method, options = specs.label_options(label, settings.seed, settings.cv)
    predicted = validation.heldout_predictions(method, samples, robot, folds, **options)
    save_heldout(label, predicted, folds, folder, key)
    return predicted


def save_heldout(label: str, predicted, folds, folder: RunFolder, key: dict) -> None:
    """Write held-out predictions (N, 3) m of a label as ``heldout/<label>.csv`` with its
    folds (``<label>.folds.json``) and its cache key (``heldout_key``)."""
    import pandas as pd

    cache.forget(folder.heldout(label))
    write_text(folder.heldout(f"{label}.folds.json"), _folds_json(folds))
    frame = pd.DataFrame(predicted, columns=["x_m", "y_m", "z_m"])
    save_csv(frame, folder.heldout(label), index=False, float_format="%.17g")
    cache.remember(folder.heldout(label), key)


def _folds_json(folds) -> str:
    return json.dumps([np.asarray(f).tolist() for f in folds])


def identity(data: io.Dataset, folder: RunFolder) -> dict:
    """The metrics.json sections that say what was run on (and the sync of a recording)."""
    sections = {
        "dataset": data.name,
        "data": data.source,
        "robot": data.robot.name,
        "citation": data.citation,
    }
    if data.kind == "timeseries":
        summary = json.loads((folder.static / "sync.json").read_text())
        sections["sync"] = {
            "offset_s": summary["offset_s"],
            "drift_ppm": summary["drift_ppm"],
            "static_count": summary["counts"]["static"],
        }
    return sections
