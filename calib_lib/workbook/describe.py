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
