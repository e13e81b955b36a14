"""Run the workbook's notebooks with papermill and assemble the report.

``run(dataset, out)`` executes, for one dataset, the derivation notebook
(00), the synchronisation (01, recordings only), the MLS-SVR fit (02) and the
figures and Table 3 (03) and the models beyond the paper (04: geometric,
hybrid, identifiability, planning, compensation, pose-count study) into
``<out>/<name>/``, then joins them into one self-contained ``report.html``
that works offline: a summary first (``summary_page``), code hidden, figures
embedded, equations as MathML, no script but the summary's 3D view. Every run
writes into a staging folder beside its destination, published by
``calib_lib.files.staged_folder`` (kind ``report``; it replaces only an
earlier report), so an interrupted or failed run never looks finished. The
output folder never is, contains or lies inside an input.
"""

from __future__ import annotations

import os
import sys
import time
from html import escape
from pathlib import Path

# jsonschema checks the "iri" formats with rfc3987_syntax when that is installed (an extra
# of jupyter-events), and importing it compiles 38 grammars: 1.5 s of every run. No notebook
# schema uses those formats, so a run's process goes without it (jsonschema skips them).
sys.modules.setdefault("rfc3987_syntax", None)

import nbformat
import papermill
from bs4 import BeautifulSoup
from nbconvert import HTMLExporter

from calib_lib import config, io
from calib_lib.errors import DatasetError
from calib_lib.evaluate.iso9283 import iso_test
from calib_lib.files import check_apart, staged_folder, write_text
from calib_lib.progress import PREFIX as PROGRESS_PREFIX
from calib_lib.robot.robots import BUILTIN, load_robot
from calib_lib.workbook import checking, html_safety, mathml, metrics_file, provenance, summary_page
from calib_lib.workbook.folder import RunFolder
from calib_lib.workbook.settings import DEFAULTS, RunSettings
from calib_lib.workbook.steps import inputs
from calib_lib.workbook.steps.iso9283 import summary_html as iso_summary_html

KERNEL = "python3"
DERIVE, SYNC, FIT, FIGURES = (
    "00_derive_kinematics",
    "01_synchronize",
    "02_fit_mlssvr",
    "03_figures_table3",
)
BEYOND = "04_beyond_the_paper"
ISO9283 = "05_iso9283"  # instead of 01-04 for an ISO 9283 test dataset
WHAT = {
    DERIVE: "symbolic FK and regressors",
    SYNC: "clock offset and drift, static points",
    FIT: "nominal model and the paper's MLS-SVR",
    FIGURES: "Table 3, Figures 6-11, held-out validation",
    BEYOND: "geometric and hybrid models, identifiability, planning, compensation",
    ISO9283: "ISO 9283 pose accuracy and repeatability",
}  # what each notebook does, in its progress line
REPORT_KIND = "report"  # the .calib-output marker of a run's folder
KINEMATICS_KIND = "kinematics-report"  # of calib report --robot's folder


def execute_notebook(name: str, out_dir: Path, parameters: dict, progress: bool = False) -> Path:
    """Execute notebooks/<name>.ipynb with parameters into out_dir; returns its path.

    The kernel runs over IPC sockets (``workbook.kernels.kernel_manager``): no kernel
    warnings on the console. With ``progress``, one line on stdout: the
    notebook, what it does and its time in s (``failed`` when it fails); a long
    notebook's progress lines (``calib_lib.progress``) are printed below it as they
    come, and then the line again with the time.
    A DatasetError raised inside the notebook is raised again here, with its
    message, so that the caller sees the file and the problem, not a kernel trace.
    """
    from calib_lib.workbook.kernels import kernel_manager

    out_dir.mkdir(parents=True, exist_ok=True)
    output = out_dir / f"{name}.ipynb"
    console = _ProgressLines() if progress else None
    if progress:
        print(f"{name}: {WHAT[name]} ...", end="", flush=True)
    start = time.perf_counter()
    try:
        papermill.execute_notebook(
            str(config.NOTEBOOKS_DIR / f"{name}.ipynb"),
            str(output),
            parameters=parameters,
            kernel_name=KERNEL,
            cwd=str(config.NOTEBOOKS_DIR),
            progress_bar=False,
            kernel_manager_class=kernel_manager(),
            stdout_file=console,
        )
    except BaseException as err:
        if progress:
            print(" failed", flush=True)
        if isinstance(err, papermill.PapermillExecutionError) and err.ename == "DatasetError":
            path, _, message = err.evalue.partition(": ")
            raise DatasetError(path, message) from None
        raise
    if progress:
        again = f"{name}: {WHAT[name]} ..." if console.shown else ""
        print(f"{again} {time.perf_counter() - start:.1f} s", flush=True)
    return output


