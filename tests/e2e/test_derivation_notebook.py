"""The derivation notebook (00) under papermill: calib report --robot's run."""

import json

import nbformat

from calib_lib.workbook import pipeline


def test_derivation_notebook_runs_under_papermill(tmp_path):
    out = pipeline.run_kinematics_report("ur10e", tmp_path)
    assert out == tmp_path / "kinematics-ur10e"
    executed = nbformat.read(out / "notebooks" / "00_derive_kinematics.ipynb", as_version=4)
    text = json.dumps([c.get("outputs", []) for c in executed.cells])
    assert "robot: ur10e" in text
    assert "Phi is 2000 x 40" in text
    assert "two regressors run together" not in text  # the paper's errata: its UR5 only
    html = (out / "report.html").read_text()
    assert "Symbolic forward kinematics" in html and "def " not in html  # code hidden
    assert not list(tmp_path.glob(".kinematics-*"))  # no temporary folder left
