"""``calib register``: a saved model re-registered to a dataset of a later tracker session.

The dataset's static samples (a recording synchronised first; with a
``split`` column its "train" rows, the "test" rows left to check the result)
fix the new tracker frame (``calibrate.registration``). The registered model
is a model file of the same method, which every command that takes a model
reads, with a ``registration`` entry beside it: the session's dataset, the
change of frame and the residuals per pose (the loaders ignore it). It
replaces only an earlier model file (``files.check_file_output``) and is
none of its inputs (``check_apart``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from calib_lib import io
from calib_lib.calibrate import models, registration
from calib_lib.files import check_apart, check_file_output, write_json
from calib_lib.workbook.fitting import is_model
from calib_lib.workbook.settings import RunSettings
from calib_lib.workbook.steps import inputs


@dataclass(frozen=True)
class Registered:
    """A registered model, its report and where it was saved."""

    model: object
    report: registration.Registration
    path: Path

    def summary_lines(self) -> list[str]:
        """The report's lines, then where the model went."""
        return [
            *self.report.summary_lines(),
            f"{self.model.method} model in the new tracker frame -> {self.path}",
        ]


def register_dataset(model_file, dataset, out, settings: RunSettings) -> Registered:
    """Re-register the model of ``model_file`` to the dataset's samples; save it as ``out``."""
    data = io.load_dataset(dataset)
    check_apart(out, [model_file, data.folder, *data.input_files])
    check_file_output(out, "a model file of calib fit", is_model)
    model = models.load(model_file)
    samples = inputs.samples_of(data, settings)
    rows = inputs.fitting_rows(samples)
    registered, report = registration.register(model, samples.subset(rows), rows)
    spec = registered.to_dict() | {"registration": report.to_dict()}
    path = write_json(out, spec, indent=1, sort_keys=False)
    return Registered(registered, report, path)
