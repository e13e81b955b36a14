"""Spatial Analyzer ASCII point exports: X, Y, Z and a time stamp per point.

Lines starting with ``//`` are comments; a comment (or first) line naming X, Y
and Z is the header. Fields are separated by commas, semicolons or
whitespace. Without a header, leading fields that are not numbers are point
names (Collection, Group, Target), then X Y Z, then the time. The time is
seconds (a number) or date-time text, read as UTC and returned as seconds
since 1970-01-01 (only differences matter downstream). Positions are in the
declared length_unit.

The writer writes names, full-precision positions and UTC date-time text at
1 ms resolution (the format's precision for time).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from calib_lib.errors import DatasetError
from calib_lib.files import write_text
from calib_lib.io.records import TrackerStream
from calib_lib.io.table import (
    WHITESPACE,
    Table,
    detect_delimiter,
    make_table,
    normalize_name,
    read_lines,
    split_line,
)
from calib_lib.io.validate import tracker_stream, unit_factor, writer_arrays

TIME_NAMES = {"time", "timestamp", "time stamp", "date", "datetime", "date time", "date/time"}
# "2026-05-01 10:00:00" split by whitespace: glue date and time into one field.
_DATE_TIME = re.compile(r"(\d{1,4}[-/.]\d{1,2}[-/.]\d{1,4})\s+(\d{1,2}:\d{2})")


def read_sa(path: Path, length_unit: str) -> TrackerStream:
    """Tracker stream (s, m) from a Spatial Analyzer point export."""
    path = Path(path)
    unit_factor(path, length_unit, "length")
    header, rows = _header_and_rows(path)
    delimiter = detect_delimiter(rows[0][1])
    if delimiter is WHITESPACE:
        rows = [(number, _DATE_TIME.sub(r"\1T\2", line)) for number, line in rows]
    width = len(split_line(rows[0][1], delimiter))
    names = header or _names_by_content(path, split_line(rows[0][1], delimiter), rows[0][0])
    if len(names) != width:
        raise DatasetError(
            path, f"the header names {len(names)} columns, line {rows[0][0]} has {width} fields"
        )
    table = make_table(path, names, rows, delimiter)
    roles = _roles(path, names)
    xyz = np.column_stack([table.numeric(roles[axis]) for axis in "xyz"])
    return tracker_stream(
        path,
        _seconds(table, roles["time"]),
        xyz,
        length_unit,
        lambda row: f"line {table.lines[row]}",
    )


def _header_and_rows(path: Path):
    """(column names or None, [(line number, text)] of data lines)."""
    header, rows = None, []
    for number, line in enumerate(read_lines(path), start=1):
        text = line.strip()
        if not text:
            continue
        if text.startswith("//"):
            names = _header_names(text[2:])
            header = names if not rows and names else header
        elif not rows and _header_names(text):
            header = _header_names(text)
        else:
            rows.append((number, text))
    if not rows:
        raise DatasetError(path, "no data rows")
    return header, rows


def _header_names(text: str) -> list[str] | None:
    names = [normalize_name(n) for n in split_line(text.strip(), detect_delimiter(text))]
    return names if {"x", "y", "z"} <= {_role_name(n) for n in names} else None


def _role_name(name: str) -> str:
    """'X (mm)' -> 'x'; names without a unit suffix unchanged."""
    return re.sub(r"\s*[(\[].*$", "", name)


def _names_by_content(path: Path, fields: list[str], number: int) -> list[str]:
    numeric = [_is_number(f) for f in fields]
    first = numeric.index(True) if True in numeric else len(fields)
    if len(fields) < first + 3 or not all(numeric[first : first + 3]):
        raise DatasetError(
            path,
            f"line {number}: expected point names, then X Y Z numbers, then the time; got {fields}",
        )
    names = [f"name{i + 1}" for i in range(first)] + ["x", "y", "z"]
    names += ["time"] if len(fields) > first + 3 else []
    return names + [f"extra{i + 1}" for i in range(len(fields) - len(names))]


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _roles(path: Path, names: list[str]) -> dict[str, str]:
    roles = {}
    for name in names:
        role = _role_name(name)
        role = "time" if role in TIME_NAMES else role
        if role in ("x", "y", "z", "time"):
            roles.setdefault(role, name)
    if "time" not in roles:
        raise DatasetError(
            path,
            f"no time column (columns: {', '.join(names)}); a tracker "
            "stream needs a time stamp per point",
        )
    return roles


def _seconds(table: Table, column: str) -> np.ndarray:
    """Seconds from numbers, or from date-time text as seconds since 1970 (UTC)."""
    if _is_number(table.cells[column][0]):
        return table.numeric(column)
    import pandas as pd  # date-time text only

    cells = pd.Series(table.cells[column], dtype=str)
    text = cells.str.replace(r"(?<=\d)T(?=\d)", " ", regex=True)
    stamps = pd.to_datetime(text, utc=True, format="ISO8601", errors="coerce")
    if stamps.isna().any():
        stamps = pd.to_datetime(text, utc=True, format="mixed", errors="coerce")
    bad = np.flatnonzero(stamps.isna().to_numpy())
    if bad.size:
        raise DatasetError(
            table.path,
            f"{table.where(bad[0], column)}: not a time "
            f"({cells.iloc[bad[0]]!r}); expected seconds or a date-time",
        )
    return ((stamps - pd.Timestamp(0, tz="UTC")) / pd.Timedelta(seconds=1)).to_numpy(float)


def write_sa(path: Path, t, xyz, length_unit: str) -> Path:
    """Write t (N,) s since 1970 UTC and xyz (N, 3) m as a point export in length_unit."""
    t, xyz = writer_arrays(path, t, xyz, 3, "xyz")
    xyz = xyz / unit_factor(path, length_unit, "length")
    import pandas as pd  # the writer of simulated exports

    ms = np.round(t * 1e3).astype(np.int64)
    times = pd.to_datetime(ms, unit="ms").strftime("%Y-%m-%d %H:%M:%S.%f").str[:-3]
    lines = [
        f"// Spatial Analyzer point export, positions in {length_unit}, time UTC",
        "// Collection, Group, Target, X, Y, Z, Time",
    ]
    lines += [
        f"A,Tracker,P{k + 1:06d},{x!r},{y!r},{z!r},{stamp}"
        for k, ((x, y, z), stamp) in enumerate(zip(xyz.tolist(), times, strict=True))
    ]
    return write_text(path, "\n".join(lines) + "\n")
