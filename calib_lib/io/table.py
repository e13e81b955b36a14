"""Text tables with file line numbers, so every error can name its line and column.

Line numbers count every line of the file from 1, header and comments included.
Cells are kept as stripped text until a caller asks for a numeric column.
A unit in brackets or parentheses after a header name (``X (mm)``, ``q1 [deg]``)
is split off: columns are matched by name, and readers check the unit against
the file's declared one with ``check_units``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from calib_lib.errors import DatasetError
from calib_lib.io.numbers import to_floats
from calib_lib.reading import read_text

WHITESPACE = None  # delimiter value meaning "runs of spaces or tabs"
UNIT_SUFFIX = re.compile(r"(?P<name>.*?)\s*(?:\[(?P<bracket>[^\[\]]+)\]|\((?P<paren>[^()]+)\))")
UNIT_SPELLINGS = {
    "s": ("s", "sec", "second", "seconds"),
    "rad": ("rad", "radian", "radians"),
    "deg": ("deg", "degree", "degrees", "°"),
    "m": ("m", "meter", "meters", "metre", "metres"),
    "mm": ("mm", "millimeter", "millimeters", "millimetre", "millimetres"),
}
UNIT_OF_SPELLING = {spelling: unit for unit, names in UNIT_SPELLINGS.items() for spelling in names}


def read_lines(path: Path) -> list[str]:
    """The file's lines; DatasetError when it is missing, not a regular file, binary or empty."""
    text = read_text(path, "text file")
    if not text.strip():
        raise DatasetError(path, "empty file")
    return text.splitlines()


def detect_delimiter(line: str) -> str | None:
    """',' or ';' when the line holds one, else WHITESPACE."""
    for candidate in (",", ";"):
        if candidate in line:
            return candidate
    return WHITESPACE


def split_line(line: str, delimiter: str | None) -> list[str]:
    """Stripped fields of one line."""
    if delimiter is WHITESPACE:
        return line.split()
    return [field.strip() for field in line.split(delimiter)]


@dataclass(frozen=True)
class Table:
    """Text cells (column name -> its stripped cells), the file line of each row, header
    units by column."""

    path: Path
    cells: dict[str, list[str]]
    lines: np.ndarray
    units: dict[str, str] = field(default_factory=dict)

    @property
    def columns(self) -> list[str]:
        return list(self.cells)

    def where(self, row: int, column: str) -> str:
        return f"line {self.lines[row]}, column {column!r}"

    def numeric(self, column: str) -> np.ndarray:
        """Column as finite floats; DatasetError naming the first bad cell."""
        cells = self.cells[column]
        values = to_floats(cells)
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            more = f" (and {bad.size - 1} more in this column)" if bad.size > 1 else ""
            raise DatasetError(
                self.path,
                f"{self.where(bad[0], column)}: {describe_bad_cell(cells[bad[0]])}{more}",
            )
        return values


def describe_bad_cell(text: str) -> str:
    word = text.lower().lstrip("+-")
    if not text:
        return "empty cell (truncated row?)"
    if word == "nan":
        return "NaN"
    if word in ("inf", "infinity"):
        return "infinite value"
    return f"not a number ({text!r})"


def make_table(
    path: Path,
    header: list[str],
    rows: list[tuple[int, str]],
    delimiter: str | None,
    units: dict[str, str] | None = None,
) -> Table:
    """Table from (line number, text) rows; every row must have len(header) fields."""
    width = len(header)
    fields = []
    for number, line in rows:
        fields.append(split_line(line, delimiter))
        if len(fields[-1]) != width:
            raise DatasetError(
                path,
                f"line {number}: {len(fields[-1])} fields, the header has {width} "
                "(truncated or malformed row)",
            )
    cells = {name: [row[i] for row in fields] for i, name in enumerate(header)}
    lines = np.array([number for number, _ in rows], dtype=int)
    return Table(path, cells, lines, dict(units or {}))


def read_table(path: Path, delimiter: str | None | bool = True) -> Table:
    """A delimited file whose first non-blank line is the header (names lowercased).

    ``delimiter=True`` detects it from the header line. Units after names are
    split off into ``Table.units`` (``Time (s)`` -> column ``time``, unit ``s``).
    """
    path = Path(path)
    rows = [(i, line) for i, line in enumerate(read_lines(path), start=1) if line.strip()]
    (header_line, header_text), rows = rows[0], rows[1:]
    if delimiter is True:
        delimiter = detect_delimiter(header_text)
    named = [split_unit(normalize_name(name)) for name in split_line(header_text, delimiter)]
    header = [name for name, _ in named]
    duplicates = sorted({name for name in header if header.count(name) > 1})
    if duplicates:
        raise DatasetError(path, f"line {header_line}: column {duplicates[0]!r} appears twice")
    if not rows:
        raise DatasetError(path, "no data rows (header only)")
    units = {name: unit for name, unit in named if unit is not None}
    return make_table(path, header, rows, delimiter, units)


def normalize_name(name: str) -> str:
    return re.sub(r"\s+", " ", name.strip().strip('"').lower())


def split_unit(name: str) -> tuple[str, str | None]:
    """('x', 'mm') for 'x (mm)' or 'x [mm]'; (name, None) without a unit suffix."""
    match = UNIT_SUFFIX.fullmatch(name)
    if match is None or not match["name"]:
        return name, None
    return match["name"], (match["bracket"] or match["paren"]).strip()


def check_units(table: Table, columns, unit: str, declared: str) -> None:
    """DatasetError when the header gives one of ``columns`` a unit other than ``unit``.

    ``declared`` names what sets ``unit``: "angle_unit", "length_unit" or "time".
    """
    for column in columns:
        written = table.units.get(column)
        if written is None or UNIT_OF_SPELLING.get(written) == unit:
            continue
        rule = "times are read in s" if declared == "time" else f"the declared {declared} is {unit}"
        raise DatasetError(
            table.path, f"column {column!r}: the header gives unit {written!r}, but {rule}"
        )


def require_columns(table: Table, names) -> None:
    """DatasetError naming the first missing column."""
    for name in names:
        if name not in table.cells:
            raise DatasetError(
                table.path, f"missing column {name!r} (header: {', '.join(table.columns)})"
            )


def numbered_columns(table: Table, prefix: str, first: int, count: int) -> list[str]:
    """Names prefix+first .. prefix+(first+count-1); DatasetError for another joint count."""
    pattern = re.compile(re.escape(prefix) + r"(\d+)$")
    found = [c for c in table.columns if pattern.match(c)]
    wanted = [f"{prefix}{i}" for i in range(first, first + count)]
    if len(found) != count:
        raise DatasetError(
            table.path,
            f"{len(found)} joint columns ({', '.join(found) or 'none'})"
            f", expected {count} ({wanted[0]}..{wanted[-1]})",
        )
    require_columns(table, wanted)
    return wanted
