"""Point files (``.npy`` / ``.csv``) and bare camera matrices (12 numbers as text, a Python/JSON list, ``.npy``).

Readers only read and check: every row of a file comes back (nothing dropped, reshaped or coerced), and a
file that is not what it should be raises ``ValueError`` naming the file, the line or field, and what was
expected.

Points CSV
    What ``np.savetxt`` writes (no header, ``%.18e``, ``nan``/``inf`` as values, ``#`` comment lines), what
    pandas ``to_csv`` writes (a header row, with or without the index column), comma or whitespace
    delimited. A header is the first line when its fields are column names (not numbers), or its first
    field is empty (pandas' index column), or it reads ``0,1,2[,3]`` above a line of floats (pandas'
    default column names; a first row of integers 0, 1, 2 above integer rows is data); ``x, y, z[, w]``
    columns are then taken by name, else all columns but the index. A first line mixing numbers and
    anything else is a damaged data row, refused. Three columns are Euclidean points, four homogeneous.
    NaN and inf are kept as values: the engine flags such points ``invalid`` (``CULL_BITS``), the CLI
    reports how many.
Points NPY
    ``np.save`` of an (N, 3) or (N, 4) real array (float16/32/64 or integer; any byte order). The header is
    checked before anything is loaded: its dtype, its shape, that the file holds exactly the bytes it
    announces (truncated or trailing data is refused), and that the array fits in memory.
"""

from __future__ import annotations

import ast
import csv
import json
import math
import operator
import re
import warnings
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..resources import check_memory
from .jsonfile import loads_strict

_NUMBER = re.compile(r"[+-]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|nan|inf|infinity)\Z", re.IGNORECASE)
_FLOAT_KINDS = {"f2", "f4", "f8"}
_NAME = re.compile(r"[A-Za-z_][\w .:()\[\]-]*\Z")  # a column name (pandas' "Unnamed: 0" included)


# ---------------------------------------------------------------------------------------------------
# .npy


def _read_header(fh, where: str):
    try:
        version = np.lib.format.read_magic(fh)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(fh)
        elif version == (2, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(fh)
        else:
            raise ValueError(f"unsupported .npy format version {version}")
    except Exception as exc:  # NumPy parses the header with ast: any error at all means a damaged header
        raise ValueError(f"{where}: not a readable .npy array: {exc}") from None
    if dtype.hasobject:
        raise ValueError(f"{where}: holds Python objects (dtype {dtype}), which are never unpickled; expected numbers")
    if any(not isinstance(n, int) or n < 0 for n in shape):
        raise ValueError(f"{where}: invalid shape {shape} in the .npy header")
    return tuple(shape), dtype, bool(fortran)


def _check_size(where: str, shape, dtype, nbytes: int) -> None:
    expected = math.prod(shape) * dtype.itemsize
    if nbytes != expected:
        what = "truncated" if nbytes < expected else "has trailing bytes"
        raise ValueError(f"{where}: the header announces {shape} {dtype} ({expected} bytes of data), the file holds "
                         f"{nbytes} bytes: {what}")


def npz_headers(path) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """``{name: (shape, dtype)}`` of the arrays in an ``.npz``, each header checked against its member's size.

    Raises
    ------
    ValueError
        Not a zip archive, a member that is not an ``.npy`` array, an object dtype, or a size that differs from
        its header.
    """
    path = Path(path)
    out = {}
    try:
        with zipfile.ZipFile(path) as zf:
            for info in zf.infolist():
                where = f"{path}[{info.filename}]"
                if not info.filename.endswith(".npy"):
                    raise ValueError(f"{where}: not an .npy member")
                with zf.open(info) as fh:
                    shape, dtype, _ = _read_header(fh, where)
                    offset = fh.tell()
                _check_size(where, shape, dtype, info.file_size - offset)
                out[info.filename[:-4]] = (shape, dtype)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, NotImplementedError, OSError) as exc:
        raise ValueError(f"{path}: not a readable .npz archive: {exc}") from None
    return out


