"""Text that says what a result is: which data it comes from, tables as Markdown."""

from __future__ import annotations


def source_line(dataset) -> str:
    """One line saying which data a result comes from."""
    kind = (
        "SIMULATED data (not a measurement)" if dataset.source == "simulated" else "MEASURED data"
    )
    line = f"Data: {kind}, dataset '{dataset.name}', robot {dataset.robot.name}."
    return line + (f" Source: {dataset.citation}" if dataset.citation else "")


def markdown_table(table) -> list[str]:
    """Lines of a Markdown table of a DataFrame, its index levels as first columns."""
    frame = table.reset_index()
    header = [str(c) for c in frame.columns]
    rows = [
        [f"{v:g}" if isinstance(v, float) else str(v) for v in row]
        for row in frame.itertuples(index=False)
    ]
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + [
        "| " + " | ".join(row) + " |" for row in rows
    ]
