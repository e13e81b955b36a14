"""Step 05 (ISO 9283 tests only): pose accuracy AP and repeatability RP per pose, before
calibration and, with a calibrated model, after.

``iso9283`` writes into a run folder (the pipeline's, staged by it);
``summary_html`` is the report's title and summary of a test; ``evaluate_into`` is
``calib iso9283 evaluate``: the step into its own folder,
staged and published as a whole (kind ``EVALUATION_KIND``: it replaces only an
earlier evaluation) and apart from the dataset and the model (``check_apart``).
``IsoStep.warnings``: AP after calibration above AP before at every pose, and a
registered model's (calib register's) residual far above its own fit residual
(``registration.stored_warning``), which calib iso9283 evaluate prints on stderr.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from html import escape
from pathlib import Path

from calib_lib import io
from calib_lib.calibrate import models, registration
from calib_lib.errors import DatasetError
from calib_lib.evaluate import iso9283 as iso
from calib_lib.evaluate.iso9283 import Iso9283Result, evaluate_iso9283, iso_test
from calib_lib.files import check_apart, staged_folder, write_text
from calib_lib.plots.iso9283 import attained_positions
from calib_lib.workbook import metrics_file
from calib_lib.workbook.folder import RunFolder, save_figure
from calib_lib.workbook.steps.inputs import identity

EVALUATION_KIND = "iso9283-evaluation"  # the .calib-output marker of evaluate_into's folder


@dataclass(frozen=True)
class IsoStep:
    """What notebook 05 shows."""

    dataset: io.Dataset
    result: Iso9283Result
    figure: object
    model: str  # the calibrated model's file name, or "" (before calibration only)
    registration: tuple[str, ...] = ()  # a registered model's residual warning

    def warnings(self) -> list[str]:
        """The result's (AP after above before), then the registered model's residual one."""
        return [*self.result.warnings(), *self.registration]


def load_model(path, dataset: io.Dataset):
    """A calibrated model JSON for the dataset's robot (DatasetError when it does not fit)."""
    model = models.load(path)
    if model.robot.n_joints != dataset.robot.n_joints:
        raise DatasetError(
            path,
            f"a model of {model.robot.n_joints} joints; dataset {dataset.name} has "
            f"{dataset.robot.n_joints}",
        )
    return model


def iso9283(data: io.Dataset, folder: RunFolder, model: str = "") -> IsoStep:
    """Evaluate an ISO 9283 test dataset; writes iso9283.csv, iso9283.md and iso9283.png."""
    test = iso_test(data)
    if test is None:
        raise DatasetError(
            data.folder / "dataset.yaml",
            "not an ISO 9283 test: its poses file has no pose and cycle columns",
        )
    result = evaluate_iso9283(test, load_model(model, data) if model else None)
    write_text(folder.iso9283("csv"), result.table.to_csv(index=False, float_format="%.6f"))
    write_text(folder.iso9283("md"), result.markdown())
    figure = attained_positions(result)
    save_figure(figure, folder.iso9283("png"), dpi=110)
    metrics_file.update(
        folder.metrics,
        **identity(data, folder),
        iso9283=result.table.to_dict(orient="records"),
    )
    name = model and str(model).rsplit("/", 1)[-1]
    return IsoStep(data, result, figure, name, tuple(registration_warnings(model)))


def registration_warnings(model: str = "") -> list[str]:
    """The residual warning a registered model file carries (calib register's), or none."""
    registered = json.loads(Path(model).read_text()).get("registration") if model else None
    return registration.stored_warning(registered)


def evaluate_into(dataset_folder, out, model=None) -> IsoStep:
    """The step on the dataset ``dataset_folder`` (with the model JSON ``model``, or before
    calibration only) written as the folder ``out``; nothing is written when it is refused."""
    data = io.load_dataset(dataset_folder)
    check_apart(out, [data.folder, *data.input_files, *filter(None, [model])])
    with staged_folder(out, EVALUATION_KIND, replace=True) as tmp:
        return iso9283(data, RunFolder(tmp), model or "")


def summary_html(table, name: str, model: str = "") -> str:
    """The top of an ISO 9283 test's report: its title, the verdict, the caveats (frame
    mismatch, cycle count, a registered model's residual) and AP_p before and after per pose
    with RP_l, in mm; ``table`` is the test's (``Iso9283Result.table``, or metrics.json's
    ``iso9283`` rows); ``model`` the model file's path; every value escaped."""
    import pandas as pd

    table = pd.DataFrame(table)
    rows = iso.per_pose(table)
    head = "".join(f"<th>{escape(str(c))}</th>" for c in rows.columns)
    body = "".join(
        "<tr>"
        + "".join(
            f"<td>{v:.4f}</td>" if isinstance(v, float) else f"<td>{escape(str(v))}</td>"
            for v in row
        )
        + "</tr>"
        for row in rows.itertuples(index=False)
    )
    lines = [*iso.caveats(table), *registration_warnings(model)]
    caveats = "".join(f"<li>{escape(line)}</li>" for line in lines)
    shown_name = Path(model).name if model else ""
    after = f" and after, with the model <code>{escape(shown_name)}</code>" if model else " only"
    listed = f'<ul class="warnings">{caveats}</ul>' if caveats else ""
    return f"""<section id="summary"><h1>ISO 9283 test: {escape(name)}</h1>
<p>Pose accuracy AP_p and repeatability RP_l per pose, before calibration{after}.</p>
<p><strong>{escape(iso.verdict(table))}</strong></p>
{listed}
<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>
</section>"""