def npy_header(path) -> tuple[tuple[int, ...], np.dtype, bool, int]:
    """(shape, dtype, fortran_order, data_offset) of a ``.npy`` file, checked against the file's size.

    Raises
    ------
    ValueError
        Not an ``.npy`` file, an unreadable header, a pickled (object) dtype, or a data size that differs
        from what the header announces (truncated file, trailing bytes, a lying header).
    """
    path = Path(path)
    size = path.stat().st_size
    with path.open("rb") as fh:
        shape, dtype, fortran = _read_header(fh, str(path))
        offset = fh.tell()
    _check_size(str(path), shape, dtype, size - offset)
    return shape, dtype, fortran, offset


def points_dtype(dtype) -> np.dtype | None:
    """The dtype points of ``dtype`` are projected in: float32 and float64 in native byte order (big-endian
    arrays, e.g. from FITS files, are converted), float16 as float32, integers as float64 (all exact); None for
    any other dtype (bool, complex, float128, structured, object, ...)."""
    dt = np.dtype(dtype)
    if dt.names is not None or dt.subdtype is not None:
        return None
    if dt.kind in "iu":
        return np.dtype(np.float64)
    if dt.kind != "f" or f"f{dt.itemsize}" not in _FLOAT_KINDS:
        return None
    return np.dtype(np.float32) if dt.itemsize == 2 else dt.newbyteorder("=")


def load_npy(path, what: str, ncols: tuple[int, ...]) -> np.ndarray:
    """A real (N, k) array from an ``.npy`` file, k in ``ncols``, after :func:`npy_header` checks.

    Integer arrays are returned as float64, float16 as float32, other floats as stored (native byte order).
    """
    path = Path(path)
    shape, dtype, _, _ = npy_header(path)
    if points_dtype(dtype) is None:
        raise ValueError(f"{path}: {what} must be real numbers (float16/32/64 or integers), got dtype {dtype}")
    want = " or ".join(f"(N, {k})" for k in ncols)
    if len(shape) != 2 or shape[1] not in ncols:
        raise ValueError(f"{path}: {what} must have shape {want}, got {shape}")
    if shape[0] == 0:
        raise ValueError(f"{path}: holds no {what} (shape {shape})")
    out_item = 8 if dtype.kind in "iu" else max(dtype.itemsize, 4)
    check_memory(math.prod(shape) * (dtype.itemsize + out_item), f"{what} {path.name} of shape {shape}",
                 "split the file or use a smaller one")
    try:
        a = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise ValueError(f"{path}: cannot read: {exc}") from None
    return a.astype(points_dtype(a.dtype), copy=False)


