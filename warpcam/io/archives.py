"""``.npz`` archives of named arrays with a format tag (e.g. the star-identification pattern database).

:func:`write_archive` writes atomically (compressed); :func:`read_archive` checks the file, the tag and the
keys before handing the arrays back, and names the file and what is wrong. No pickles either way.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import atomic_path


def write_archive(path, fmt: str, arrays: dict) -> Path:
    """Write ``arrays`` (name → array_like) and the tag ``format = fmt`` to a compressed ``.npz``, atomically."""
    path = Path(path)
    if "format" in arrays:
        raise ValueError("'format' is the archive's tag, not an array name")
    payload: dict[str, Any] = {"format": np.array(fmt), **{k: np.asarray(v) for k, v in arrays.items()}}
    with atomic_path(path, suffix=".npz") as tmp:
        np.savez_compressed(tmp, **payload)
    return path


def read_archive(path, fmt: str, keys, *, what: str = "archive") -> dict[str, np.ndarray]:
    """The arrays ``keys`` of an ``.npz`` written by :func:`write_archive` with tag ``fmt``.

    Raises
    ------
    ValueError
        Not an ``.npz`` archive (or unreadable), another format tag, or keys missing; the message names
        ``path`` and ``what``.
    """
    path = Path(path)
    try:
        with open(path, "rb") as f:       # our handle: closed even when NumPy's zip reader fails half-way
            magic = f.read(6)
            if magic == b"\x93NUMPY":
                raise ValueError(f"{path}: cannot read a {what}: a single array, not an .npz archive")
            if magic[:4] not in (b"PK\x03\x04", b"PK\x05\x06"):
                raise ValueError(f"{path}: cannot read a {what}: not an .npz (zip) archive")
            f.seek(0)
            z = np.load(f, allow_pickle=False)  # a zip: an NpzFile
            tag = str(z["format"]) if "format" in z.files else None
            if tag != fmt:
                raise ValueError(f"{path}: not a {what} (format {tag!r}, expected {fmt!r})")
            missing = [k for k in keys if k not in z.files]
            if missing:
                raise ValueError(f"{path}: {what} lacks {missing}")
            out = {k: z[k] for k in keys}
            for k, a in out.items():
                if a.dtype.kind in "fc" and not np.all(np.isfinite(a)):
                    raise ValueError(f"{path}: {what}: {k!r} holds NaN or inf")
            return out
    except ValueError as exc:
        if str(exc).startswith(str(path)):
            raise
        raise ValueError(f"{path}: cannot read a {what}: {exc}") from exc
    except (OSError, EOFError, KeyError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{path}: cannot read a {what}: {exc}") from exc
