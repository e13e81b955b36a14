"""When a run reuses a result: only when the key written beside it matches.

A result that a later step reuses (the synchronisation ``static/``, a saved
model, held-out predictions) has a key file beside it, ``<stem>.key.json``:
the JSON of every setting and input digest the result depends on.

- ``fresh(result, key)``: the result exists and its key file holds ``key``;
  a missing, garbled or different key file means: compute it again;
- ``forget(result)`` before the result is written, ``remember(result, key)``
  after: a write that fails between them leaves no key, never a stale one;
- ``digest(value)``: the SHA-256 of arrays, numbers, text and dataclasses
  (such as the static samples or the robot; paths left out, so that a run
  folder moved elsewhere keeps its keys; input files have
  ``provenance.input_hashes``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np

from calib_lib.files import write_json


def key_path(result) -> Path:
    """The key file of a result file or folder: ``<stem>.key.json`` beside it."""
    result = Path(result)
    return result.with_name(f"{result.stem}.key.json")


def _plain(key: dict):
    """The key as its JSON reads back (tuples become lists)."""
    return json.loads(json.dumps(key, sort_keys=True))


def fresh(result, key: dict) -> bool:
    """Whether ``result`` exists and was made with ``key`` (its key file holds it)."""
    path = key_path(result)
    if not Path(result).exists() or not path.is_file():
        return False
    try:
        saved = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return False
    return saved == _plain(key)


def forget(result) -> None:
    """Remove the key file of ``result`` (before the result is written again)."""
    key_path(result).unlink(missing_ok=True)


def remember(result, key: dict) -> Path:
    """Write the key file of ``result`` (after the result was written); its path."""
    return write_json(key_path(result), _plain(key))


def _feed(h, value) -> None:
    if value is None or isinstance(value, Path):
        h.update(b"N")
    elif isinstance(value, np.ndarray) and value.dtype == object:
        _feed(h, value.tolist())
    elif isinstance(value, np.ndarray):
        h.update(f"A{value.dtype.str}{value.shape}".encode())
        h.update(np.ascontiguousarray(value).tobytes())
    elif dataclasses.is_dataclass(value):
        h.update(f"D{type(value).__name__}".encode())
        for f in dataclasses.fields(value):
            if f.compare:
                h.update(f.name.encode())
                _feed(h, getattr(value, f.name))
    elif isinstance(value, dict):
        h.update(b"M")
        for k in sorted(value):
            h.update(str(k).encode())
            _feed(h, value[k])
    elif isinstance(value, list | tuple):
        h.update(f"L{len(value)}".encode())
        for item in value:
            _feed(h, item)
    elif isinstance(value, bool | int | float | str | np.generic):
        h.update(f"S{type(value).__name__}{value!r}".encode())
    else:
        raise TypeError(f"cache digest: cannot digest a {type(value).__name__}")


def digest(value) -> str:
    """SHA-256 (hex) of a value made of arrays, numbers, text, lists, dicts and dataclasses."""
    h = hashlib.sha256()
    _feed(h, value)
    return h.hexdigest()
