"""Run the workbook's notebooks with papermill and assemble the report.

``run(dataset, out)`` executes, for one dataset, the derivation notebook
(00), the synchronisation (01, recordings only), the MLS-SVR fit (02) and the
figures and Table 3 (03) and the models beyond the paper (04: geometric,
hybrid, identifiability, planning, compensation, pose-count study) into
``<out>/<name>/``, then joins them into one
self-contained ``report.html`` (code hidden, figures embedded). Every run
writes into a staging folder beside its destination, published by
``calib_lib.files.staged_folder`` (kind ``report``; it replaces only an
earlier report), so an interrupted or failed run never looks finished. The
output folder never is, contains or lies inside an input.
"""

from __future__ import annotations

from pathlib import Path

import nbformat
import papermill
from nbconvert import HTMLExporter

from calib_lib import config, io
from calib_lib.errors import DatasetError
from calib_lib.evaluate import validation
from calib_lib.files import check_apart, staged_folder
from calib_lib.io.validate import check_spread
from calib_lib.robot import kinematics
from calib_lib.robot.robots import BUILTIN, load_robot
from calib_lib.workbook import metrics_file, provenance
from calib_lib.workbook.describe import source_line
from calib_lib.workbook.folder import RunFolder
from calib_lib.workbook.settings import DEFAULTS, RunSettings
from calib_lib.workbook.steps import inputs

KERNEL = "python3"
DERIVE, SYNC, FIT, FIGURES = (
    "00_derive_kinematics",
    "01_synchronize",
    "02_fit_mlssvr",
    "03_figures_table3",
)
BEYOND = "04_beyond_the_paper"
REPORT_KIND = "report"  # the .calib-output marker of a run's folder
KINEMATICS_KIND = "kinematics-report"  # of calib report --robot's folder


def execute_notebook(name: str, out_dir: Path, parameters: dict, progress: bool = False) -> Path:
    """Execute notebooks/<name>.ipynb with parameters into out_dir; returns its path.

    A DatasetError raised inside the notebook is raised again here, with its
    message, so that the caller sees the file and the problem, not a kernel trace.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    output = out_dir / f"{name}.ipynb"
    try:
        papermill.execute_notebook(
            str(config.NOTEBOOKS_DIR / f"{name}.ipynb"),
            str(output),
            parameters=parameters,
            kernel_name=KERNEL,
            cwd=str(config.NOTEBOOKS_DIR),
            progress_bar=progress,
        )
    except papermill.PapermillExecutionError as err:
        if err.ename == "DatasetError":
            path, _, message = err.evalue.partition(": ")
            raise DatasetError(path, message) from None
        raise
    return output


def export_html(
    notebooks: list[Path], html: Path, title: str, preface: str = "", epilogue: str = ""
) -> Path:
    """One self-contained HTML page of executed notebooks, code cells hidden."""
    merged = nbformat.v4.new_notebook()
    if preface:
        merged.cells.append(nbformat.v4.new_markdown_cell(preface))
    for path in notebooks:
        merged.cells.extend(nbformat.read(path, as_version=4).cells)
    if epilogue:
        merged.cells.append(nbformat.v4.new_markdown_cell(epilogue))
    merged.metadata = nbformat.read(notebooks[0], as_version=4).metadata
    merged.metadata["title"] = title
    exporter = HTMLExporter(
        exclude_input=True, exclude_input_prompt=True, exclude_output_prompt=True
    )
    body, _ = exporter.from_notebook_node(merged)
    html.write_text(body, encoding="utf-8")
    return html


def run_kinematics_report(robot: str, out: Path) -> Path:
    """Notebook 00 for a robot into <out>/kinematics-<robot>/ (notebook + report.html)."""
    if str(robot).lower() not in BUILTIN:  # a robot YAML file: an input
        check_apart(out, [robot])
    final = Path(out) / f"kinematics-{load_robot(robot).name}"
    with staged_folder(final, KINEMATICS_KIND, replace=True) as tmp:
        notebook = execute_notebook(DERIVE, tmp / "notebooks", {"robot": robot})
        export_html([notebook], tmp / "report.html", f"Kinematics of {robot}")
    return final


def _robot_parameter(dataset) -> str:
    """The dataset's robot as notebook 00 takes it: a built-in name or an absolute path."""
    robot = str(dataset.spec["robot"])
    path = Path(robot)
    if not path.is_absolute() and (dataset.folder / path).is_file():
        return str((dataset.folder / path).resolve())
    return robot


