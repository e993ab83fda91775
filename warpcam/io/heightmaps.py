"""Height maps from images: any file OpenImageIO opens (16-bit PNG/TIFF, EXR, ...).

The procedural ones are made by :func:`warpcam.terrain.lunar_heightmap`; both are placed by
:mod:`warpcam.terrain.placement`.
"""

from __future__ import annotations

import numpy as np

from .images import read_image_channel


def heightmap_from_image(path, channel: int = 0) -> np.ndarray:
    """(H, W) float64 height map from an image file (16-bit PNG/TIFF, EXR, ...), via OpenImageIO.

    Integer images are scaled to [0, 1] by their type's range; float images are returned as stored.
    Rows start at the top of the image (OIIO's order).

    Raises
    ------
    ValueError
        If the file cannot be read (or is truncated), is smaller than 2 × 2, holds NaN or inf, or ``channel``
        is not in the image.
    InsufficientMemoryError
        The image (its header's size) would not fit in memory.
    """
    # the pixels, their float64 copy and the terrain built on them: about 200 bytes a sample
    a, _ = read_image_channel(path, channel, what="height map", min_size=(2, "a terrain needs"), bytes_per_pixel=200.0)
    if a.dtype.kind == "u":
        return a.astype(np.float64) / np.iinfo(a.dtype).max
    a = a.astype(np.float64)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"height map {path} contains NaN or inf")
    return a
