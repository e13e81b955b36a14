"""Notebook 01 (synchronisation) under papermill on a quick simulated recording."""

import json

import nbformat

from calib_lib.simulate import simulate, write_recording
from calib_lib.workbook import pipeline


def test_sync_notebook_runs_under_papermill(tmp_path):
    folder = write_recording(simulate("quick", seed=1), tmp_path / "raw")
    params = {"dataset": str(folder), "output_dir": str(tmp_path / "run")}
    executed = pipeline.execute_notebook("01_synchronize", tmp_path / "nb", params)
    text = json.dumps([c.get("outputs", []) for c in nbformat.read(executed, 4).cells])
    assert "static samples in 10 groups" in text
    assert text.count("image/png") == 3  # correlation, speeds, static timeline
    assert (tmp_path / "run" / "static" / "sync.json").is_file()
