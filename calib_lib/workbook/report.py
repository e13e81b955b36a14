"""What the report notebooks compute and write, callable without a kernel.

One run folder ``<out>/<name>/`` holds: ``static/`` (the synchronised static
dataset of a recording), ``models/`` (model JSON files), ``tables/``,
``figures/``, ``table3.csv``, ``table3.md``, ``metrics.json``,
``notebooks/`` and ``report.html``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from calib_lib import io
from calib_lib.calibrate import models
from calib_lib.evaluate import metrics, validation
from calib_lib.io import StaticSamples

PAPER_CITATION = (
    "Khanesar et al., Improving the Positional Accuracy of Industrial Robots by Forward "
    "Kinematic Calibration Using Laser Tracker System (Table 3: measured UR5, 209 points)"
)


def static_folder(output_dir) -> Path:
    """Where a run keeps the static dataset synchronised from a recording."""
    return Path(output_dir) / "static"


def load_static(dataset, output_dir):
    """(original dataset, static dataset, samples) of a run.

    A static dataset is its own static data; a recording's comes from the
    run's ``static/`` folder, which the synchronisation notebook writes.
    """
    original = io.load_dataset(dataset)
    static = original if original.kind == "static" else io.load_dataset(static_folder(output_dir))
    return original, static, static.poses


def samples_of(dataset) -> StaticSamples:
    """Static samples of a dataset; a recording is synchronised with default settings."""
    if dataset.kind == "static":
        return dataset.poses
    from calib_lib import sync

    result = sync.synchronize(dataset.joints, dataset.tracker, dataset.robot)
    return StaticSamples(result.q, result.xyz, result.group, None, result.time)


def fitting_rows(samples: StaticSamples) -> np.ndarray:
    """Rows a model is fitted to: the "train" rows when there is a split, else all."""
    if samples.split is None:
        return np.arange(len(samples))
    return np.flatnonzero(samples.split == "train")


def source_line(dataset) -> str:
    """One line saying which data a result comes from."""
    kind = (
        "SIMULATED data (not a measurement)" if dataset.source == "simulated" else ("MEASURED data")
    )
    line = f"Data: {kind}, dataset '{dataset.name}', robot {dataset.robot.name}."
    return line + (f" Source: {dataset.citation}" if dataset.citation else "")


def table3_files(table, folder, dataset) -> tuple[Path, Path]:
    """Write table3.csv and table3.md (um) into folder."""
    folder = Path(folder)
    csv_path, md_path = folder / "table3.csv", folder / "table3.md"
    table.round(2).to_csv(csv_path)
    lines = [
        "# Table 3: FK error indexes (um)",
        "",
        source_line(dataset),
        "",
        "Protocol of the paper: hyperparameters by shuffled k-fold CV over all static "
        "points, scored on the points fitted.",
        "",
        f"Paper: {PAPER_CITATION}.",
        "",
    ]
    md_path.write_text("\n".join(lines + markdown_table(table.round(1))) + "\n")
    return csv_path, md_path


def markdown_table(table) -> list[str]:
    """Lines of a Markdown table of a DataFrame, its index levels as first columns."""
    frame = table.reset_index()
    header = [str(c) for c in frame.columns]
    rows = [
        [f"{v:g}" if isinstance(v, float) else str(v) for v in row]
        for row in frame.itertuples(index=False)
    ]
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + [
        "| " + " | ".join(row) + " |" for row in rows
    ]


def holdout(samples, robot, protocol: str, cv: int, seed: int) -> dict:
    """Held-out error statistics of nominal and mlssvr (nested grouped CV for mlssvr)."""
    folds = validation.folds_for(samples, protocol, k=cv, seed=seed)
    options = {"nominal": {}, "mlssvr": {"search": "grouped", "cv": cv, "seed": seed}}
    result = {}
    for method, opts in options.items():
        predicted = validation.heldout_predictions(method, samples, robot, folds, **opts)
        tested = np.isfinite(predicted[:, 0])
        result[method] = metrics.error_stats(predicted[tested], samples.xyz[tested])
    return result


def holdout_table(heldout: dict):
    """Held-out statistics per method (um) as a table."""
    import pandas as pd

    keys = ("mean3d_um", "rms_um", "p95_um", "max_um")
    rows = {
        m: {**{f"mae_{a}": v for a, v in s["mae_um"].items()}, **{k: s[k] for k in keys}}
        for m, s in heldout.items()
    }
    return pd.DataFrame(rows).T


def metrics_content(
    original, table3_stats: dict, heldout: dict, protocol: str, fitted: dict, output_dir
) -> dict:
    """The content of metrics.json (um; sync only for recordings)."""
    content = {
        "dataset": original.name,
        "data": original.source,
        "robot": original.robot.name,
        "citation": original.citation,
        "table3": table3_stats,
        "table3_protocol": "fitted and scored on the same static points (the paper's)",
        "holdout": heldout,
        "holdout_protocol": protocol,
        "hyperparameters": {
            "gamma": fitted["mlssvr"].gamma,
            "lam": fitted["mlssvr"].lam,
            "search": fitted["mlssvr"].search,
        },
    }
    if original.kind == "timeseries":
        sync = json.loads((static_folder(output_dir) / "sync.json").read_text())
        content["sync"] = {
            "offset_s": sync["offset_s"],
            "drift_ppm": sync["drift_ppm"],
            "static_count": sync["counts"]["static"],
        }
    return content


def write_metrics(folder, content: dict) -> Path:
    """metrics.json, keys sorted, floats as Python writes them."""
    path = Path(folder) / "metrics.json"
    path.write_text(json.dumps(content, indent=2, sort_keys=True) + "\n")
    return path


def add_to_metrics(output_dir, holdout: dict, extra: dict | None = None) -> Path:
    """Read-modify-write metrics.json: more ``holdout`` entries and top-level keys.

    Notebook 04 adds the held-out statistics of its models (same keys as the
    others) to the metrics.json that notebook 03 wrote.
    """
    path = Path(output_dir) / "metrics.json"
    content = json.loads(path.read_text())
    content.setdefault("holdout", {}).update(holdout)
    content.update(extra or {})
    return write_metrics(output_dir, content)


def model_path(output_dir, method: str) -> Path:
    return Path(output_dir) / "models" / f"{method}.json"


def load_models(output_dir) -> dict:
    return {m: models.load(model_path(output_dir, m)) for m in ("nominal", "mlssvr")}
