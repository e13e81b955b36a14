"""The one safe reader of a user's files: regular files only, bounded in size; YAML and JSON.

Opening a FIFO or a device as a file blocks or reads without end, so every
reader opens through ``read_bytes`` (non-blocking open, then a check that it
is a regular file of at most ``max_bytes``), and code that hands a path to a
library first calls ``regular_file``. YAML is read with PyYAML's safe loader,
with duplicate keys rejected (the last one would silently win) and alias
expansion bounded (a "billion laughs" file would exhaust memory); JSON without
NaN or Infinity. Every problem is a DatasetError naming the file, in one line.
"""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import yaml

from calib_lib.errors import DatasetError

MAX_DATA_BYTES = 2 << 30  # a recording's text file: 2 GiB (hours of 500 Hz joints)
MAX_CONFIG_BYTES = 64 << 20  # a YAML or JSON file: 64 MiB
MAX_YAML_NODES = 1_000_000  # values of a YAML document with every alias expanded
MERGE_TAG = "tag:yaml.org,2002:merge"


def _check_mode(path: Path, mode: int, size: int, what: str, max_bytes: int) -> None:
    if stat.S_ISDIR(mode):
        raise DatasetError(path, f"is a folder, expected a {what}")
    if not stat.S_ISREG(mode):
        raise DatasetError(
            path, f"not a regular file (a FIFO, device or socket); expected a {what}"
        )
    if size > max_bytes:
        raise DatasetError(
            path, f"{size / 2**20:.0f} MiB is more than a {what} may hold ({max_bytes >> 20} MiB)"
        )


def regular_file(path, what: str = "file", max_bytes: int = MAX_DATA_BYTES) -> Path:
    """``path`` when it is an existing regular file of at most max_bytes; else DatasetError."""
    path = Path(path)
    try:
        info = path.stat()
    except FileNotFoundError:
        raise DatasetError(path, "file not found") from None
    except OSError as err:
        raise DatasetError(path, f"cannot read it ({err.strerror})") from None
    _check_mode(path, info.st_mode, info.st_size, what, max_bytes)
    return path


def read_bytes(path, what: str = "file", max_bytes: int = MAX_DATA_BYTES) -> bytes:
    """The content of a regular file of at most max_bytes; never blocks on a FIFO or device."""
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise DatasetError(path, "file not found") from None
    except IsADirectoryError:
        raise DatasetError(path, f"is a folder, expected a {what}") from None
    except OSError as err:
        raise DatasetError(path, f"cannot read it ({err.strerror})") from None
    try:
        info = os.fstat(fd)
        _check_mode(path, info.st_mode, info.st_size, what, max_bytes)
    except BaseException:
        os.close(fd)
        raise
    try:
        with os.fdopen(fd, "rb") as file:
            data = file.read(max_bytes + 1)
    except OSError as err:  # an I/O error of the disk or a network file system
        raise DatasetError(path, f"cannot read it ({err.strerror or err})") from None
    if len(data) > max_bytes:
        raise DatasetError(path, f"grew beyond {max_bytes >> 20} MiB while being read")
    return data


def read_text(path, what: str = "file", max_bytes: int = MAX_DATA_BYTES) -> str:
    """The UTF-8 text (a BOM dropped) of a regular file; DatasetError for other bytes."""
    data = read_bytes(path, what, max_bytes)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise DatasetError(path, f"not a text file (byte {err.start} is not UTF-8)") from None


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader that rejects duplicate keys and bounds alias expansion."""

    def compose_document(self):
        node = super().compose_document()
        if _expanded_size(node, {}, set()) > MAX_YAML_NODES:
            raise yaml.YAMLError(
                f"its aliases expand to more than {MAX_YAML_NODES} values (an alias bomb?)"
            )
        return node

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            first_line = {}
            for key_node, _ in node.value:
                if key_node.tag == MERGE_TAG:
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    first = first_line.get(key)
                except TypeError:
                    continue  # an unhashable key: the safe loader reports it
                if first is not None:
                    raise yaml.constructor.ConstructorError(
                        None,
                        None,
                        f"duplicate key {key!r} (first on line {first})",
                        key_node.start_mark,
                    )
                first_line[key] = key_node.start_mark.line + 1
        return super().construct_mapping(node, deep)


def _expanded_size(node, memo: dict, active: set) -> int:
    """Number of values below node with aliases expanded (memoised, so linear in nodes)."""
    key = id(node)
    if key in memo:
        return memo[key]
    if key in active:
        raise yaml.YAMLError("an alias refers to its own anchor (a recursive document)")
    active.add(key)
    if isinstance(node, yaml.SequenceNode):
        size = 1 + sum(_expanded_size(child, memo, active) for child in node.value)
    elif isinstance(node, yaml.MappingNode):
        size = 1 + sum(
            _expanded_size(k, memo, active) + _expanded_size(v, memo, active) for k, v in node.value
        )
    else:
        size = 1
    active.discard(key)
    memo[key] = size
    return size


def _yaml_problem(err: yaml.YAMLError) -> str:
    """One line: where (line, column) and what of a PyYAML error."""
    mark = getattr(err, "problem_mark", None)
    problem = getattr(err, "problem", None) or str(err)
    where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
    return " ".join(f"{where}{problem}".split())


def load_yaml(path, what: str = "YAML file"):
    """The one YAML document of a file, read safely (see the module doc)."""
    path = Path(path)
    text = read_text(path, what, MAX_CONFIG_BYTES)
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 - _Loader is a SafeLoader
    except yaml.YAMLError as err:
        raise DatasetError(path, f"not valid YAML ({_yaml_problem(err)})") from None
    except RecursionError:
        raise DatasetError(path, "not valid YAML (nested too deeply)") from None


def _no_constant(name: str):
    raise ValueError(f"{name} is not a number JSON allows")


def load_json(path, what: str = "JSON file"):
    """The JSON value of a file, without NaN or Infinity; DatasetError naming the file."""
    path = Path(path)
    text = read_text(path, what, MAX_CONFIG_BYTES)
    try:
        return json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as err:
        raise DatasetError(
            path, f"not valid JSON (line {err.lineno}, column {err.colno}: {err.msg})"
        ) from None
    except ValueError as err:
        raise DatasetError(path, f"not valid JSON ({err})") from None
    except RecursionError:
        raise DatasetError(path, "not valid JSON (nested too deeply)") from None
