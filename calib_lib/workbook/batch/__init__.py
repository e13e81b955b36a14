"""Batch runs: the pipeline of ``calib run`` on many datasets, locally or on a Dask cluster.

``run_batch(datasets, out, workers=N)`` runs ``calib_lib.workbook.pipeline.run`` for
every dataset folder into ``out/<name>/``, N at a time, and writes
``out/summary.csv`` and ``out/summary.html``. On the command line: ``calib
batch DATASET... [--glob 'data/raw/*'] [--workers N] [--scheduler ADDRESS]
[--force] --out DIR`` (exit status 0 when every dataset succeeded or was up
to date, 1 when any failed).

- Before anything runs, every dataset is read (a folder that cannot be read
  is a failed row at once) and the names are checked: two folders with one
  name would write one output folder, so that is an error of the batch, as
  is an output folder that is, contains or lies inside a dataset or one of
  its files; a dataset named like the summary files is a failed row.
- An up-to-date dataset (same input sha256, same parameters, same code
  fingerprint: see ``calib_lib.workbook.batch.jobs``) is skipped unless ``force``.
- The others run in worker processes (``engines.run_local``: a process pool
  of N spawned processes; ``engines.run_dask``: Dask distributed), each with
  one numerical thread and kernels over IPC sockets with retried start-ups
  (``calib_lib.workbook.batch.kernels``). A failing dataset is a failed row with its
  one-line message; it never stops the others and leaves no output that
  looks complete.

Modules: ``jobs`` (one dataset: up-to-date check, run, batch record),
``kernels`` (worker set-up), ``engines`` (process pool, Dask), ``summary``
(summary.csv and summary.html).

Example::

    from calib_lib.workbook.batch import run_batch
    result = run_batch(["data/raw/a", "data/raw/b"], "reports/batch", workers=2)
    result.counts          # {'ok': 2, 'skipped': 0, 'failed': 0}
    result.exit_status     # 0
"""

from __future__ import annotations

import glob as globbing
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from calib_lib.errors import DatasetError, UsageError
from calib_lib.files import check_apart, check_folder_output
from calib_lib.parallel import cores as default_workers
from calib_lib.workbook import metrics_file, provenance
from calib_lib.workbook.batch import engines, jobs, summary
from calib_lib.workbook.batch.jobs import Job, code_fingerprint, up_to_date
from calib_lib.workbook.folder import RunFolder
from calib_lib.workbook.settings import DEFAULTS, RunSettings

__all__ = [
    "BatchResult",
    "Job",
    "Plan",
    "code_fingerprint",
    "default_workers",
    "find_datasets",
    "plan_batch",
    "run_batch",
    "up_to_date",
]


@dataclass
class Plan:
    """What a batch will do: jobs to run, and the rows already known (skipped or unreadable)."""

    rows: list[dict | None] = field(default_factory=list)  # in the order given; None: to run
    jobs: list[Job] = field(default_factory=list)
    position: dict[str, int] = field(default_factory=dict)  # dataset name -> row


@dataclass
class BatchResult:
    """The rows of a batch (in the order given) and where its summary is."""

    rows: list[dict]
    out: Path
    summary_csv: Path
    summary_html: Path
    elapsed_s: float = 0.0

    @property
    def counts(self) -> dict[str, int]:
        return {s: sum(r["status"] == s for r in self.rows) for s in jobs.STATUSES}

    @property
    def failed(self) -> list[dict]:
        return [r for r in self.rows if r["status"] == "failed"]

    @property
    def exit_status(self) -> int:
        """0 when every dataset succeeded or was up to date, 1 when any failed."""
        return 1 if self.failed else 0


def find_datasets(datasets=(), patterns=()) -> list[Path]:
    """Dataset folders: those given, then the matches of each glob pattern, without repeats.

    A pattern keeps the folders with a dataset.yaml among its matches (so
    ``data/raw/*`` skips the simulator's ``*.truth.yaml`` files); a pattern
    that matches none is an error, as is an empty list.
    """
    found = [Path(d) for d in datasets]
    for pattern in patterns:
        matches = sorted(
            Path(p)
            for p in globbing.glob(str(Path(pattern).expanduser()))
            if (Path(p) / "dataset.yaml").is_file()
        )
        if not matches:
            raise DatasetError(pattern, "the pattern matches no dataset folder (with dataset.yaml)")
        found += matches
    if not found:
        raise UsageError("no datasets: give dataset folders or --glob PATTERN")
    unique, seen = [], set()
    for path in found:
        key = path.resolve()
        if key not in seen:
            seen.add(key)
            unique.append(path)
    return unique