def memmap_npy(path, what: str = "points", ncols: tuple[int, ...] = (3, 4)) -> np.ndarray:
    """Read-only memory map of an (N, k) ``.npy`` of real numbers, k in ``ncols``, after :func:`npy_header`.

    Nothing is read but the header: for files larger than memory (chunked projection, ``warpcam.dask``).
    """
    path = Path(path)
    shape, dtype, _, _ = npy_header(path)
    if dtype.names is not None or dtype.subdtype is not None or dtype.kind not in "fiu":
        raise ValueError(f"{path}: {what} must be real numbers, got dtype {dtype}")
    if len(shape) != 2 or shape[1] not in ncols:
        raise ValueError(f"{path}: {what} must have shape {' or '.join(f'(N, {k})' for k in ncols)}, got {shape}")
    try:
        return np.load(path, mmap_mode="r", allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise ValueError(f"{path}: cannot read: {exc}") from None


# ---------------------------------------------------------------------------------------------------
# .csv


def _is_number(s: str) -> bool:
    return bool(_NUMBER.match(s.strip()))


def _split(line: str, delimiter: str | None) -> list[str]:
    if delimiter is None:
        return line.split()
    return next(csv.reader([line], delimiter=delimiter))


def _data_lines(path: Path):
    """(line number, text) of the lines that are neither blank nor ``#`` comments, decoded strictly."""
    try:
        with path.open(encoding="utf-8-sig", newline="") as fh:
            for lineno, line in enumerate(fh, start=1):
                text = line.split("#", 1)[0].strip()
                if text:
                    yield lineno, text
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not a UTF-8 text file ({exc.reason} at byte {exc.start})") from None


def _pandas_numbered_header(fields: list[str], second) -> bool:
    """pandas' header of a DataFrame with default column names, ``0,1,2``: a first line of exactly 0..k-1
    followed by a line of floats as pandas writes them (with a '.', an exponent, nan or inf)."""
    if second is None or fields != [str(i) for i in range(len(fields))]:
        return False
    return bool(re.search(r"[.eE]|nan|inf", second[1], re.IGNORECASE))


def _layout(path: Path, ncols: tuple[int, ...], what: str):
    """(header line or 0, delimiter, column indices, number of fields) from the first data line."""
    lines = _data_lines(path)
    first, second = next(lines, None), next(lines, None)
    if first is None:
        raise ValueError(f"{path}: holds no {what} (empty, or only comments)")
    lineno, text = first
    delimiter = "," if "," in text else None
    try:
        fields = [f.strip() for f in _split(text, delimiter)]
    except csv.Error as exc:
        raise ValueError(f"{path}, line {lineno}: {exc}") from None
    want = " or ".join(str(k) for k in ncols)
    names_only = any(fields) and all(not f or (_NAME.match(f) and not _is_number(f)) for f in fields)
    header = (names_only or (delimiter == "," and len(fields) > 1 and fields[0] == "" and all(fields[1:]))
              or _pandas_numbered_header(fields, second))
    if not header:
        bad = [(j, f) for j, f in enumerate(fields) if not _is_number(f)]
        if bad:
            j, f = bad[0]
            raise ValueError(f"{path}, line {lineno}, field {j + 1}: {f[:40]!r} is not a number (and the line is not "
                             f"a header of column names)")
    if not header:
        if len(fields) not in ncols:
            raise ValueError(f"{path}, line {lineno}: expected {want} numbers per line ({what}), got {len(fields)}")
        return 0, delimiter, list(range(len(fields))), len(fields)
    names = [f.lower() for f in fields]
    dupes = sorted({n for n in names if n and names.count(n) > 1})
    if dupes:
        raise ValueError(f"{path}, line {lineno}: column(s) {', '.join(dupes)} appear more than once in the header")
    if {"x", "y", "z"} <= set(names):
        cols = [names.index(c) for c in ("x", "y", "z", "w") if c in names]
    else:
        cols = list(range(1 if names[0] in ("", "index", "unnamed: 0") else 0, len(fields)))
        if len(cols) not in ncols:
            raise ValueError(f"{path}, line {lineno}: header {fields} has {len(cols)} data column(s); expected "
                             f"{want} ({what}), or columns named x, y, z[, w]")
    return lineno, delimiter, cols, len(fields)


def _first_problem(path: Path, header_line: int, delimiter, cols, nfields) -> str | None:
    """The message for the first bad line (slow path, only after the fast reader failed)."""
    for lineno, text in _data_lines(path):
        if lineno <= header_line:
            continue
        try:
            fields = [f.strip() for f in _split(text, delimiter)]
        except csv.Error as exc:
            return f"{path}, line {lineno}: {exc}"
        if len(fields) != nfields:
            return (f"{path}, line {lineno}: expected {nfields} fields like line {header_line or 'one'}, got "
                    f"{len(fields)} (truncated or extra values?)")
        for j in cols:
            if not fields[j]:
                return (f"{path}, line {lineno}, field {j + 1}: empty value (a missing coordinate; pandas writes "
                        f"NaN as an empty field unless na_rep='nan')")
            if not _is_number(fields[j]):
                return f"{path}, line {lineno}, field {j + 1}: {fields[j][:40]!r} is not a number"
    return None


def read_points_csv(path, *, what: str = "points", ncols: tuple[int, ...] = (3, 4)) -> np.ndarray:
    """(N, k) float64 array of a points CSV (see the module docstring for what is accepted).

    Raises
    ------
    ValueError
        Not UTF-8 text, no data rows, a header without usable columns, a row with another number of fields
        or a field that is not a number; the message names the file and line.
    """
    path = Path(path)
    check_memory(4 * path.stat().st_size, f"reading {path.name} ({path.stat().st_size} bytes)",
                 "convert it to .npy, or split it")
    header_line, delimiter, cols, nfields = _layout(path, ncols, what)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # "input contained no data": refused below
            a = np.loadtxt(path, delimiter=delimiter, skiprows=header_line, comments="#", ndmin=2,
                           encoding="utf-8-sig", dtype=np.float64)
    except ValueError:
        a = None
    if a is not None and a.shape[0] == 0:
        raise ValueError(f"{path}: holds no {what} (a header and no data rows)")
    if a is None or a.shape[1] != nfields:
        problem = _first_problem(path, header_line, delimiter, cols, nfields)
        if problem is not None:
            raise ValueError(problem)
        rows = [[float(f) for f in (_split(t, delimiter)[j] for j in cols)]
                for n, t in _data_lines(path) if n > header_line]
        a = np.array(rows, dtype=np.float64).reshape(-1, len(cols))
    elif list(cols) != list(range(a.shape[1])):  # a subset of the columns, or the header's order (z,y,x)
        a = a[:, cols]
    if a.shape[0] == 0:
        raise ValueError(f"{path}: holds no {what} (a header and no data rows)")
    return a


def invalid_rows(points: np.ndarray) -> np.ndarray:
    """(N,) bool: the rows the engine flags ``invalid`` (``CULL_BITS``): a NaN or inf in any column, or the
    all-zero homogeneous vector of an (N, 4) array (no point, no direction). The host mirror of
    ``warpcam.engine.kernels.project_one``'s test, for reports."""
    a = np.asarray(points)
    bad = ~np.all(np.isfinite(a), axis=1)
    if a.shape[1] == 4:
        bad |= np.all(a == 0, axis=1)
    return bad


def read_points(path) -> np.ndarray:
    """(N, 3) or (N, 4) points from a ``.npy`` or ``.csv`` file (module docstring); NaN/inf kept as values.

    Raises
    ------
    ValueError
        Unknown extension, or a file that is not a points file (the message names file and line or field).
    OSError
        The file cannot be opened.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".npy":
        return load_npy(path, "points", (3, 4))
    if suffix == ".csv":
        return read_points_csv(path)
    raise ValueError(f"points must be a .npy or .csv file, got {path.name!r}")


# ---------------------------------------------------------------------------------------------------
# bare P as text

_BINOPS: dict[type, Callable[[float, float], float]] = {ast.Add: operator.add, ast.Sub: operator.sub,
                                                       ast.Mult: operator.mul, ast.Div: operator.truediv}
_UNARY: dict[type, Callable[[float], float]] = {ast.UAdd: operator.pos, ast.USub: operator.neg}


def _literal(node, source: str):
    """A nested list of numbers from a Python expression of lists, numbers and + − × ÷ (``-1/3``)."""
    if isinstance(node, ast.Expression):
        return _literal(node.body, source)
    if isinstance(node, (ast.List, ast.Tuple)):
        return [_literal(e, source) for e in node.elts]
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
        return float(node.value)
    if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
        return _UNARY[type(node.op)](_literal(node.operand, source))
    if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
        a, b = _literal(node.left, source), _literal(node.right, source)
        if not isinstance(a, float) or not isinstance(b, float):
            raise ValueError(f"{source}: arithmetic on lists is not a P")
        if isinstance(node.op, ast.Div) and b == 0.0:
            raise ValueError(f"{source}: division by zero")
        return _BINOPS[type(node.op)](a, b)
    raise ValueError(f"{source}: only numbers, lists and + - * / are allowed, got {ast.dump(node)[:60]}")


#: Longest text :func:`P_from_text` reads (12 numbers, with room for comments and layout).
P_TEXT_LIMIT = 100_000


def P_from_text(text: str, source: str = "P") -> np.ndarray:
    """The 12 numbers of a (3, 4) P from text, unchecked beyond its shape (callers run ``as_P``).

    Accepted: 12 numbers separated by spaces, commas, semicolons or newlines; JSON (a 3×4 list, or an object
    with key ``"P"``); a Python list with arithmetic, as printed in the README
    (``[[3, 2, 4, -2], [3, 4, -1, 3], [-1/3, 2/3, 2/3, 1]]``).

    Raises
    ------
    ValueError
        Anything else, naming ``source``; NaN, inf or overflowing numbers included.
    """
    if not isinstance(text, str):
        raise TypeError(f"{source}: expected text, got {type(text).__name__}")
    if len(text) > P_TEXT_LIMIT:
        raise ValueError(f"{source}: more than {P_TEXT_LIMIT} characters is not a 3x4 matrix")
    s = text.strip().removeprefix("\ufeff").strip()
    if not s:
        raise ValueError(f"{source}: empty; expected 12 numbers")
    obj = None
    if s[0] in "[{(":
        try:
            obj = loads_strict(s)  # duplicate keys, NaN / Infinity and overflow refused
        except ValueError as exc:
            if not isinstance(exc, json.JSONDecodeError):
                raise ValueError(f"{source}: {exc}") from None
            obj = None
        except RecursionError:
            obj = None
        if obj is None:
            try:
                obj = _literal(ast.parse(s, mode="eval"), source)
            except (SyntaxError, RecursionError, MemoryError) as exc:
                raise ValueError(f"{source}: neither JSON nor a Python list of numbers: {exc}") from None
        if isinstance(obj, dict):
            if set(obj) != {"P"}:
                raise ValueError(f"{source}: a JSON object must hold exactly the key 'P', got keys {sorted(obj)}")
            obj = obj["P"]
        inner, depth = obj, 0
        while isinstance(inner, (list, tuple)) and inner and depth <= 2:
            inner, depth = inner[0], depth + 1
        if isinstance(inner, (list, tuple)):        # (Python 3.13's json parses 5000 levels without a RecursionError)
            raise ValueError(f"{source}: neither JSON nor a Python list of numbers: nested deeper than a 3 × 4 matrix")
    else:
        rows = [[f for f in re.split(r"[\s,;]+", line) if f] for line in s.splitlines()]
        rows = [r for r in rows if r]
        bad = [f for r in rows for f in r if not _is_number(f)]
        if bad:
            raise ValueError(f"{source}: {bad[0][:40]!r} is not a number; expected 12 numbers")
        obj = ([float(f) for r in rows for f in r] if len({len(r) for r in rows}) > 1 or len(rows) == 1
               else [[float(f) for f in r] for r in rows])
    stack = [obj]
    while stack:  # numbers only: JSON's true/false and strings are not
        item = stack.pop()
        if isinstance(item, (list, tuple)):
            stack.extend(item)
        elif isinstance(item, bool) or not isinstance(item, (int, float)):
            raise ValueError(f"{source}: {str(item)[:40]!r} is not a number; expected 12 numbers")
    try:
        P = np.array(obj, dtype=np.float64)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ValueError(f"{source}: not a rectangular list of numbers ({exc})") from None
    if P.shape in ((12,), (1, 12)):
        P = P.reshape(3, 4)
    if P.shape != (3, 4):
        raise ValueError(f"{source}: expected 12 numbers, P must have shape (3, 4), got {P.shape}")
    if not np.all(np.isfinite(P)):
        i, j = np.argwhere(~np.isfinite(P))[0]
        raise ValueError(f"{source}: P[{i}][{j}] is {P[i, j]} (NaN, inf or overflowing); P must be finite")
    return P