def _without_progress(output):
    """A cell output without its progress lines (None when nothing else is left)."""
    if output.output_type != "stream":
        return output
    lines = "".join(output.text).splitlines(keepends=True)
    kept = "".join(line for line in lines if not line.startswith(PROGRESS_PREFIX))
    return nbformat.from_dict({**output, "text": kept}) if kept else None


class _ProgressLines:
    """papermill's ``stdout_file`` of a notebook: its progress lines, on stdout as they come
    (the first on a line of its own), the rest of its output left out."""

    def __init__(self):
        self.shown = 0
        self._pending = ""

    def write(self, text: str) -> None:
        *lines, self._pending = (self._pending + text).split("\n")
        for line in lines:
            if line.startswith(PROGRESS_PREFIX):
                start = "" if self.shown else "\n"
                print(f"{start}  {line.removeprefix(PROGRESS_PREFIX)}", flush=True)
                self.shown += 1

    def flush(self) -> None:
        pass


def export_html(
    notebooks: list[Path],
    html: Path,
    title: str,
    preface: str = "",
    epilogue: str = "",
    published: Path | None = None,
) -> Path:
    """One self-contained page of executed notebooks, code cells hidden, that works offline.

    Equations become MathML (``workbook.mathml``); the page is sanitised
    (``html_safety.sanitise``: no script, no network reference) and its absolute
    paths made relative to the folder the page is read from (``published``, when
    html is written into a staging folder that is renamed to it later). ``preface`` and
    ``epilogue`` are HTML of the caller (escaped by it), added after the
    sanitising before and after the notebooks. Progress lines
    (``calib_lib.progress``) are left out.
    """
    merged = nbformat.v4.new_notebook()
    for path in notebooks:
        merged.cells.extend(nbformat.read(path, as_version=4).cells)
    for cell in merged.cells:
        if cell.cell_type == "code":
            cell.outputs = [o for o in map(_without_progress, cell.outputs) if o is not None]
    merged.metadata = nbformat.read(notebooks[0], as_version=4).metadata
    merged.metadata["title"] = title
    equations = mathml.Equations()
    equations.protect(merged)
    exporter = HTMLExporter(
        exclude_input=True, exclude_input_prompt=True, exclude_output_prompt=True
    )
    body, _ = exporter.from_notebook_node(merged)
    page = BeautifulSoup(equations.restore(body), "html.parser")
    html_safety.sanitise(page)
    written = Path(html).parent
    html_safety.relative_paths(page, published or written, written)
    main = page.find("main") or page.body
    if preface:
        main.insert(0, BeautifulSoup(preface, "html.parser"))
    if epilogue:
        main.append(BeautifulSoup(epilogue, "html.parser"))
    write_text(Path(html), str(page))
    return Path(html)


def run_kinematics_report(robot: str, out: Path) -> Path:
    """Notebook 00 for a robot into <out>/kinematics-<robot>/ (notebook + report.html);
    a robot YAML's relative path is taken against the caller's working directory."""
    name = load_robot(robot).name  # an unknown robot: one line naming what the user gave
    if str(robot).lower() not in BUILTIN:  # a robot YAML file: an input
        robot = str(Path(robot).expanduser().absolute())
        check_apart(out, [robot])
    final = Path(out) / f"kinematics-{name}"
    with staged_folder(final, KINEMATICS_KIND, replace=True) as tmp:
        notebook = execute_notebook(DERIVE, tmp / "notebooks", {"robot": robot})
        export_html([notebook], tmp / "report.html", f"Kinematics of {robot}", published=final)
    return final


def notebook_values(dataset, settings: RunSettings, output_dir: Path) -> dict:
    """Every notebook parameter of a run, its paths absolute (the notebooks run in
    notebooks/): the settings, the dataset folder, the run folder, the robot."""
    return settings.parameters() | {
        "dataset": str(dataset.folder.resolve()),
        "output_dir": str(Path(output_dir).absolute()),
        "robot": dataset.robot_model,
    }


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
    if dataset.kind == "timeseries":
        found = inputs.synchronised(dataset, folder, settings).counts["static"]
    else:
        found = len(dataset.poses.q)
    checking.require_count(dataset, found, settings)
    samples = inputs.static_samples(dataset, folder, settings)[1]
    checking.require_calibratable(dataset, samples, settings)
    return len(samples)


