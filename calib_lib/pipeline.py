"""Run the workbook's notebooks with papermill and export them as HTML.

Every run writes into a temporary folder beside its destination and renames
it at the end, so an interrupted or failed run never looks finished.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import nbformat
import papermill
from nbconvert import HTMLExporter

from calib_lib import config
from calib_lib.robots import load_robot

KERNEL = "python3"


def execute_notebook(name: str, out_dir: Path, parameters: dict, progress: bool = False) -> Path:
    """Execute notebooks/<name>.ipynb with parameters into out_dir; returns its path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    output = out_dir / f"{name}.ipynb"
    papermill.execute_notebook(
        str(config.NOTEBOOKS_DIR / f"{name}.ipynb"),
        str(output),
        parameters=parameters,
        kernel_name=KERNEL,
        cwd=str(config.NOTEBOOKS_DIR),
        progress_bar=progress,
    )
    return output


def export_html(notebook: Path, html: Path) -> Path:
    """A self-contained HTML page of an executed notebook, code cells hidden."""
    exporter = HTMLExporter(
        exclude_input=True, exclude_input_prompt=True, exclude_output_prompt=True
    )
    body, _ = exporter.from_notebook_node(nbformat.read(notebook, as_version=4))
    html.write_text(body, encoding="utf-8")
    return html


def _publish(tmp: Path, final: Path) -> None:
    """Replace final by tmp in one rename (the old output goes only on success)."""
    if final.exists():
        shutil.rmtree(final)
    tmp.rename(final)


def run_kinematics_report(robot: str, out: Path) -> Path:
    """Notebook 00 for a robot into <out>/kinematics-<robot>/ (notebook + report.html)."""
    final = Path(out) / f"kinematics-{load_robot(robot).name}"
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}-", dir=final.parent))
    try:
        notebook = execute_notebook("00_derive_kinematics", tmp / "notebooks", {"robot": robot})
        export_html(notebook, tmp / "report.html")
        _publish(tmp, final)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return final
