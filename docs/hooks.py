"""mkdocs hook: the measured figures of the docs, as tables made from committed result files.

A line ``<!-- results: NAME -->`` in a page becomes the table NAME of ``TABLES``, built at
build time from committed result files: ``tests/data/expected/`` (the default run's
metrics.json and table3.csv, which tests/e2e/test_default_run.py ties to a fresh default run) and
``benchmarks/results/accuracy.json`` (benchmarks/bench_accuracy.py), so no figure is typed
twice.
Values in um, rounded to 0.1 um (Table 3 as written in its CSV).
"""

import csv
import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXPECTED = ROOT / "tests" / "data" / "expected"
BENCH = ROOT / "benchmarks" / "results"
LABELS = ("nominal", "mlssvr", "geometric", "geometric+compliance", "hybrid", "auto")
PLACEHOLDER = re.compile(r"^<!-- results: ([\w-]+) -->$", flags=re.M)
STATS = ("mae_um", "mean3d_um", "rms_um", "p95_um", "max_um")


def metrics() -> dict:
    return json.loads((EXPECTED / "default-metrics.json").read_text(encoding="utf-8"))


def table(header: list[str], rows: list[list]) -> str:
    """A markdown table; numbers with one decimal."""
    cells = [[f"{c:.1f}" if isinstance(c, float) else str(c) for c in row] for row in rows]
    lines = [header, ["---"] * len(header), *cells]
    return "\n".join("| " + " | ".join(line) + " |" for line in lines)


def stat_row(label: str, stats: dict) -> list:
    return [label, stats["mae_um"]["mean"], *(stats[k] for k in STATS[1:]), stats["n"]]


STAT_HEADER = ["model", "MAE", "mean 3D", "RMS 3D", "p95 3D", "max 3D", "n"]


def table3() -> str:
    with open(EXPECTED / "default-table3.csv", newline="", encoding="utf-8") as f:
        rows = [list(r.values()) for r in csv.DictReader(f)]  # as written: 2 decimals
    header = ["", "axis", "calibrated", "uncalibrated", "paper calibrated", "paper uncalibrated"]
    return table(header, rows)


def holdout() -> str:
    m = metrics()
    beyond = m["beyond"]
    rows = [stat_row(name, m["holdout"][name]) for name in ("nominal", "mlssvr", "geometric")]
    rows.append(stat_row("geometric+compliance", beyond["geometric_compliance_holdout"]))
    rows += [stat_row(name, m["holdout"][name]) for name in ("hybrid", "auto")]
    rows.append(stat_row("noise floor (the true model)", beyond["noise_floor_holdout"]))
    return table(STAT_HEADER, rows)


def compensation() -> str:
    reached = metrics()["beyond"]["compensation"]
    return table(STAT_HEADER, [stat_row(name, stats) for name, stats in reached.items()])


def ablation() -> str:
    rows = [
        [r["model"], r["mean3d_um"], r["fold_sd_um"], r["terms"]]
        for r in metrics()["beyond"]["auto"]["ablation"]
    ]
    return table(["row", "mean 3D", "fold sd", "terms"], rows)


def sync() -> str:
    s = metrics()["sync"]
    rows = [["clock offset (s)", f"{s['offset_s']:.6f}"], ["drift (ppm)", f"{s['drift_ppm']:.4f}"]]
    rows.append(["static samples", s["static_count"]])
    return table(["", "default run"], rows)


def accuracy() -> dict:
    return json.loads((BENCH / "accuracy.json").read_text(encoding="utf-8"))


def real_ur5() -> str:
    real = accuracy()["real-ur5-jacobi2025"]
    rows = [
        [label, *(real[label][k] for k in ("mean3d_um", "p95_um", "max_um"))] for label in LABELS
    ]
    return table(["model", "mean 3D", "p95 3D", "max 3D"], rows)


def floor_ratios() -> str:
    """Held-out MAE and mean 3D over the noise floor's, simulated ``paper`` and ``factory``."""
    bench = accuracy()
    names = ("simulated-paper", "simulated-factory")
    ratios = ("floor_ratio_mae", "floor_ratio_mean3d")
    rows = [
        [label, *(f"{bench[name][label][r]:.3f}" for name in names for r in ratios)]
        for label in LABELS
    ]
    header = ["model", "paper: MAE", "paper: mean 3D", "factory: MAE", "factory: mean 3D"]
    return table(header, rows)


TABLES = {
    "table3": table3,
    "holdout": holdout,
    "compensation": compensation,
    "ablation": ablation,
    "sync": sync,
    "real-ur5": real_ur5,
    "floor-ratios": floor_ratios,
}


def render(markdown: str) -> str:
    """``markdown`` with each results placeholder replaced by its table."""
    return PLACEHOLDER.sub(lambda match: TABLES[match.group(1)](), markdown)


def on_page_markdown(markdown, **kwargs):
    return render(markdown)