def run(
    dataset_path,
    out,
    settings: RunSettings = DEFAULTS,
    progress: bool = False,
    before_publish=None,
) -> Path:
    """The whole pipeline for one dataset into <out>/<name>/; returns that folder.

    The inputs' sha256 of the provenance are taken once more before publishing,
    and when a step fails: a file that changed while the notebooks read it is
    a DatasetError naming it, and nothing is published
    (``provenance.unchanged_inputs``).
    ``before_publish(folder)``, when given, is called on the complete staging
    folder just before it is renamed into place (the batch writes its record).
    """
    dataset = io.load_dataset(dataset_path)
    check_apart(
        out, [dataset.folder, *dataset.input_files, *([settings.model] if settings.model else [])]
    )
    record = provenance.record(dataset, settings.parameters())
    final = Path(out).resolve() / dataset.name
    if iso_test(dataset) is not None:  # five poses visited 30 times: a test, not a calibration
        names = [DERIVE, ISO9283]
    else:
        names = [DERIVE, SYNC, FIT, FIGURES, BEYOND]
        if dataset.kind != "timeseries":
            names.remove(SYNC)
    hashes = record["inputs_sha256"]
    with (
        staged_folder(final, REPORT_KIND, replace=True) as tmp,
        provenance.unchanged_inputs(dataset, hashes),
    ):
        folder = RunFolder(tmp)
        values = notebook_values(dataset, settings, tmp)
        if ISO9283 not in names:
            preflight(dataset, folder, settings)
        executed = [
            execute_notebook(name, folder.notebooks, notebook_parameters(name, values), progress)
            for name in names
        ]
        metrics_file.update(folder.metrics, provenance=record)
        _assemble_report(dataset, folder, final, settings, executed, record)
        if before_publish is not None:
            before_publish(tmp)
    return final


def _assemble_report(dataset, folder: RunFolder, final: Path, settings, executed, record) -> Path:
    """report.html of a run whose notebooks have run: the summary (of a calibration; an
    ISO 9283 test's section is its own summary), the notebooks (the derivation last), the
    provenance."""
    order = [*executed[1:], executed[0]]
    contents = ", ".join(f"<code>{escape(path.stem)}</code>" for path in order)
    preface = f"<p>Sections: {contents}.</p>"
    title = f"FK calibration: {dataset.name}"
    if iso_test(dataset) is None:
        static, samples = inputs.static_samples(dataset, folder, settings)
        rows = inputs.fitting_rows(samples)
        summary = summary_page.summarise(folder, samples, static.robot, rows)
        dataset_folder = os.path.relpath(dataset.folder.resolve(), final)
        preface = summary_page.html(summary, dataset_folder) + preface
    else:  # its title and summary: AP before and after, RP, the verdict and caveats
        table = metrics_file.read(folder.metrics)["iso9283"]
        preface = iso_summary_html(table, dataset.name, settings.model) + preface
        title = f"ISO 9283 test: {dataset.name}"
    return export_html(
        order,
        folder.report,
        title,
        preface,
        _provenance_html(record),
        published=final,
    )


def _provenance_html(record: dict) -> str:
    """The provenance section at the end of the report (every value escaped)."""
    e = escape
    git = record["git"]
    commit = git["commit"] or "unknown (not a git checkout)"
    packages = ", ".join(f"{e(k)} {e(str(v))}" for k, v in record["packages"].items())
    parameters = ", ".join(
        f"<code>{e(k)}={e(repr(v))}</code>" for k, v in record["parameters"].items()
    )
    rows = "".join(
        f"<tr><td><code>{e(name)}</code></td><td><code>{e(digest)}</code></td></tr>"
        for name, digest in record["inputs_sha256"].items()
    )
    dirty = " with local changes" if git["dirty"] else ""
    return f"""<section id="provenance"><h2>Provenance</h2>
<p>Workbook {e(record["workbook_version"])}, commit <code>{e(commit)}</code>{dirty}.</p>
<p>Packages: {packages}.</p>
<p>Parameters: {parameters}.</p>
<table><thead><tr><th>input file</th><th>sha256</th></tr></thead><tbody>{rows}</tbody></table>
</section>"""
