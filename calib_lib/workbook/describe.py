"""Text that says what a result is: which data it comes from, tables as Markdown.

Strings from the user's files (dataset and robot names, citations, table
cells) go into Markdown through ``markdown_text``, so that they show as typed
and never become markup, links, images or HTML in a report.
"""

from __future__ import annotations

import re

MARKDOWN_SPECIAL = re.compile(r"([\\`*_{}\[\]()<>#+!|~$&\"'=:-])")


def markdown_text(value) -> str:
    """A string as literal Markdown text on one line: every character that Markdown or
    HTML reads as markup is backslash-escaped; line breaks and tabs become spaces."""
    return MARKDOWN_SPECIAL.sub(r"\\\1", " ".join(str(value).split()))


def source_line(dataset) -> str:
    """One line of Markdown saying which data a result comes from."""
    kind = (
        "SIMULATED data (not a measurement)" if dataset.source == "simulated" else "MEASURED data"
    )
    name, robot = markdown_text(dataset.name), markdown_text(dataset.robot.name)
    line = f"Data: {kind}, dataset '{name}', robot {robot}."
    return line + (f" Source: {markdown_text(dataset.citation)}" if dataset.citation else "")


def markdown_table(table) -> list[str]:
    """Lines of a Markdown table of a DataFrame, its index levels as first columns."""
    frame = table.reset_index()
    header = [markdown_text(c) for c in frame.columns]
    rows = [
        [f"{v:g}" if isinstance(v, float) else markdown_text(v) for v in row]
        for row in frame.itertuples(index=False)
    ]
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + [
        "| " + " | ".join(row) + " |" for row in rows
    ]


def protocol(name: str, folds: int | None = None) -> str:
    """What a held-out protocol holds out, one sentence (``evaluate.validation.describe``)."""
    from calib_lib.evaluate import validation

    return validation.describe(name, folds)


NO_SPREAD = "–"  # a spread across folds of one fold (a given split): there is none


def selection_table(steps: list[dict]):
    """The auto method's decisions as shown (``calibrate.selection.Selection.steps``): inner-CV
    errors in um to 0.1, the gain in percent to 0.01 (``gain_pct``; a gain of 1-5 % is the
    decision), z to 0.01."""
    import pandas as pd

    table = pd.DataFrame(steps)
    if table.empty:
        return table
    table.insert(table.columns.get_loc("gain"), "gain_pct", 100 * table.pop("gain"))
    return table.round({"error_um": 1, "before_um": 1, "gain_pct": 2, "z": 2, "z_needed": 2})


def ablation_table(ablation):
    """The ablation (``evaluate.ablation``) as shown: um to 0.1; the fold spread
    ``fold_sd_um`` is ``NO_SPREAD`` with one fold (a given split)."""
    import pandas as pd

    at = ablation.columns.get_loc("fold_sd_um")
    table = ablation.drop(columns="fold_sd_um").round(1)
    spread = [NO_SPREAD if pd.isna(v) else round(float(v), 1) for v in ablation["fold_sd_um"]]
    table.insert(at, "fold_sd_um", spread)
    return table
