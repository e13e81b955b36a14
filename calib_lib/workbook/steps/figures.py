"""Step 03: the paper's Figures 6-11 and Table 3, and the honest held-out check beside them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from calib_lib import io, paper
from calib_lib.evaluate import metrics, validation
from calib_lib.files import write_text
from calib_lib.io import StaticSamples
from calib_lib.io.truth import read_truth
from calib_lib.plots import positions
from calib_lib.workbook import metrics_file
from calib_lib.workbook.describe import markdown_table, source_line
from calib_lib.workbook.folder import RunFolder, save_figure
from calib_lib.workbook.settings import RunSettings
from calib_lib.workbook.steps import inputs
from calib_lib.workbook.steps.fit import paper_models

PAPER_MODELS = ("nominal", "mlssvr")  # the uncalibrated and calibrated columns
TABLE3_PROTOCOL = "fitted and scored on the same static points (the paper's)"
SIMULATED_PAPER = (
    "On the simulated `paper` scenario the uncalibrated column matches the paper's by "
    "construction (the true robot's errors are sized to it); the calibrated column is a "
    "prediction, and it comes out lower than the paper's measured 20.9 um (about 14 um on "
    "seed 0). The simulator has the UR5's specified repeatability and the tracker's specified "
    "noise, but not the scatter within a dwell (about 18 um, 1 sigma per axis, e.g. the arm "
    "settling after a stop) that the paper's figure implies: no published UR5 figure sizes it, "
    "so it is left out (README, Simulator)."
)  # notebook 03 on the simulated paper scenario of the paper's robot


@dataclass(frozen=True)
class PaperFigures:
    """What notebook 03 shows. Positions in m, statistics in um."""

    dataset: io.Dataset
    points: StaticSamples  # the fitted points, as the paper scores them
    uncalibrated: np.ndarray
    calibrated: np.ndarray | None  # None when MLS-SVR was skipped
    figures: dict  # figure number -> matplotlib figure
    table3: pd.DataFrame
    protocol: str
    heldout: dict  # model -> error statistics on held-out samples
    comparable: bool = True  # the paper's robot and protocol: its columns stand beside ours
    scenario: str = ""  # the simulated scenario (truth file), "" for measured data

    def heldout_table(self) -> pd.DataFrame:
        return heldout_table(self.heldout)

    def table3_text(self) -> str:
        """What Table 3 sets beside this dataset's columns, in Markdown."""
        if not self.comparable:
            return (
                "The paper's values are not set beside these: they are of another robot or "
                "another hyperparameter search, not comparable with this dataset's."
            )
        text = "The paper's values (a measured UR5, 209 points) stand beside ours."
        if self.scenario == "paper":
            text += "\n\n" + SIMULATED_PAPER
        return text


def heldout_table(heldout: dict) -> pd.DataFrame:
    """Held-out statistics per model (um): MAE per axis and 3D mean, RMS, p95, max."""
    keys = ("mean3d_um", "rms_um", "p95_um", "max_um")
    rows = {
        m: {**{f"mae_{a}": v for a, v in s["mae_um"].items()}, **{k: s[k] for k in keys}}
        for m, s in heldout.items()
    }
    return pd.DataFrame(rows).T


def write_table3(table: pd.DataFrame, folder: RunFolder, dataset, comparable: bool) -> None:
    """table3.csv and table3.md (um); the paper's citation where its columns stand beside."""
    write_text(folder.table3("csv"), table.round(2).to_csv())
    lines = [
        "# Table 3: FK error indexes (um)",
        "",
        source_line(dataset),
        "",
        "Protocol of the paper: hyperparameters by shuffled k-fold CV over all static "
        "points, scored on the points fitted.",
        "",
        f"Paper: {paper.CITATION}." if comparable else "Paper's values: not comparable, left out.",
        "",
    ]
    write_text(folder.table3("md"), "\n".join(lines + markdown_table(table.round(1))) + "\n")


def paper_figures(data: io.Dataset, folder: RunFolder, settings: RunSettings) -> PaperFigures:
    """Figures 6-11, Table 3 and the held-out nominal and MLS-SVR errors; writes them and
    their sections of metrics.json."""
    static, samples = inputs.static_samples(data, folder, settings)
    fitted = paper_models(data, folder, settings)
    points = samples.subset(inputs.fitting_rows(samples))
    mlssvr = fitted["mlssvr"]  # None when these samples cannot identify it
    uncalibrated = fitted["nominal"].predict(points.q)
    calibrated = None if mlssvr is None else mlssvr.predict(points.q)
    figures = {}
    for number, axis in zip((6, 7, 8, 9, 10, 11), "xyzxyz", strict=True):
        draw = positions.axis_positions if number < 9 else positions.axis_errors
        figures[number] = draw(points.xyz, uncalibrated, calibrated, axis, number)
        save_figure(figures[number], folder.figure(f"fig{number:02d}.png"))
    stats = {"uncalibrated": metrics.axis_stats(uncalibrated, points.xyz)}
    if mlssvr is not None:
        stats["calibrated"] = metrics.axis_stats(calibrated, points.xyz)
    comparable = paper.comparable(static.robot.name, settings.search)
    table3 = metrics.table3(stats["uncalibrated"], stats.get("calibrated"), comparable)
    write_table3(table3, folder, data, comparable)
    protocol = inputs.protocol_of(data, samples, settings)
    folds = validation.folds_for(samples, protocol, k=settings.cv, seed=settings.seed)
    heldout = {}
    for model in PAPER_MODELS if mlssvr is not None else PAPER_MODELS[:1]:
        with threadpool_limits(1, user_api="blas"):  # many small fits: threads only compete
            predicted = inputs.heldout_predictions(
                model, samples, static.robot, folds, folder, settings
            )
        tested = np.isfinite(predicted[:, 0])
        heldout[model] = metrics.error_stats(predicted[tested], samples.xyz[tested])
    metrics_file.update(
        folder.metrics,
        **inputs.identity(data, folder),
        table3=stats,
        table3_protocol=TABLE3_PROTOCOL,
        holdout=heldout,
        holdout_protocol=protocol,
        holdout_folds=len(folds),
        hyperparameters=(
            {"skipped": inputs.mlssvr_skip_reason(static.robot, points)}
            if mlssvr is None
            else {"gamma": mlssvr.gamma, "lam": mlssvr.lam, "search": mlssvr.search}
        ),
    )
    truth = read_truth(data.folder)
    scenario = str(truth.spec.get("scenario", "")) if truth else ""
    return PaperFigures(
        data,
        points,
        uncalibrated,
        calibrated,
        figures,
        table3,
        protocol,
        heldout,
        comparable,
        scenario,
    )
