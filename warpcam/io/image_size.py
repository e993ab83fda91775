"""The pixel size of an image file from its header alone: PNG and JPEG in pure Python, other formats through
OpenImageIO when it is installed (the ``io`` extra).

For camera files that leave the image size to the images, as the original NeRF ``transforms_*.json`` do.
"""

from __future__ import annotations

import struct
from pathlib import Path

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: JPEG start-of-frame markers (baseline, progressive, lossless…); C4 (DHT), C8 (JPG) and CC (DAC) are not.
_JPEG_SOF = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}


def image_size_from_file(path) -> tuple[int, int]:
    """``(width, height)`` in pixels of the image at ``path``.

    Raises
    ------
    FileNotFoundError
        No file at ``path``.
    ValueError
        Not a PNG or JPEG, and OpenImageIO is absent or cannot read it either; or a damaged header.
    """
    path = Path(path)
    with path.open("rb") as f:
        head = f.read(32)
        if head.startswith(_PNG_SIGNATURE):
            if len(head) < 24 or head[12:16] != b"IHDR":
                raise ValueError(f"{path}: a PNG without its IHDR header")
            return struct.unpack(">II", head[16:24])
        if head.startswith(b"\xff\xd8"):
            f.seek(2)
            return _jpeg_size(path, f)
    try:
        from .oiio import import_oiio

        oiio = import_oiio("reading an image's size")
    except ImportError:
        raise ValueError(f"{path}: not a PNG or JPEG, and OpenImageIO (pip install 'warpcam[io]') is not there to "
                         "read its size") from None
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise ValueError(f"{path}: not an image OpenImageIO reads ({oiio.geterror()})")
    try:
        spec = inp.spec()
        return int(spec.full_width or spec.width), int(spec.full_height or spec.height)
    finally:
        inp.close()


def _jpeg_size(path: Path, f) -> tuple[int, int]:
    """Walk a JPEG's marker segments (``FF code [length]``) to its start-of-frame, whose bytes 1–4 after the
    length are the height and width (ITU T.81, B.2.2)."""
    while True:
        if f.read(1) != b"\xff":
            raise ValueError(f"{path}: a JPEG whose markers end before its frame header")
        code = f.read(1)
        while code == b"\xff":  # fill bytes
            code = f.read(1)
        if not code or code[0] in (0xD9, 0xDA):  # end of image, start of scan: no frame header before
            raise ValueError(f"{path}: a JPEG that ends before its frame header")
        if code[0] in (0x01, 0xD8) or 0xD0 <= code[0] <= 0xD7:  # markers without a length
            continue
        length_bytes = f.read(2)
        length = struct.unpack(">H", length_bytes)[0] if len(length_bytes) == 2 else 0
        if length < 2:
            raise ValueError(f"{path}: a JPEG segment cut short")
        if code[0] in _JPEG_SOF:
            data = f.read(5)
            if len(data) < 5:
                raise ValueError(f"{path}: a JPEG whose frame header is cut short")
            height, width = struct.unpack(">HH", data[1:5])
            if width == 0 or height == 0:
                raise ValueError(f"{path}: a JPEG frame header of {width} × {height} px")
            return width, height
        f.seek(length - 2, 1)
