"""calib run, report and batch: the whole pipeline on one dataset or many."""

from __future__ import annotations

import sys
from pathlib import Path

from calib_lib.values import Number
from calib_lib.workbook.cli.options import add_settings, settings_of, the_out


def _run_pipeline(dataset, args) -> None:
    from calib_lib.workbook import metrics_file, pipeline
    from calib_lib.workbook.folder import RunFolder
    from calib_lib.workbook.summary_page import first_warnings

    folder = RunFolder(pipeline.run(dataset, args.out, settings_of(args), progress=True))
    print(f"report written to {folder.report}")
    metrics = metrics_file.read(folder.metrics)
    print(_headline(metrics))
    for line in first_warnings(metrics):
        print(f"warning: {line}", file=sys.stderr)


def _headline(metrics: dict) -> str:
    """The held-out mean 3D error of the nominal model and of the recommended one, or an
    ISO 9283 test's largest AP_p and RP_l per stage."""
    if "iso9283" in metrics:
        stages = {}
        for row in metrics["iso9283"]:
            ap, rp = stages.get(row["stage"], (0.0, 0.0))
            stages[row["stage"]] = (max(ap, row["AP_p"]), max(rp, row["RP_l"]))
        return "ISO 9283, largest over the poses: " + "; ".join(
            f"{stage} AP_p {ap:.4f} mm, RP_l {rp:.4f} mm" for stage, (ap, rp) in stages.items()
        )
    from calib_lib.evaluate.recommendation import recommended
    from calib_lib.workbook import metrics_file

    errors = metrics_file.compared(metrics)
    best = recommended(errors)
    return (
        f"held-out mean 3D error ({metrics['holdout_protocol']}): nominal "
        f"{errors['nominal']['mean3d_um']:.1f} um, recommended model {best} "
        f"{errors[best]['mean3d_um']:.1f} um"
    )


def _run(args) -> None:
    _run_pipeline(args.dataset, args)


def _report(args) -> None:
    if args.robot:
        from calib_lib.workbook import pipeline

        out = pipeline.run_kinematics_report(args.robot, Path(args.out))
        print(f"report written to {out}")
        return
    from calib_lib import config
    from calib_lib.workbook.steps.inputs import default_dataset

    dataset = args.dataset or (config.REAL_UR5_DIR if args.real else default_dataset())
    _run_pipeline(dataset, args)


def _batch(args) -> None:
    from calib_lib.workbook import batch

    result = batch.run_batch(
        args.datasets,
        args.out,
        glob=args.glob,
        workers=args.workers,
        scheduler=args.scheduler,
        force=args.force,
        progress=not args.no_progress,
        settings=settings_of(args),
    )
    for r in result.failed:
        print(f"failed: {r['dataset']}: {r['error']}", file=sys.stderr)
    c = result.counts
    print(
        f"{len(result.rows)} dataset(s): {c['ok']} ok, {c['skipped']} skipped (up to date), "
        f"{c['failed']} failed in {result.elapsed_s:.0f} s -> {result.summary_html}"
    )
    if result.exit_status:
        raise SystemExit(result.exit_status)  # 1: some dataset failed


def _run_options(p, command: str) -> None:
    p.add_argument("--out", default="reports", help="output folder; writes OUT/<name>/")
    p.set_defaults(outputs=the_out)
    add_settings(p, command)


def add_run(sub) -> None:
    p = sub.add_parser("run", help="the whole pipeline (notebooks 00-04) on one dataset")
    p.add_argument("dataset", help="dataset folder (timeseries or static)")
    _run_options(p, "run")
    p.set_defaults(func=_run)


def add_report(sub) -> None:
    p = sub.add_parser("report", help="calib run on the default, a given or the real dataset")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--dataset", help="dataset folder (default: the paper scenario, seed 0)")
    which.add_argument(
        "--real", action="store_true", help="the real UR5 dataset of data/raw/ur5-jacobi2025"
    )
    which.add_argument("--robot", help="only the derivation notebook, for this robot")
    _run_options(p, "report")
    p.set_defaults(func=_report)


def add_batch(sub) -> None:
    p = sub.add_parser("batch", help="calib run on many datasets, with a summary")
    p.add_argument("datasets", nargs="*", metavar="DATASET", help="dataset folders")
    p.add_argument(
        "--glob",
        action="append",
        default=[],
        metavar="PATTERN",
        help="also the dataset folders matching a quoted pattern, e.g. 'data/raw/*' (repeatable)",
    )
    p.add_argument(
        "--workers",
        type=Number(low=1, high=1024, whole=True),
        help="datasets at a time (default: number of cores)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on Dask: 'local' (a LocalCluster of --workers processes) or the address "
        "of a running scheduler, tcp://host:8786 or tls://host:8786, which must answer "
        "within 30 s (needs pip install calib_lib[dask])",
    )
    p.add_argument("--force", action="store_true", help="run up-to-date datasets again")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _run_options(p, "batch")
    p.set_defaults(func=_batch)
