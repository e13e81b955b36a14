"""Step 02: the paper's calibration, MLS-SVR on the FK regressors, beside the nominal model."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pandas as pd
from threadpoolctl import threadpool_limits

from calib_lib import io
from calib_lib.calibrate import models
from calib_lib.calibrate.models import specs
from calib_lib.io import StaticSamples
from calib_lib.workbook import cache
from calib_lib.workbook.folder import RunFolder, save_csv
from calib_lib.workbook.settings import RunSettings
from calib_lib.workbook.steps.inputs import (
    fitting_rows,
    mlssvr_skip_reason,
    model_key,
    static_samples,
)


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

    def regressor_line(self) -> str:
        """How many FK regressors (the MLS-SVR's inputs) this robot has, per axis."""
        from calib_lib.robot import kinematics

        robot = self.nominal.robot
        axes = [name.split(":")[0] for name in kinematics.regressor_names(robot)]
        per_axis = ", ".join(f"{axes.count(a)} in {a}" for a in "xyz")
        return (
            f"{robot.name}: {len(axes)} FK regressors ({per_axis}), derived from its "
            f"{robot.n_joints}-joint DH table"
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


def paper_keys(fitting: StaticSamples, robot, settings: RunSettings) -> dict:
    """{"nominal", "mlssvr"}: (fit options, cache key) of step 02's models on ``fitting``."""
    options = {
        "nominal": specs.options("nominal"),
        "mlssvr": specs.options(
            "mlssvr", seed=settings.seed, search=settings.search, cv=settings.cv
        ),
    }
    return {m: (o, model_key(m, o, fitting, robot)) for m, o in options.items()}


def fit_paper_models(data: io.Dataset, folder: RunFolder, settings: RunSettings) -> PaperFit:
    """Fit nominal and MLS-SVR to the fitting rows; write models/ (with their cache keys)
    and tables/."""
    static, samples = static_samples(data, folder, settings)
    fitting = samples.subset(fitting_rows(samples))
    keys = paper_keys(fitting, static.robot, settings)
    for method in keys:
        cache.forget(folder.model(method))
    nominal = models.fit("nominal", fitting, static.robot, **keys["nominal"][0])
    models.save(nominal, folder.model("nominal"))
    cache.remember(folder.model("nominal"), keys["nominal"][1])
    split = samples.split is not None
    skipped = mlssvr_skip_reason(static.robot, fitting)
    if skipped:
        return PaperFit(data, fitting, split, nominal, None, (), skipped)
    with threadpool_limits(1, user_api="blas"):  # the search's small solves: threads compete
        mlssvr = models.fit("mlssvr", fitting, static.robot, **keys["mlssvr"][0])
    models.save(mlssvr, folder.model("mlssvr"))
    cache.remember(folder.model("mlssvr"), keys["mlssvr"][1])
    save_csv(mlssvr.search_table, folder.table("hyperparameters.csv"), index=False)
    save_csv(mlssvr.coefficients(), folder.table("coefficients.csv"))
    return PaperFit(data, fitting, split, nominal, mlssvr, grid_edges(mlssvr.search_table))


def paper_models(data: io.Dataset, folder: RunFolder, settings: RunSettings) -> dict:
    """{"nominal", "mlssvr"}: step 02's models, loaded when their cache keys match these
    samples and settings, else fitted here (and saved); "mlssvr" is None when these
    samples cannot identify it (``mlssvr_skip_reason``)."""
    static, samples = static_samples(data, folder, settings)
    keys = paper_keys(samples.subset(fitting_rows(samples)), static.robot, settings)
    if all(cache.fresh(folder.model(m), key) for m, (_, key) in keys.items()):
        return {m: models.load(folder.model(m)) for m in keys}
    step = fit_paper_models(data, folder, settings)
    return {"nominal": step.nominal, "mlssvr": step.mlssvr}
