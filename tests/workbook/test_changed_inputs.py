"""An input replaced while ``calib run`` reads it stops the run (issue 26).

The notebooks read the inputs again after the provenance hashed them: a
poses.csv replaced between the two would give a report whose results come
from other bytes than its sha256 names. The run hashes the inputs again
before it publishes; here the notebooks are replaced by a stand-in (no
kernel) that swaps the file the way an editor saves it (os.replace).
"""

import os
import shutil
from pathlib import Path

import pytest
import yaml

from calib_lib import io
from calib_lib.errors import DatasetError
from calib_lib.workbook import pipeline, provenance
from calib_lib.workbook.cli import main

BAD = Path(__file__).parents[1] / "data" / "bad"


def _dataset(folder: Path) -> Path:
    folder.mkdir()
    shutil.copy(BAD / "_base_static" / "poses.csv", folder / "poses.csv")
    spec = {
        "name": "swap",
        "kind": "static",
        "robot": "ur5",
        "tool_offset_m": [0, 0, 0.1695],
        "poses": {"file": "poses.csv", "angle_unit": "rad", "length_unit": "mm"},
        "source": "simulated",
    }
    (folder / "dataset.yaml").write_text(yaml.safe_dump(spec))
    return folder


def _swap(path: Path) -> None:
    """Replace path atomically by its first 20 poses."""
    lines = path.read_text().splitlines()[:21]
    (path.parent / "new.csv").write_text("\n".join(lines) + "\n")
    os.replace(path.parent / "new.csv", path)


def test_check_unchanged_names_the_replaced_file(tmp_path):
    data = io.load_dataset(_dataset(tmp_path / "d"))
    before = provenance.input_hashes(data)
    provenance.check_unchanged(data, before)  # nothing changed
    _swap(tmp_path / "d" / "poses.csv")
    with pytest.raises(DatasetError, match="changed while the run read it") as err:
        provenance.check_unchanged(data, before)
    assert err.value.path == tmp_path / "d" / "poses.csv"


@pytest.mark.parametrize("fails", [False, True], ids=["runs-on", "a-notebook-fails"])
def test_calib_run_stops_when_poses_csv_is_replaced_under_it(tmp_path, monkeypatch, capsys, fails):
    """Whether the later notebooks run on the new bytes or fail on them (an error
    the swap caused, e.g. fewer groups than folds), the error names the file."""
    folder = _dataset(tmp_path / "d")
    before = (folder / "poses.csv").read_bytes()

    def notebook(name, out_dir, parameters, progress=False):  # reads, and the file changes
        if name == pipeline.DERIVE:
            _swap(folder / "poses.csv")
        elif fails:
            raise ValueError("k=10 folds need at least 10 groups, got 7")
        out_dir.mkdir(parents=True, exist_ok=True)
        return out_dir / f"{name}.ipynb"

    monkeypatch.setattr(pipeline, "execute_notebook", notebook)
    monkeypatch.setattr(pipeline, "_assemble_report", lambda *args: None)
    out = tmp_path / "reports"
    assert main(["run", str(folder), "--out", str(out), "--pose-counts", ""]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {folder / 'poses.csv'}: changed while")
    assert not (out / "swap").exists()  # nothing published
    assert (folder / "poses.csv").read_bytes() != before  # the stand-in did swap it
