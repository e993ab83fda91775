"""Height maps from images: any file OpenImageIO opens (16-bit PNG/TIFF, EXR, ...).

The procedural ones are made by :func:`warpcam.terrain.lunar_heightmap`; both are placed by
:mod:`warpcam.terrain.placement`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..resources import check_memory
from .oiio import import_oiio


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
    if isinstance(channel, bool) or not isinstance(channel, (int, np.integer)):
        raise TypeError(f"channel must be an integer, got {channel!r}")
    oiio = import_oiio("reading height maps")
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"height map {path} does not exist or is not a file")
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise ValueError(f"cannot read height map {path}: {oiio.geterror() or 'unreadable image'}")
    try:
        spec = inp.spec()
        if not 0 <= channel < spec.nchannels:
            raise ValueError(f"height map {path} has {spec.nchannels} channel(s); channel {channel} does not exist")
        if spec.width < 2 or spec.height < 2:
            raise ValueError(f"height map {path} is {spec.width} x {spec.height}; a terrain needs at least 2 x 2")
        # the pixels, their float64 copy and the terrain built on them: about 200 bytes a sample
        check_memory(200.0 * spec.width * spec.height, f"the {spec.width} x {spec.height} height map {path}",
                     "use a smaller image")
        fmt = spec.format.basetype
        native = {oiio.UINT8: np.uint8, oiio.UINT16: np.uint16, oiio.UINT32: np.uint32}.get(fmt)
        pixels = inp.read_image(0, 0, channel, channel + 1, "uint16" if native is np.uint16 else
                                ("uint8" if native is np.uint8 else "float"))
        error = inp.geterror()
        if pixels is None or error:
            raise ValueError(f"cannot read height map {path}: {error or 'no pixels'}")
    finally:
        inp.close()
    a = np.asarray(pixels)[..., 0]
    if a.dtype.kind == "u":
        return a.astype(np.float64) / np.iinfo(a.dtype).max
    a = a.astype(np.float64)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"height map {path} contains NaN or inf")
    return a
