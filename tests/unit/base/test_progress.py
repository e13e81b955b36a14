"""Progress lines of long loops, on a fake clock (never the wall clock)."""

import nbformat

from calib_lib import progress
from calib_lib.workbook import pipeline


class FakeClock:
    """A clock that advances ``step`` s each time the loop looks at it after the first."""

    def __init__(self, step: float):
        self.step, self.now, self.calls = step, 0.0, 0

    def __call__(self) -> float:
        self.now = self.step * self.calls
        self.calls += 1
        return self.now


def run(n: int, step: float, capsys) -> list[str]:
    with progress.on_console():
        assert list(progress.each(range(n), "folds", clock=FakeClock(step))) == list(range(n))
    return capsys.readouterr().out.splitlines()


def test_a_quick_loop_says_nothing(capsys):
    assert run(5, 1.0, capsys) == []  # 5 s in all
    assert run(1, 60.0, capsys) == []  # slow, but no line after the last item


def test_a_long_loop_says_how_far_and_how_long_at_most_every_ten_seconds(capsys):
    # 4 s per fold: 12 s after 3 folds, 24 s after 6, 36 s after 9 (of 10)
    assert run(10, 4.0, capsys) == [
        "[progress] folds: 3 of 10, about 28 s left",
        "[progress] folds: 6 of 10, about 16 s left",
        "[progress] folds: 9 of 10, about 4 s left",
    ]
    # 50 s per fold: one line per fold, the estimate in minutes from 2 min on
    assert run(4, 50.0, capsys) == [
        "[progress] folds: 1 of 4, about 2 min left",
        "[progress] folds: 2 of 4, about 100 s left",
        "[progress] folds: 3 of 4, about 50 s left",
    ]


def test_quick_loops_one_after_another_say_where_they_are_every_ten_seconds(capsys):
    clock = FakeClock(3.0)  # 3 s a call: a runs 0-9 s, b 12-21 s, c 24-33 s
    with progress.on_console():
        for what in ("a", "b", "c"):
            assert list(progress.each(range(3), what, clock=clock)) == [0, 1, 2]
    # b's first item ends 15 s after a began (a line), c's first 12 s after that line
    assert capsys.readouterr().out.splitlines() == [
        "[progress] b: 1 of 3, about 6 s left",
        "[progress] c: 1 of 3, about 6 s left",
    ]


def test_a_loop_inside_another_names_the_outer_loop_first(capsys):
    clock = FakeClock(3.0)  # 3 s a call: outer starts at 0 s, its inner loops at 3 s and 21 s
    with progress.on_console():
        for _ in progress.each(range(2), "outer", clock=clock):
            assert list(progress.each(range(4), "inner", clock=clock)) == [0, 1, 2, 3]
    assert capsys.readouterr().out.splitlines() == [
        "[progress] outer: 0 of 2; inner: 3 of 4, about 3 s left",  # at 12 s
        "[progress] outer: 1 of 2, about 24 s left; inner: 1 of 4, about 9 s left",  # at 24 s
    ]


def test_outside_a_console_or_a_notebook_nothing_is_written(capsys):
    assert list(progress.each(range(4), "folds", clock=FakeClock(50.0))) == [0, 1, 2, 3]
    assert capsys.readouterr().out == ""
    with progress.on_console():
        with progress.on_console():
            pass
        assert progress._sink() is not None  # the inner context restored the outer one
    assert progress._sink() is None


def test_calib_run_prints_a_notebooks_progress_lines_and_nothing_else(capsys):
    lines = pipeline._ProgressLines()
    chunks = ("12 samples fitted\n[progress] held-out", " folds (auto): 3 of 38, about ", "1 min")
    for chunk in chunks:
        lines.write(chunk)
    assert capsys.readouterr().out == "" and lines.shown == 0  # no line complete yet
    lines.write(" left\nfitted\n[progress] ablation of auto, folds: 9 of 38, about 20 s left\n")
    assert capsys.readouterr().out == (
        "\n  held-out folds (auto): 3 of 38, about 1 min left\n"
        "  ablation of auto, folds: 9 of 38, about 20 s left\n"
    )
    assert lines.shown == 2


def test_the_report_leaves_progress_lines_out():
    text = "fitted\n[progress] folds: 3 of 10, about 28 s left\nheld out\n"
    output = nbformat.v4.new_output("stream", name="stdout", text=text)
    assert pipeline._without_progress(output).text == "fitted\nheld out\n"
    only = nbformat.v4.new_output("stream", name="stdout", text="[progress] folds: 3 of 10\n")
    assert pipeline._without_progress(only) is None
    figure = nbformat.v4.new_output("display_data", data={"text/plain": "[progress] x"})
    assert pipeline._without_progress(figure) is figure


def test_the_kernel_residual_search_reports_its_widths_and_folds(monkeypatch, capsys):
    """A slow kernel search (a fake clock: 20 s per look) says how far it is; the same
    search on a quick clock says nothing."""
    import numpy as np

    from calib_lib.calibrate.models import kernel_residual

    rng = np.random.default_rng(0)
    q = rng.uniform(-1, 1, (60, 6))
    residual = 1e-5 * np.sin(q[:, :3]) + 1e-6 * rng.standard_normal((60, 3))
    groups = np.arange(60) // 2
    best = {"gamma": 8.0, "lam": 0.25, "p": 2.0}
    with progress.on_console():
        kernel_residual.kernel_search(q, residual, groups)
        kernel_residual.kernel_heldout(q, residual, groups, best)
        assert capsys.readouterr().out == ""
        monkeypatch.setattr(progress.time, "monotonic", FakeClock(20.0))
        kernel_residual.kernel_search(q, 2 * residual, groups)  # not the search made above
        kernel_residual.kernel_heldout(q, residual, groups, best)
    lines = capsys.readouterr().out.splitlines()
    assert lines[:3] == [
        f"[progress] kernel residual search (60 samples): widths: {k} of 4, about {s} s left"
        for k, s in ((1, 60), (2, 40), (3, 20))
    ]
    assert lines[3:] == [
        "[progress] kernel residual: held-out folds: 1 of 3, about 40 s left",
        "[progress] kernel residual: held-out folds: 2 of 3, about 20 s left",
    ]