def notebook_parameters(name: str, values: dict) -> dict:
    """The values of the parameters that notebooks/<name>.ipynb declares."""
    declared = papermill.inspect_notebook(str(config.NOTEBOOKS_DIR / f"{name}.ipynb"))
    return {key: values[key] for key in declared if key in values}


def preflight(dataset, folder: RunFolder, settings: RunSettings) -> int:
    """Check in-process, before any kernel starts, that the pipeline can run; returns N static.

    Synchronises a recording (once: the result goes to ``folder.static``, where
    every later step reads it), then checks that there are at least
    ``inputs.MIN_STATIC`` static samples (with fewer than the FK regressors the
    paper's MLS-SVR is skipped, the geometric models still run), that they are
    spread in space, and that the held-out protocol's folds can be formed.
    Raises DatasetError naming the file at fault.
    """
    needed = inputs.MIN_STATIC
    if dataset.kind == "timeseries":
        source = dataset.tracker.path
        found = inputs.synchronised(dataset, folder, settings).counts["static"]
        if found < needed:
            raise DatasetError(
                source,
                f"found {found} static points (speed below {settings.threshold_mm_s} mm/s), "
                f"{needed} are needed",
            )
    else:
        source = dataset.poses.path
        if len(dataset.poses.q) < needed:
            raise DatasetError(
                source,
                f"{len(dataset.poses.q)} static poses, fewer than the {needed} a calibration "
                "needs; measure more poses",
            )
    samples = inputs.static_samples(dataset, folder, settings)[1]
    check_spread(kinematics.fk(dataset.robot, samples.q), source)
    protocol = inputs.protocol_of(dataset, samples, settings)
    try:
        validation.folds_for(samples, protocol, k=settings.cv, seed=settings.seed)
    except ValueError as err:
        raise DatasetError(source, f"held-out protocol {protocol!r}: {err}") from None
    return len(samples)


def run(
    dataset_path,
    out,
    settings: RunSettings = DEFAULTS,
    progress: bool = False,
    before_publish=None,
) -> Path:
    """The whole pipeline for one dataset into <out>/<name>/; returns that folder.

    ``before_publish(folder)``, when given, is called on the complete staging
    folder just before it is renamed into place (the batch writes its record).
    """
    dataset = io.load_dataset(dataset_path)
    check_apart(out, [dataset.folder, *dataset.input_files])
    record = provenance.record(dataset, settings.parameters())
    final = Path(out).resolve() / dataset.name
    names = [DERIVE, SYNC, FIT, FIGURES, BEYOND]
    if dataset.kind != "timeseries":
        names.remove(SYNC)
    with staged_folder(final, REPORT_KIND, replace=True) as tmp:
        folder = RunFolder(tmp)
        values = settings.parameters() | {
            "dataset": str(dataset.folder.resolve()),
            "output_dir": str(tmp),
            "robot": _robot_parameter(dataset),
        }
        preflight(dataset, folder, settings)
        executed = [
            execute_notebook(name, folder.notebooks, notebook_parameters(name, values), progress)
            for name in names
        ]
        metrics_file.update(folder.metrics, provenance=record)
        preface = (
            f"# FK calibration report: {dataset.name}\n\n**{source_line(dataset)}**\n\n"
            f"Dataset folder: `{values['dataset']}`. Notebooks: " + ", ".join(names) + "."
        )
        export_html(
            [*executed[1:], executed[0]],
            folder.report,
            f"FK calibration: {dataset.name}",
            preface,
            _provenance_markdown(record),
        )
        if before_publish is not None:
            before_publish(tmp)
    return final


def _provenance_markdown(record: dict) -> str:
    """The provenance section at the end of the report."""
    git = record["git"]
    commit = git["commit"] or "unknown (not a git checkout)"
    lines = [
        "## Provenance",
        "",
        f"Workbook {record['workbook_version']}, commit `{commit}`"
        + (" with local changes" if git["dirty"] else "")
        + ".",
        "",
        "Packages: " + ", ".join(f"{k} {v}" for k, v in record["packages"].items()) + ".",
        "",
        "Parameters: " + ", ".join(f"`{k}={v!r}`" for k, v in record["parameters"].items()) + ".",
        "",
        "| input file | sha256 |",
        "|---|---|",
    ]
    lines += [f"| `{name}` | `{digest}` |" for name, digest in record["inputs_sha256"].items()]
    return "\n".join(lines)
