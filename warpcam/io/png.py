"""A PNG writer in NumPy and zlib alone, for Pythons without OpenImageIO or matplotlib (Blender's own).

8-bit greyscale, RGB or RGBA, no interlace, filter type 0 on every row (PNG specification, ISO/IEC 15948).
Written atomically through :func:`warpcam.io.atomic.atomic_write`.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from .atomic import atomic_write

#: PNG colour type by channel count: grey, RGB, RGBA.
_COLOUR_TYPE = {1: 0, 3: 2, 4: 6}


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def png_bytes(image) -> bytes:
    """The PNG file of ``image``: (H, W), (H, W, 1), (H, W, 3) or (H, W, 4) uint8, row 0 at the top."""
    a = np.asarray(image)
    if a.dtype != np.uint8:
        raise ValueError(f"image must be uint8, got {a.dtype}")
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3 or a.shape[2] not in _COLOUR_TYPE or a.shape[0] == 0 or a.shape[1] == 0:
        raise ValueError(f"image must have shape (H, W) or (H, W, 1|3|4) with H, W > 0, got {np.shape(image)}")
    H, W, n = a.shape
    rows = np.concatenate([np.zeros((H, 1), np.uint8), np.ascontiguousarray(a).reshape(H, W * n)], axis=1)
    header = struct.pack(">IIBBBBB", W, H, 8, _COLOUR_TYPE[n], 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", header) + _chunk(b"IDAT", zlib.compress(rows.tobytes(), 6))
            + _chunk(b"IEND", b""))


def write_png(path, image) -> Path:
    """Write ``image`` (see :func:`png_bytes`) to ``path`` atomically; returns the path."""
    data = png_bytes(image)
    return atomic_write(path, lambda f: f.write(data))