def plan_batch(paths, out, parameters: dict, force: bool = False) -> Plan:
    """Read every dataset, check that names are unique, decide what runs and what is skipped."""
    from calib_lib import io
    from calib_lib.workbook.pipeline import REPORT_KIND

    out = Path(out).resolve()
    code = code_fingerprint()
    plan, sources = Plan(), {}
    for path in paths:
        check_apart(out, [path])
        try:
            dataset = io.load_dataset(path)
        except DatasetError as err:
            name = Path(path).resolve().name
            plan.rows.append(jobs.row(name, "failed", jobs.one_line(err), source=str(path)))
            continue
        check_apart(out, dataset.input_files)
        if dataset.name in summary.FILES:
            message = f"dataset name {dataset.name!r} is the name of the batch's summary file"
            error = jobs.one_line(DatasetError(dataset.folder / "dataset.yaml", message))
            plan.rows.append(jobs.row(dataset.name, "failed", error, source=str(path)))
            continue
        if dataset.name in sources:
            raise DatasetError(
                dataset.folder / "dataset.yaml",
                f"dataset name {dataset.name!r} is also the name of {sources[dataset.name]}; "
                "names must be unique in a batch (each names its output folder)",
            )
        source = str(dataset.folder.resolve())
        sources[dataset.name] = source
        plan.position[dataset.name] = len(plan.rows)
        final = out / dataset.name
        check_folder_output(final, REPORT_KIND)  # a user's folder there: the batch is refused
        if not force and up_to_date(final, provenance.input_hashes(dataset), parameters, code):
            columns = summary.metric_columns(metrics_file.read(RunFolder(final).metrics))
            plan.rows.append(jobs.row(dataset.name, "skipped", source=source, **columns))
        else:
            plan.rows.append(None)
            plan.jobs.append(Job(source, dataset.name, str(out), dict(parameters)))
    return plan


def run_batch(
    datasets=(),
    out="reports",
    *,
    glob=(),
    workers: int | None = None,
    scheduler: str | None = None,
    force: bool = False,
    progress: bool = True,
    settings: RunSettings = DEFAULTS,
) -> BatchResult:
    """The pipeline on many datasets into ``out/<name>/``, with ``out/summary.{csv,html}``.

    Args:
        datasets: dataset folders.
        out: output folder of the batch.
        glob: glob patterns of more dataset folders (e.g. ``"data/raw/*"``).
        workers: datasets run at a time (default: the number of cores); with a
            running Dask scheduler, its workers decide.
        scheduler: None for the local process pool; ``"local"`` for a Dask
            LocalCluster; or a Dask scheduler address (``"tcp://host:8786"``).
        force: run up-to-date datasets again.
        progress: a progress bar over datasets on stderr.
        settings: the run settings of every dataset (``RunSettings``).

    Returns:
        A BatchResult; ``exit_status`` is 1 when any dataset failed.

    Raises:
        DatasetError: two datasets with one name, or a glob matching nothing.
        UsageError: no datasets, workers < 1, Dask missing, a malformed scheduler
            address or a scheduler that does not answer as one within
            ``engines.SCHEDULER_TIMEOUT_S``, an output folder that is, contains or
            lies inside an input.
    """
    start = time.perf_counter()
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise UsageError(f"--workers {workers}: give at least 1")
    parameters = settings.parameters()
    if scheduler is not None:
        engines.check_scheduler(scheduler)
    out = Path(out).resolve()
    summary.check_outputs(out)
    paths = find_datasets(datasets, glob)
    plan = plan_batch(paths, out, parameters, force)
    out.mkdir(parents=True, exist_ok=True)
    rows = list(plan.rows)
    if scheduler is not None:
        run = engines.run_dask(plan.jobs, scheduler, workers)
    else:
        run = engines.run_local(plan.jobs, workers)
    from tqdm import tqdm

    sources = {job.name: job.source for job in plan.jobs}
    with tqdm(
        total=len(rows), desc="batch", unit="dataset", file=sys.stderr, disable=not progress
    ) as bar:
        bar.update(len(rows) - len(plan.jobs))
        for r in run:
            r.setdefault("source", sources[r["dataset"]])
            rows[plan.position[r["dataset"]]] = r
            bar.update(1)
            bar.set_postfix(failed=sum(x is not None and x["status"] == "failed" for x in rows))
    names = {i: name for name, i in plan.position.items()}
    ordered = [
        r if r is not None else jobs.row(names[i], "failed", "no result from the engine")
        for i, r in enumerate(rows)
    ]
    engine = f"Dask scheduler {scheduler}" if scheduler else f"local pool of {workers} workers"
    settings = ", ".join(f"{k}={v!r}" for k, v in parameters.items())
    notes = f"Output folder {out}. Parameters: {settings}. Engine: {engine}."
    csv_path = summary.write_csv(ordered, out / summary.CSV)
    title = f"Batch summary: {out.name}"
    html_path = summary.write_html(ordered, out / summary.HTML, title, notes)
    return BatchResult(ordered, out, csv_path, html_path, time.perf_counter() - start)
