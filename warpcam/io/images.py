"""Images through OpenImageIO (``warpcam[io]``): PNG, TIFF and OpenEXR written atomically; one channel read.

The pixel values are written as they are, in the array's own type: no scaling, no gamma, no silent
conversion. Which types each format takes:

========  ==========================================  ===================================
format    extensions                                  dtypes
========  ==========================================  ===================================
PNG       ``.png``                                    uint8, uint16
TIFF      ``.tif``, ``.tiff``                         uint8, uint16, float32
OpenEXR   ``.exr``                                    float16 (half), float32
========  ==========================================  ===================================

Arrays are (H, W) (one channel) or (H, W, C) with C in 1..4, row 0 at the top.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .atomic import atomic_path
from .oiio import import_oiio

_FORMATS = {".png": "PNG", ".tif": "TIFF", ".tiff": "TIFF", ".exr": "OpenEXR"}
_DTYPES = {
    "PNG": (np.uint8, np.uint16),
    "TIFF": (np.uint8, np.uint16, np.float32),  # OpenImageIO widens half TIFF to float
    "OpenEXR": (np.float16, np.float32),
}
_OIIO_TYPE = {np.dtype(np.uint8): "uint8", np.dtype(np.uint16): "uint16", np.dtype(np.float16): "half",
              np.dtype(np.float32): "float"}



class MissingImageError(FileNotFoundError, ValueError):
    """An image to read is not there: a missing file (``FileNotFoundError``) and a bad argument (``ValueError``)."""

def check_image_path(path) -> Path:
    """``path`` as a Path if its extension is one :func:`write_image` writes; ValueError otherwise.

    For checking an output name before the work that makes the image starts.
    """
    path = Path(path)
    if path.suffix.lower() not in _FORMATS:
        raise ValueError(f"{path}: unsupported image extension {path.suffix!r}; use one of "
                         f"{', '.join(sorted(_FORMATS))}")
    try:
        str(path.resolve()).encode("utf-8")
    except UnicodeEncodeError:  # bytes that are not UTF-8 in the name: OpenImageIO takes UTF-8 paths only
        raise ValueError(f"{str(path)!r}: the image path is not valid UTF-8 (OpenImageIO opens UTF-8 names "
                         "only); rename it") from None
    return path


def write_image(path, array, *, attributes: dict | None = None) -> Path:
    """Write ``array`` to ``path`` (PNG, TIFF or EXR by extension), atomically.

    The image goes to a temporary file in the same directory, which is then ``os.replace``-d onto ``path``:
    readers never see a partial file, and on any error nothing is left behind (an existing ``path`` is
    unchanged).

    Parameters
    ----------
    path : str or Path
        Destination; its extension picks the format (see the module table).
    array : (H, W) or (H, W, C) array
        C in 1..4; dtype one the format stores (module table). Float images keep their values
        (electrons, radiance): use TIFF or EXR; quantise first for PNG.
    attributes : dict, optional
        Extra metadata (``{"ImageDescription": "...", "Software": "warpcam"}``), str, int or float values.

    Returns
    -------
    Path

    Raises
    ------
    ValueError
        Unsupported extension, dtype or shape (before anything is written).
    FileNotFoundError
        The directory does not exist.
    OSError
        OpenImageIO failed to write; its message is included.
    """
    path = check_image_path(path)
    ext = path.suffix.lower()
    fmt = _FORMATS[ext]
    a = np.asarray(array)
    if a.dtype not in _DTYPES[fmt]:
        allowed = ", ".join(np.dtype(t).name for t in _DTYPES[fmt])
        hint = " (quantise first, or write .tif / .exr for float data)" if fmt == "PNG" and a.dtype.kind == "f" \
            else " (convert with .astype(np.float32))" if a.dtype == np.float64 else ""
        raise ValueError(f"{path}: {fmt} stores {allowed}, got {a.dtype}{hint}")
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3 or not 1 <= a.shape[2] <= 4 or a.shape[0] == 0 or a.shape[1] == 0:
        raise ValueError(f"{path}: image must have shape (H, W) or (H, W, C) with C in 1..4, got {np.shape(array)}")
    for key, value in (attributes or {}).items():
        if not isinstance(key, str) or isinstance(value, bool) or not isinstance(value, (str, int, float)):
            raise ValueError(f"attributes must map str to str, int or float, got {key!r}: {value!r}")
    if not path.parent.is_dir():
        raise FileNotFoundError(f"{path}: directory {path.parent} does not exist")
    oiio = import_oiio("writing images")
    a = np.ascontiguousarray(a)
    H, W, C = a.shape
    spec = oiio.ImageSpec(W, H, C, _OIIO_TYPE[a.dtype])
    for key, value in (attributes or {}).items():
        spec.attribute(key, value)
    with atomic_path(path, suffix=ext) as tmp:
        out = oiio.ImageOutput.create(str(tmp))
        if out is None:
            raise OSError(f"{path}: OpenImageIO has no writer for {ext}: {oiio.geterror()}")
        try:
            if not out.open(str(tmp), spec):
                raise OSError(f"{path}: OpenImageIO could not open for writing: {out.geterror()}")
            if not out.write_image(a):
                raise OSError(f"{path}: OpenImageIO write failed: {out.geterror()}")
        finally:
            out.close()
    return path


def read_image_channel(path, channel: int = 0, *, what: str = "image", min_size: tuple[int, str] | None = None,
                       bytes_per_pixel: float | None = None,
                       hint: str = "use a smaller image") -> tuple[np.ndarray, dict]:
    """One channel of an image file, as stored, with its header attributes (any format OpenImageIO reads).

    Parameters
    ----------
    path : str or os.PathLike
    channel : int
        Channel index, from 0.
    what : str
        What the image is, for the messages (``"height map"``, ``"star image"``).
    min_size : (int, str), optional
        Smallest width and height accepted, and who needs it (``(2, "a terrain needs")``).
    bytes_per_pixel : float, optional
        Memory the caller will need per pixel, checked before the pixels are read
        (:func:`warpcam.resources.check_memory`, with ``hint`` as the way out).

    Returns
    -------
    pixels : (H, W) ndarray
        uint8 or uint16 for 8- and 16-bit integer images, float32 for every other type; row 0 at the top.
    info : dict
        ``ImageDescription`` (str, "" if none) and ``max_code`` (the integer type's maximum, or None).

    Raises
    ------
    MissingImageError
        ``path`` is not a file (a ``FileNotFoundError`` and a ``ValueError``).
    ValueError
        Not an image OpenImageIO reads, truncated or corrupt pixels, ``channel`` not in the image, smaller
        than ``min_size``.
    """
    from ..resources import check_memory

    if isinstance(channel, bool) or not isinstance(channel, (int, np.integer)):
        raise TypeError(f"channel must be an integer, got {channel!r}")
    oiio = import_oiio(f"reading the {what}")
    path = Path(path)
    if not path.is_file():
        raise MissingImageError(f"cannot read {what} {path}: {path.name} does not exist or is not a file")
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise ValueError(f"cannot read {what} {path}: {oiio.geterror() or 'unreadable image'}")
    try:
        spec = inp.spec()
        if not 0 <= channel < spec.nchannels:
            raise ValueError(f"{what} {path} has {spec.nchannels} channel(s); channel {channel} does not exist")
        if min_size is not None and (spec.width < min_size[0] or spec.height < min_size[0]):
            raise ValueError(f"{what} {path} is {spec.width} x {spec.height}; {min_size[1]} at least "
                             f"{min_size[0]} x {min_size[0]}")
        if bytes_per_pixel is not None:
            check_memory(bytes_per_pixel * spec.width * spec.height, f"the {spec.width} x {spec.height} {what} {path}",
                         hint)
        stored = {oiio.UINT8: "uint8", oiio.UINT16: "uint16"}.get(spec.format.basetype, "float")
        pixels = inp.read_image(0, 0, channel, channel + 1, stored)
        error = inp.geterror()
        if pixels is None or error:
            raise ValueError(f"cannot read {what} {path}: {error or 'no pixels'}")
        description = spec.getattribute("ImageDescription") or ""
    finally:
        inp.close()
    pixels = np.asarray(pixels).reshape(spec.height, spec.width, -1)[:, :, 0]
    max_code = int(np.iinfo(pixels.dtype).max) if pixels.dtype.kind == "u" else None
    return pixels, {"ImageDescription": str(description), "max_code": max_code}
