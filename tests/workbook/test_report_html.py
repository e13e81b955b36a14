"""report.html's and summary.html's parts without a run: the batch summary escapes user text,
the MathML of the link transforms, Markdown math, the sanitiser, the held-out spread.
(The pipeline run with hostile user strings: tests/e2e/test_report_pages.py.)"""

import numpy as np
import pytest
import sympy as sp
from bs4 import BeautifulSoup
from html_checks import JOINT_FILE, assert_no_injection, page_of

from calib_lib.evaluate import heldout_spread
from calib_lib.robot import symbolic
from calib_lib.robot.robots import load_robot
from calib_lib.workbook import html_safety, mathml
from calib_lib.workbook.batch import summary as batch_summary


def test_user_text_is_escaped_in_the_batch_summary(tmp_path):
    rows = [
        {"dataset": "ok-1", "status": "ok", "error": "", "static_count": 10},
        {
            "dataset": "<script>alert('XSS-b1')</script>",
            "status": "failed",
            "error": f'error: {JOINT_FILE}: <b onclick=alert(1)>XSS-b2</b> & "quoted"',
        },
    ]
    path = batch_summary.write_html(rows, tmp_path / "summary.html", notes="<i>XSS-b3</i>")
    soup = page_of(path)
    assert not soup.find_all("script")
    assert_no_injection(soup)
    assert rows[1]["error"] in soup.get_text()


def _entry_text(expr) -> str:
    """A SymPy matrix entry as MathML shows it: no braces, underscores or spaces."""
    text = sp.latex(expr).replace("{", "").replace("}", "").replace("_", "")
    return text.replace(" ", "").replace("-", "\u2212")


def test_link_transforms_convert_to_mathml_tables():
    derivation = symbolic.derive(load_robot("ur5"))
    equations = mathml.Equations()
    for i, transform in enumerate(derivation.transforms, start=1):
        html = equations.restore(equations.latex_output(f"$T_{i} = {sp.latex(transform)}$"))
        table = BeautifulSoup(html, "html.parser").find("mtable")
        cells = [[td.get_text() for td in tr.find_all("mtd")] for tr in table.find_all("mtr")]
        expected = [[_entry_text(transform[r, c]) for c in range(4)] for r in range(4)]
        assert cells == expected


def test_markdown_math_outside_code_spans_only():
    equations = mathml.Equations()
    source = "cost `$x$` and $\\gamma = 2^{-5}$ and $$\\Pi$$, a \\$ sign"
    protected = equations.markdown(source)
    assert "`$x$`" in protected and "\\gamma" not in protected and "\\$ sign" in protected
    html = BeautifulSoup(equations.restore(protected), "html.parser")
    assert [m["display"] for m in html.find_all("math")] == ["inline", "block"]
    assert html.find("math").find("mi").get_text() == "\u03b3"


def test_sanitise_keeps_content_and_drops_active_parts():
    soup = BeautifulSoup(
        '<meta charset="utf-8"><meta http-equiv="refresh" content="0;url=http://h/">'
        '<p onclick="x()">kept<script>x()</script></p><img src="http://h/a.png" alt="a">'
        '<img src="data:image/png;base64,AA"><a href="javascript:x()">j</a>'
        '<a href="https://h/">web</a><style>@import "http://h/c.css"; p {color: red}</style>'
        '<link rel="stylesheet" href="http://h/s.css"><a href="figures/f.png">local</a>',
        "html.parser",
    )
    html_safety.sanitise(soup)
    assert str(soup) == (
        '<meta charset="utf-8"/><p>kept</p><img alt="a"/><img src="data:image/png;base64,AA"/>'
        "<a>j</a>"
        '<a href="https://h/">web</a><style>none "http://h/c.css"; p {color: red}</style>'
        '<a href="figures/f.png">local</a>'
    )


def test_spread_of_one_fold_is_none():
    rng = np.random.default_rng(0)
    measured = rng.normal(size=(20, 3))
    predicted = measured + 1e-6
    result = heldout_spread.spread(predicted, measured, [np.arange(5, 20)])
    assert result["fold_sd_um"] is None and result["folds"] == 1 and result["n"] == 15
    assert result["mean3d_um"] == pytest.approx(np.sqrt(3))


def _headings_with_math() -> list[str]:
    """Every Markdown heading of the notebooks that holds an equation."""
    import nbformat

    from calib_lib import config

    found = []
    for path in sorted(config.NOTEBOOKS_DIR.glob("*.ipynb")):
        for cell in nbformat.read(path, as_version=4).cells:
            if cell.cell_type == "markdown":
                found += [line for line in cell.source.splitlines() if line[:1] == "#"]
    return [line for line in found if "$" in line]


def test_heading_ids_are_plain_text_of_headings_with_math(tmp_path):
    """An anchor id and its link are the heading's visible text, no MathML (issue 30: a
    heading rendered as 'Π">Fitted coefficients Π')."""
    import nbformat

    from calib_lib.workbook import pipeline

    headings = _headings_with_math()
    assert "## Fitted coefficients $\\Pi$" in headings  # notebook 02's
    headings += ["### Gains $\\gamma = 2^{-5}$ and $x < y$", "## Display $$\\alpha_i$$"]
    notebook = nbformat.v4.new_notebook()
    notebook.cells = [nbformat.v4.new_markdown_cell(h) for h in headings]
    nbformat.write(notebook, tmp_path / "h.ipynb")
    page = page_of(pipeline.export_html([tmp_path / "h.ipynb"], tmp_path / "h.html", "t"))
    shown = page.find_all(["h1", "h2", "h3", "h4"])
    assert len(shown) == len(headings)
    for heading in shown:
        assert heading.find("math") is not None
        visible = heading.get_text().removesuffix("\u00b6")
        assert heading["id"] == "-".join(visible.split())
        assert heading.find("a", class_="anchor-link")["href"] == f"#{heading['id']}"
        assert len(heading.attrs) == 1  # no attribute split off a broken tag
    assert "Fitted-coefficients-\u03a0" in [h["id"] for h in shown]
