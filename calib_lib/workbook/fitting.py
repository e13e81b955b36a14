"""``calib fit``: one calibration model fitted to a dataset, saved, with its exports.

A recording is synchronised first (with the run settings' synchronisation);
with a ``split`` column only the "train" rows are fitted. The model file
replaces only an earlier model file (``files.check_file_output``); the exports
of a geometric or hybrid model are one folder, staged and published (kind
``exports``: it replaces only earlier exports). Neither is, contains or lies
inside the dataset's files, nor each other (``check_apart``).
``Fitted.warnings`` are the implausible fitted values
(``calibrate.plausibility_findings``: a wrong tool offset with the value to put in
dataset.yaml, a wrong robot model, a units mix-up, over 10 % outliers), which
``calib fit`` prints on stderr.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from calib_lib import io
from calib_lib.calibrate import exports, models, plausibility_findings
from calib_lib.calibrate.export_notes import export_notes
from calib_lib.calibrate.models import specs
from calib_lib.errors import DatasetError
from calib_lib.files import check_apart, check_file_output, staged_folder
from calib_lib.workbook.settings import RunSettings
from calib_lib.workbook.steps import inputs

EXPORTS_KIND = "exports"  # the .calib-output marker of the exports folder


def is_model(path: Path) -> bool:
    """Whether the file is a model file that ``models.load`` reads."""
    try:
        models.load(path)
    except DatasetError:
        return False
    return True


@dataclass(frozen=True)
class Fitted:
    """A model fitted by ``fit_dataset``, where it was saved and its exports."""

    method: str
    model: object
    dataset: str
    samples: int
    path: Path
    exports: tuple[Path, ...]

    def summary_lines(self) -> list[str]:
        """What was fitted, to how many samples; the auto choice, the identified and fixed
        parameters and the outliers of the geometric models; the exports."""
        lines = [
            f"{self.method} model of {self.dataset} fitted to {self.samples} static samples "
            f"-> {self.path}"
        ]
        model = self.model
        geometric = getattr(model, "geometric", model)
        if self.method == "auto":
            lines.append(f"auto chose: {model.terms.label()} (by grouped CV inside the samples)")
        if self.method in ("geometric", "hybrid", "auto"):
            fixed = [n for n, f in zip(geometric.names, geometric.free, strict=True) if not f]
            lines.append(
                f"{int(geometric.free.sum())} parameters identified; fixed: {', '.join(fixed)}"
            )
            if geometric.robust:
                lines.append(
                    f"{len(geometric.outliers)} outliers flagged: rows "
                    f"{geometric.outliers.tolist()}"
                )
        if self.exports:
            lines.append("exports: " + ", ".join(str(f) for f in self.exports))
            lines.append(export_notes(self.model)[0])
        return lines

    def warnings(self) -> list[str]:
        """``warning:`` lines of the implausible fitted values (``plausibility_findings``;
        none for a nominal or MLS-SVR model, which fit no geometry), then the exports'
        warning of implausible controller values (``export_notes.flags_note``)."""
        found = plausibility_findings.warning_lines(self.model, self.method)
        if self.exports:  # the files' "WARNING: ..." comment, as a console line
            notes = export_notes(self.model)[1:]
            found += [f"warning: {w.removeprefix('WARNING: ')}" for w in notes if w]
        return found


def _write_exports(model, folder: Path) -> tuple[Path, ...]:
    """The exports of a geometric or hybrid model, published as ``folder``; their paths."""
    with staged_folder(folder, EXPORTS_KIND, replace=True) as tmp:
        written = exports.write_all(model, tmp, export_notes(model))
        names = [path.name for path in written.values()]
    return tuple(folder / name for name in names)


def fit_dataset(
    dataset,
    out,
    method: str,
    settings: RunSettings,
    robust: str | None = None,
    compliance: bool = False,
    exports_dir=None,
) -> Fitted:
    """Fit ``method`` to the dataset's static samples and save it as ``out``; with
    ``exports_dir``, also the exports of a geometric or hybrid model there.

    robust: the geometric models' robust loss ("soft_l1", "huber") or None;
    compliance: also fit the gravity compliance of joints 2 and 3.
    """
    data = io.load_dataset(dataset)
    sources = [data.folder, *data.input_files]
    check_apart(out, sources)
    check_file_output(out, "a model file of calib fit", is_model)
    if exports_dir:
        check_apart(exports_dir, sources, "--exports")
        check_apart(out, [exports_dir], what="the --exports folder")
    samples = inputs.samples_of(data, settings)
    samples = samples.subset(inputs.fitting_rows(samples))
    options = specs.options(
        method,
        seed=settings.seed,
        search=settings.search,
        cv=settings.cv,
        robust=robust or False,
        compliance=compliance,
    )
    model = models.fit(method, samples, data.robot, **options)
    written = _write_exports(model, Path(exports_dir)) if exports_dir else ()
    path = models.save(model, out)
    return Fitted(method, model, data.name, len(samples), path, written)
