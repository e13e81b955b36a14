"""The data description says the group rule where the columns are, and explains groups and
splits in one place that the other pages link to (issue 30, point 9)."""

import re
from pathlib import Path

import numpy as np

from calib_lib import io

ROOT = Path(__file__).parents[2]
DATA_README = ROOT / "data" / "README.md"
HEADING = re.compile(r"^#+ Groups and splits$", re.M)


def _section(text: str, start: str) -> str:
    """The paragraph of ``text`` that begins with ``start``."""
    begin = text.index(start)
    return text[begin : text.index("\n\n", begin)]


def test_the_static_columns_state_the_group_rule_as_the_reader_applies_it(tmp_path):
    columns = _section(DATA_README.read_text(encoding="utf-8"), "**Static poses**")
    assert "without a `group` column each row is its own group" in " ".join(columns.split())
    rows = ["q1,q2,q3,q4,q5,q6,x,y,z"] + [f"0,0,0,0,0,{k},{100 * k},20,30" for k in range(4)]
    (tmp_path / "poses.csv").write_text("\n".join(rows) + "\n")
    np.testing.assert_array_equal(io.read_poses(tmp_path / "poses.csv").group, np.arange(4))


def test_groups_and_splits_are_explained_in_one_place_that_the_others_link_to():
    pages = [ROOT / "README.md", DATA_README, *sorted((ROOT / "docs").glob("*.md"))]
    texts = {page: page.read_text(encoding="utf-8") for page in pages}
    assert [page for page, text in texts.items() if HEADING.search(text)] == [DATA_README]
    section = DATA_README.read_text(encoding="utf-8").split("## Groups and splits")[1]
    section = " ".join(section.split("\n## ")[0].split())
    for meaning in ("`train` rows only and scored on the `test` rows", "each row is its own group"):
        assert meaning in section
    assert "data/README.md#groups-and-splits" in texts[ROOT / "README.md"]
    assert "data.md#groups-and-splits" in texts[ROOT / "docs" / "pipeline.md"]
