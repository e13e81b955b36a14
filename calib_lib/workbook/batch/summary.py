"""The summary of a batch: OUT/summary.csv and OUT/summary.html, one row per dataset.

Columns: ``dataset``, ``status`` (ok, failed or skipped), ``error`` (the
failure's one-line message), ``static_count``, ``offset_s`` and ``drift_ppm``
(recordings), the Mean row of Table 3 (``table3_<uncalibrated|calibrated>_
<mae|sigma>_um``), per held-out method ``holdout_<method>_mae_um`` (mean of the
axes) and ``holdout_<method>_mean3d_um``, ``elapsed_s`` (this batch's time on
the dataset; 0 when skipped) and ``source`` (the dataset folder). Skipped
datasets show the numbers of their existing output. Both files are written to
a staging name and renamed (``calib_lib.files.write_text``); each replaces
only an earlier summary (by its first line: ``check_outputs``, before the
batch runs), never a user's file or a folder.
"""

from __future__ import annotations

import csv
import html
import io
import time
from pathlib import Path
from urllib.parse import quote

from calib_lib.files import check_file_output, write_text

CSV, HTML = "summary.csv", "summary.html"
FILES = (CSV, HTML)  # no dataset of a batch may take these names
FIXED = ("dataset", "status", "error")
HTML_START = '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>Batch summary'

MEASURED = (
    "static_count",
    "offset_s",
    "drift_ppm",
    "table3_uncalibrated_mae_um",
    "table3_uncalibrated_sigma_um",
    "table3_calibrated_mae_um",
    "table3_calibrated_sigma_um",
)
TRAILING = ("elapsed_s", "source")
DECIMALS = {"offset_s": 6, "drift_ppm": 3, "elapsed_s": 1}


def metric_columns(metrics: dict) -> dict:
    """The summary's columns from one metrics.json (missing entries are left out)."""
    columns = {}
    sync = metrics.get("sync") or {}
    for key in ("static_count", "offset_s", "drift_ppm"):
        if key in sync:
            columns[key] = sync[key]
    for model, table in (metrics.get("table3") or {}).items():
        for stat in ("mae_um", "sigma_um"):
            if "mean" in table.get(stat, {}):
                columns[f"table3_{model}_{stat}"] = table[stat]["mean"]
    for method, stats in (metrics.get("holdout") or {}).items():
        if "mean" in stats.get("mae_um", {}):
            columns[f"holdout_{method}_mae_um"] = stats["mae_um"]["mean"]
        if "mean3d_um" in stats:
            columns[f"holdout_{method}_mean3d_um"] = stats["mean3d_um"]
    return columns


def columns_of(rows: list[dict]) -> list[str]:
    """Column order: fixed, measured, held-out per method (nominal first), trailing."""
    methods = []
    for r in rows:
        for key in r:
            if key.startswith("holdout_") and key.endswith("_mean3d_um"):
                method = key[len("holdout_") : -len("_mean3d_um")]
                if method not in methods:
                    methods.append(method)
    methods.sort(key=lambda m: (m != "nominal", m))
    holdout = [f"holdout_{m}_{s}" for m in methods for s in ("mae_um", "mean3d_um")]
    return [*FIXED, *MEASURED, *holdout, *TRAILING]


def _text(key: str, value) -> str:
    if value is None or value == "":
        return ""
    if isinstance(value, float):
        return f"{value:.{DECIMALS.get(key, 2)}f}"
    return str(value)


def _starts_with(start: bytes):
    def is_earlier(path) -> bool:
        with open(path, "rb") as text:
            return text.read(len(start)) == start

    return is_earlier


def check_outputs(out) -> None:
    """UsageError when ``out/summary.csv`` or ``out/summary.html`` is not an earlier summary."""
    kind = "a batch summary of calib batch"
    check_file_output(Path(out) / CSV, kind, _starts_with(",".join(FIXED).encode() + b","))
    check_file_output(Path(out) / HTML, kind, _starts_with(HTML_START.encode()))


def write_csv(rows: list[dict], path) -> Path:
    """summary.csv: one row per dataset, the columns of ``columns_of``."""
    columns = columns_of(rows)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for r in rows:
        writer.writerow([_text(c, r.get(c)) for c in columns])
    return write_text(Path(path), buffer.getvalue())


STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em; color: #222; }
table { border-collapse: collapse; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.3em 0.6em; text-align: right; }
th { background: #f0f0f0; position: sticky; top: 0; }
td.text { text-align: left; max-width: 40em; }
tr.failed td { background: #fde8e8; }
tr.skipped td { color: #666; }
.ok { color: #1a7f37; font-weight: bold; }
.failed { color: #b42318; font-weight: bold; }
"""

HEADINGS = {
    "static_count": "static points",
    "offset_s": "offset (s)",
    "drift_ppm": "drift (ppm)",
    "table3_uncalibrated_mae_um": "Table 3 uncalibrated MAE (um)",
    "table3_uncalibrated_sigma_um": "Table 3 uncalibrated sigma (um)",
    "table3_calibrated_mae_um": "Table 3 calibrated MAE (um)",
    "table3_calibrated_sigma_um": "Table 3 calibrated sigma (um)",
    "elapsed_s": "time (s)",
}


def _heading(column: str) -> str:
    if column in HEADINGS:
        return HEADINGS[column]
    if column.startswith("holdout_"):
        method, _, stat = column[len("holdout_") :].rpartition("_um")[0].rpartition("_")
        return f"held-out {method} {'MAE' if stat == 'mae' else 'mean 3D error'} (um)"
    return column


def write_html(rows: list[dict], path, title: str = "Batch summary", notes: str = "") -> Path:
    """summary.html: the same table as summary.csv on one self-contained page."""
    columns = [c for c in columns_of(rows) if c != "source"]
    counts = {s: sum(r["status"] == s for r in rows) for s in ("ok", "skipped", "failed")}
    head = "".join(f"<th>{html.escape(_heading(c))}</th>" for c in columns)
    body = []
    for r in rows:
        cells = []
        for c in columns:
            text = html.escape(_text(c, r.get(c)))
            if c == "dataset" and r["status"] != "failed":
                link = html.escape(quote(str(r["dataset"])) + "/report.html", quote=True)
                text = f'<a href="{link}">{text}</a>'
            css = ' class="text"' if c in ("dataset", "status", "error") else ""
            if c == "status":
                text = f'<span class="{html.escape(r["status"])}">{text}</span>'
            cells.append(f"<td{css}>{text}</td>")
        body.append(f'<tr class="{html.escape(r["status"])}">{"".join(cells)}</tr>')
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>{STYLE}</style></head>
<body>
<h1>{html.escape(title)}</h1>
<p>{len(rows)} datasets: {counts["ok"]} ok, {counts["skipped"]} skipped (up to date),
{counts["failed"]} failed. Written {time.strftime("%Y-%m-%d %H:%M:%S %z")}.</p>
<p>{html.escape(notes)}</p>
<table><thead><tr>{head}</tr></thead>
<tbody>
{chr(10).join(body)}
</tbody></table>
</body></html>
"""
    return write_text(Path(path), page)
