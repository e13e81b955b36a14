"""The notebooks as committed (parameters cell, no outputs), and the calib command's basics."""

import subprocess
import sys

import nbformat
import pytest

from calib_lib import __version__, config
from calib_lib.workbook.cli import main


def test_every_notebook_has_a_parameters_cell_and_no_outputs():
    notebooks = sorted(config.NOTEBOOKS_DIR.glob("*.ipynb"))
    assert notebooks
    for path in notebooks:
        nb = nbformat.read(path, as_version=4)
        tags = [c.metadata.get("tags", []) for c in nb.cells]
        assert any("parameters" in t for t in tags), path.name
        assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), path.name


def test_version_and_help(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"calib {__version__}"
    result = subprocess.run(
        [sys.executable, "-m", "calib_lib.workbook.cli", "--help"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "report" in result.stdout


def test_user_error_is_one_line_with_exit_status_2(capsys):
    assert main(["report", "--robot", "no-such-robot", "--out", "unused"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: no-such-robot: unknown robot") and err.count("\n") == 1
