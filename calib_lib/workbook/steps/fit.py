"""Step 02: the paper's calibration, MLS-SVR on the FK regressors, beside the nominal model."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pandas as pd

from calib_lib import io
from calib_lib.calibrate import models
from calib_lib.io import StaticSamples
from calib_lib.workbook.folder import RunFolder, save_csv
from calib_lib.workbook.settings import RunSettings
from calib_lib.workbook.steps.inputs import fitting_rows, mlssvr_skip_reason, static_samples


@dataclass(frozen=True)
class PaperFit:
    """What notebook 02 shows: the fitted samples, both models and the search."""

    dataset: io.Dataset
    fitting: StaticSamples
    split: bool
    nominal: object
    mlssvr: object | None  # None when skipped (``skipped`` says why)
    edges: tuple[str, ...]  # grid axes on whose edge the best point lies
    skipped: str = ""

    def summary_line(self) -> str:
        return (
            f"{len(self.fitting)} static samples in {len(set(self.fitting.group))} groups fitted"
            + (" (the train rows of the split)" if self.split else "")
        )

    def best_line(self) -> str:
        if self.mlssvr is None:
            return self.skipped
        m = self.mlssvr
        line = f"best: gamma = 2^{math.log2(m.gamma):g}, lambda = 2^{math.log2(m.lam):g}"
        if self.edges:
            line += (
                f"; note: the best point lies on the edge of the toolbox's grid in "
                f"{list(self.edges)}; the optimum may lie beyond it"
            )
        return line

    def best_points(self, n: int = 10) -> pd.DataFrame:
        best = self.mlssvr.search_table.sort_values("mse").head(n).copy()
        best["rmse_um"] = best["mse"] ** 0.5 * 1e6
        return best.drop(columns="log2_p")


def grid_edges(table: pd.DataFrame) -> tuple[str, ...]:
    """The grid axes (log2_gamma, log2_lam) on whose edge the lowest CV MSE lies."""
    best = table.loc[table.mse.idxmin()]
    return tuple(
        name
        for name in ("log2_gamma", "log2_lam")
        if best[name] in (table[name].min(), table[name].max())
    )


def fit_paper_models(data: io.Dataset, folder: RunFolder, settings: RunSettings) -> PaperFit:
    """Fit nominal and MLS-SVR to the fitting rows; write models/ and tables/."""
    static, samples = static_samples(data, folder, settings)
    fitting = samples.subset(fitting_rows(samples))
    nominal = models.fit("nominal", fitting, static.robot)
    models.save(nominal, folder.model("nominal"))
    split = samples.split is not None
    skipped = mlssvr_skip_reason(static.robot, fitting)
    if skipped:
        return PaperFit(data, fitting, split, nominal, None, (), skipped)
    mlssvr = models.fit(
        "mlssvr", fitting, static.robot, search=settings.search, cv=settings.cv, seed=settings.seed
    )
    models.save(mlssvr, folder.model("mlssvr"))
    save_csv(mlssvr.search_table, folder.table("hyperparameters.csv"), index=False)
    save_csv(mlssvr.coefficients(), folder.table("coefficients.csv"))
    return PaperFit(data, fitting, split, nominal, mlssvr, grid_edges(mlssvr.search_table))


def paper_models(data: io.Dataset, folder: RunFolder, settings: RunSettings) -> dict:
    """{"nominal", "mlssvr"}: step 02's models, loaded when saved, else fitted here;
    "mlssvr" is None when these samples cannot identify it (``mlssvr_skip_reason``)."""
    nominal, mlssvr = folder.model("nominal"), folder.model("mlssvr")
    if nominal.is_file() and mlssvr.is_file():
        return {"nominal": models.load(nominal), "mlssvr": models.load(mlssvr)}
    step = fit_paper_models(data, folder, settings)
    return {"nominal": step.nominal, "mlssvr": step.mlssvr}
