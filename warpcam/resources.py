"""Memory estimates before large allocations: a clear message instead of a ``MemoryError`` traceback or the
kernel's out-of-memory killer.

:func:`check_memory` compares the bytes an allocation needs with what the machine can give now
(``MemAvailable`` of ``/proc/meminfo``, else physical pages × page size from ``os.sysconf``) and raises
:class:`InsufficientMemoryError` (a ``MemoryError`` that is also a ``ValueError``) naming the size, the memory
it needs and the option that avoids it.
"""

from __future__ import annotations

import math
import os

#: Fraction of the available memory one allocation may take (the rest is for the copies around it).
MEMORY_FRACTION = 0.8


class InsufficientMemoryError(MemoryError, ValueError):
    """An allocation that would not fit in memory; the message names its size and how to avoid it."""


def available_memory_bytes() -> int | None:
    """Bytes the machine can allocate now: ``MemAvailable`` (Linux), else total physical memory; None if unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def format_bytes(nbytes: float) -> str:
    """``1.5 GiB``-style text of a byte count."""
    value = float(nbytes)
    for unit in ("bytes", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(value) < 1024 or unit == "PiB":
            return f"{value:.0f} {unit}" if unit == "bytes" else f"{value:.3g} {unit}"
        value /= 1024
    raise AssertionError("unreachable")


def check_memory(nbytes, what: str, hint: str = "", *, available: int | None = None) -> int:
    """Refuse an allocation of ``nbytes`` that the machine cannot hold.

    Parameters
    ----------
    nbytes : int or float
        Bytes the allocation (and its working copies) needs; may be a float from a product of sizes, or inf.
    what : str
        What is being allocated, with its size (``"a 100000 × 100000 z-buffer"``).
    hint : str
        The option that avoids it (``"use compact=True or a smaller chunk_size"``).
    available : int, optional
        Bytes available (default: :func:`available_memory_bytes`).

    Returns
    -------
    int
        ``nbytes`` as an int, when it fits.

    Raises
    ------
    InsufficientMemoryError
        ``nbytes`` exceeds :data:`MEMORY_FRACTION` of the available memory (or is not finite).
    ValueError
        ``nbytes`` is negative or not a number.
    """
    n = float(nbytes)
    if math.isnan(n) or n < 0:
        raise ValueError(f"nbytes must be a non-negative number, got {nbytes!r}")
    have = available_memory_bytes() if available is None else int(available)
    if math.isinf(n) or (have is not None and n > MEMORY_FRACTION * have):
        need = "more than any machine has" if math.isinf(n) else format_bytes(n)
        there = "" if have is None else f", {format_bytes(have)} available"
        raise InsufficientMemoryError(f"{what} needs {need}{there}" + (f"; {hint}" if hint else ""))
    return int(n)
