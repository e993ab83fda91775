"""Height maps from images: any file OpenImageIO opens (16-bit PNG/TIFF, EXR, ...).

The procedural ones are made by :func:`warpcam.terrain.lunar_heightmap`; both are placed by
:mod:`warpcam.terrain.placement`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .oiio import import_oiio


def heightmap_from_image(path, channel: int = 0) -> np.ndarray:
    """(H, W) float64 height map from an image file (16-bit PNG/TIFF, EXR, ...), via OpenImageIO.

    Integer images are scaled to [0, 1] by their type's range; float images are returned as stored.
    Rows start at the top of the image (OIIO's order).

    Raises
    ------
    ValueError
        If the file cannot be read, or ``channel`` is not in the image.
    """
    oiio = import_oiio("reading height maps")
    path = Path(path)
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise ValueError(f"cannot read height map {path}: {oiio.geterror() or 'unreadable image'}")
    try:
        spec = inp.spec()
        if not 0 <= channel < spec.nchannels:
            raise ValueError(f"height map {path} has {spec.nchannels} channel(s); channel {channel} does not exist")
        fmt = spec.format.basetype
        native = {oiio.UINT8: np.uint8, oiio.UINT16: np.uint16, oiio.UINT32: np.uint32}.get(fmt)
        pixels = inp.read_image(0, 0, channel, channel + 1, "uint16" if native is np.uint16 else
                                ("uint8" if native is np.uint8 else "float"))
        if pixels is None:
            raise ValueError(f"cannot read height map {path}: {inp.geterror()}")
    finally:
        inp.close()
    a = np.asarray(pixels)[..., 0]
    if a.dtype.kind == "u":
        return a.astype(np.float64) / np.iinfo(a.dtype).max
    a = a.astype(np.float64)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"height map {path} contains NaN or inf")
    return a
