"""Strict JSON: what Python's ``json`` would take silently is refused with the key named; one JSON writer.

Python's ``json`` accepts ``NaN``, ``Infinity`` and ``-Infinity`` (and writes them for non-finite floats),
turns ``1e400`` into ``inf``, keeps the last of duplicate keys, reads integers of thousands of digits and
raises ``RecursionError`` on deep nesting.
:func:`loads_strict` refuses each with a ``ValueError`` naming the place (``cameras[0].K[1][2]``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from ..resources import check_memory

#: Deepest nesting accepted (a camera file needs 5 levels).
MAX_DEPTH = 100
#: Longest integer literal accepted (Python's own limit is 4300 digits).
MAX_INT_DIGITS = 30


class _NonFinite:
    def __init__(self, text: str):
        self.text = text


def _pairs(pairs):
    keys = [k for k, _ in pairs]
    if len(set(keys)) != len(keys):
        dupes = sorted({k for k in keys if keys.count(k) > 1})
        raise ValueError(f"duplicate key(s) {dupes} in one object")
    return dict(pairs)


def _float(text: str):
    v = float(text)
    return v if math.isfinite(v) else _NonFinite(text)


def _int(text: str):
    if len(text.lstrip("-")) > MAX_INT_DIGITS:
        raise ValueError(f"integer of {len(text)} digits is out of range")
    return int(text)


def _check(obj, where: str) -> None:
    stack = [(obj, where, 0)]
    while stack:
        value, at, depth = stack.pop()
        if depth > MAX_DEPTH:  # Python 3.13's json parses deep documents that repr() and NumPy then choke on
            raise ValueError(f"nested deeper than {MAX_DEPTH} levels")
        if isinstance(value, _NonFinite):
            raise ValueError(f"{at or 'the document'} is {value.text}, not a finite number (Python's json writes "
                             f"NaN/Infinity for non-finite floats; they are refused)")
        if isinstance(value, dict):
            stack.extend((v, f"{at}.{k}" if at else k, depth + 1) for k, v in value.items())
        elif isinstance(value, list):
            stack.extend((v, f"{at}[{i}]", depth + 1) for i, v in enumerate(value))


def loads_strict(text: str):
    """Parse JSON text strictly.

    Raises
    ------
    ValueError
        ``json.JSONDecodeError`` if not JSON; NaN/Infinity/overflowing numbers (naming the key), duplicate keys,
        deep nesting.
    """
    try:
        obj = json.loads(text, object_pairs_hook=_pairs, parse_float=_float, parse_int=_int,
                         parse_constant=_NonFinite)
    except RecursionError:
        raise ValueError(f"nested deeper than {MAX_DEPTH} levels") from None
    _check(obj, "")
    return obj


def read_json(path, what: str = "JSON file"):
    """:func:`loads_strict` of a UTF-8 file; ValueError messages start with the path."""
    path = Path(path)
    check_memory(20 * path.stat().st_size, f"parsing {what} {path} ({path.stat().st_size} bytes)")
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path} is not a JSON file (not UTF-8: {exc.reason} at byte {exc.start})") from None
    try:
        return loads_strict(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path} is not a JSON file: {exc}") from None
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def json_bytes(doc) -> bytes:
    """``doc`` as UTF-8 JSON, indented, ending in a newline; ``allow_nan=False``: a NaN is a bug, not data
    (ValueError)."""
    return (json.dumps(doc, indent=1, allow_nan=False) + "\n").encode("utf-8")


def write_json(path, doc) -> Path:
    """Write :func:`json_bytes` of ``doc`` to ``path`` atomically (:func:`warpcam.io.atomic.atomic_write`)."""
    from .atomic import atomic_write

    data = json_bytes(doc)  # before the file is touched: a bad document leaves the old file
    return atomic_write(path, lambda f: f.write(data))
