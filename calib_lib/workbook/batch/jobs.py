"""One dataset of a batch: the up-to-date check, the run in a worker, its batch record.

A dataset's output ``OUT/<name>/`` is what ``calib run`` writes, plus
``batch.json``, the batch record: the sha256 of every input file, the
parameters and the code fingerprint (``code_fingerprint``) it was made with.
The worker runs the pipeline, which stages the output in a hidden folder
beside ``OUT/<name>/``; the record is written into the finished staging folder
just before the pipeline renames it into place, so a folder of that name is
complete and recorded, or absent (a failed run leaves no new output; an
earlier complete output of the same dataset stays, as with ``calib run``).

Up to date (skipped unless ``force``): ``OUT/<name>/`` has ``report.html``,
``metrics.json`` and ``batch.json``; the input hashes and parameters of both
``metrics.json``'s provenance and ``batch.json`` equal the current ones; and
the record's code fingerprint equals the current one.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

from calib_lib import __version__, config
from calib_lib.errors import DatasetError
from calib_lib.files import write_text
from calib_lib.workbook import metrics_file
from calib_lib.workbook.batch import summary
from calib_lib.workbook.folder import RunFolder

RECORD = "batch.json"
STATUSES = ("ok", "failed", "skipped")


@dataclass(frozen=True)
class Job:
    """What a worker needs to run one dataset (plain values: it is pickled)."""

    source: str  # absolute dataset folder
    name: str  # dataset name, the output folder's name
    out: str  # absolute output folder of the batch
    parameters: dict = field(default_factory=dict)  # keyword arguments of pipeline.run


def code_fingerprint() -> dict:
    """What a result depends on besides its inputs and parameters.

    The workbook version, the sha256 of every file of the ``calib_lib``
    package and of the notebooks (their bytes, so uncommitted edits count and
    a commit that changes neither does not), and the versions of the main
    packages.
    """
    from calib_lib.workbook import provenance

    digest = hashlib.sha256()
    for name, path in fingerprinted_files():
        digest.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    return {
        "workbook_version": __version__,
        "code_sha256": digest.hexdigest(),
        "packages": provenance.package_versions(),
    }


def fingerprinted_files() -> list[tuple[str, Path]]:
    """(name, path) of every file of the calib_lib package and of every notebook, sorted."""
    package = Path(__file__).resolve().parents[2]  # calib_lib/, from calib_lib/workbook/batch/
    code = sorted(
        p
        for p in package.rglob("*")
        if p.is_file() and "__pycache__" not in p.parts and p.suffix not in (".pyc", ".pyo")
    )
    notebooks = sorted(config.NOTEBOOKS_DIR.glob("*.ipynb"))
    files = [(f"calib_lib/{p.relative_to(package)}", p) for p in code]
    return files + [(f"notebooks/{p.name}", p) for p in notebooks]


def read_json(path: Path) -> dict | None:
    """A JSON object from a file, or None when it is missing or not valid JSON."""
    try:
        value = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return value if isinstance(value, dict) else None


def plain(value):
    """A value as it comes back from JSON (tuples become lists, keys strings)."""
    return json.loads(json.dumps(value))


def up_to_date(final: Path, inputs: dict, parameters: dict, code: dict) -> bool:
    """Whether ``final`` is a complete batch output of these inputs, parameters and code."""
    final = Path(final)
    record, folder = read_json(final / RECORD), RunFolder(final)
    if record is None or not folder.report.is_file():
        return False
    try:
        metrics = metrics_file.read(folder.metrics)
    except DatasetError:
        return False
    provenance = metrics.get("provenance") or {}
    inputs, parameters = plain(inputs), plain(parameters)
    return (
        record.get("inputs_sha256") == inputs == provenance.get("inputs_sha256")
        and record.get("parameters") == parameters == provenance.get("parameters")
        and record.get("code") == plain(code)
    )


def one_line(err: BaseException) -> str:
    """An exception as the one line a summary shows: a DatasetError as ``<file>: <what>``."""
    from calib_lib.errors import DatasetError

    if isinstance(err, DatasetError):
        text = str(err)
    else:
        ename, evalue = getattr(err, "ename", None), getattr(err, "evalue", None)
        if ename:  # papermill.PapermillExecutionError: the exception raised in a cell
            text = f"{ename}: {evalue}"
        else:
            text = f"{type(err).__name__}: {err}"
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    return " ".join(lines)[:500] or type(err).__name__


def row(job_or_name, status: str, error: str = "", elapsed_s: float = 0.0, **columns) -> dict:
    """One summary row (see ``calib_lib.workbook.batch.summary``)."""
    name = job_or_name.name if isinstance(job_or_name, Job) else str(job_or_name)
    return {"dataset": name, "status": status, "error": error, "elapsed_s": elapsed_s, **columns}


def execute(job: Job) -> dict:
    """Run one dataset's pipeline in this (worker) process; returns its summary row.

    Never raises for a failing dataset: any exception becomes a ``failed`` row
    with its one-line message.
    """
    from calib_lib.workbook.batch import kernels

    kernels.prepare_worker()
    start = time.perf_counter()
    try:
        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=1):
            final = _run_and_publish(job)
        columns = summary.metric_columns(metrics_file.read(RunFolder(final).metrics))
        return row(job, "ok", elapsed_s=time.perf_counter() - start, **columns)
    except Exception as err:  # one dataset's failure never stops the batch
        return row(job, "failed", one_line(err), elapsed_s=time.perf_counter() - start)


def _run_and_publish(job: Job) -> Path:
    """The pipeline into ``OUT/<name>/``, its batch record written before it is published."""
    from calib_lib.workbook import pipeline
    from calib_lib.workbook.settings import RunSettings

    start = time.perf_counter()

    def write_record(folder: Path) -> None:
        metrics = metrics_file.read(RunFolder(folder).metrics)
        if metrics.get("dataset") != job.name:
            raise RuntimeError(
                f"{job.source}: the dataset's name changed during the batch "
                f"({job.name!r} -> {metrics.get('dataset')!r})"
            )
        provenance = metrics.get("provenance", {})
        record = {
            "dataset": job.name,
            "source": job.source,
            "parameters": provenance.get("parameters"),
            "inputs_sha256": provenance.get("inputs_sha256"),
            "code": code_fingerprint(),
            "elapsed_s": round(time.perf_counter() - start, 3),
            "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        }
        write_text(folder / RECORD, json.dumps(record, indent=2, sort_keys=True) + "\n")

    settings = RunSettings.from_parameters(job.parameters)
    return pipeline.run(job.source, job.out, settings, before_publish=write_record)
