"""A pure-NumPy reader for scanline OpenEXR files (single- and multi-part), for Pythons without OpenImageIO.

Blender's own Python ships NumPy but not OpenImageIO, so the render check reads Cycles' multilayer EXR with
this reader there. It implements the parts of the OpenEXR 2 file layout (openexr.com, "OpenEXR File
Layout") that a Blender render uses:

- magic ``20000630``, version 2, single-part or multi-part (flag ``0x1000``) scanline images;
- channels of type UINT, HALF and FLOAT, x/y sampling 1;
- compression NONE, ZIPS (one line per chunk) and ZIP (16 lines per chunk): zlib, then the inverse of
  OpenEXR's byte predictor ``b[i] = b[i-1] + raw[i] - 128`` and of its even/odd byte interleave.

Tiled, deep, sub-sampled files and the other codecs (RLE, PIZ, PXR24, B44, DWA) are refused with a message
naming what the file uses; the render check asks Blender for ZIP.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

MAGIC = 20000630
#: Compression codes of the ``compression`` attribute.
COMPRESSION = {0: "NONE", 1: "RLE", 2: "ZIPS", 3: "ZIP", 4: "PIZ", 5: "PXR24", 6: "B44", 7: "B44A", 8: "DWAA",
               9: "DWAB", 10: "HTJ2K256", 11: "HTJ2K32"}
#: Lines of pixels per chunk for the codecs read here.
LINES_PER_CHUNK = {"NONE": 1, "ZIPS": 1, "ZIP": 16}
#: Pixel type code → little-endian NumPy dtype.
PIXEL_DTYPES: dict[int, np.dtype] = {0: np.dtype("<u4"), 1: np.dtype("<f2"), 2: np.dtype("<f4")}
_TILED, _LONG_NAMES, _DEEP, _MULTIPART = 0x200, 0x400, 0x800, 0x1000
#: Largest image read (pixels per channel), so a lying header cannot ask for terabytes.
MAX_PIXELS = 1 << 30


class _Reader:
    """Bounds-checked little-endian reads from ``data``; every failure names ``path`` and the offset."""

    def __init__(self, data: bytes, path: Path):
        self.data, self.path, self.pos = data, path, 0

    def fail(self, what: str):
        raise ValueError(f"{self.path}: not a readable OpenEXR file: {what} (at byte {self.pos})")

    def take(self, n: int) -> bytes:
        if n < 0 or self.pos + n > len(self.data):
            self.fail(f"truncated: {n} bytes wanted, {len(self.data) - self.pos} left")
        out = self.data[self.pos:self.pos + n]
        self.pos += n
        return out

    def unpack(self, fmt: str):
        return struct.unpack("<" + fmt, self.take(struct.calcsize("<" + fmt)))

    def cstring(self, limit: int = 256) -> str:
        end = self.data.find(b"\0", self.pos, self.pos + limit + 1)
        if end < 0:
            self.fail(f"unterminated name (longer than {limit} bytes)")
        text = self.data[self.pos:end]
        self.pos = end + 1
        try:
            return text.decode("utf-8")
        except UnicodeDecodeError:
            self.fail(f"name {text[:40]!r} is not UTF-8")
        raise AssertionError  # unreachable: fail() raises


def _channels(value: bytes, r: _Reader) -> list[tuple[str, int]]:
    sub = _Reader(value, r.path)
    out: list[tuple[str, int]] = []
    while True:
        name = sub.cstring()
        if not name:
            return out
        ptype, _linear, _r1, _r2, _r3, xs, ys = sub.unpack("iBBBBii")
        if ptype not in PIXEL_DTYPES:
            r.fail(f"channel {name!r} has unknown pixel type {ptype}")
        if (xs, ys) != (1, 1):
            r.fail(f"channel {name!r} is sub-sampled ({xs}, {ys}); only full-resolution channels are read")
        out.append((name, ptype))


def _header(r: _Reader, long_names: bool) -> dict:
    attrs: dict = {}
    limit = 255 if long_names else 31
    while True:
        name = r.cstring(limit)
        if not name:
            return attrs
        kind = r.cstring(limit)
        (size,) = r.unpack("i")
        value = r.take(size)
        if kind == "chlist":
            attrs[name] = _channels(value, r)
        elif kind == "compression":
            attrs[name] = COMPRESSION.get(value[0], f"code {value[0]}") if value else r.fail("empty compression")
        elif kind == "box2i":
            attrs[name] = struct.unpack("<4i", value) if size == 16 else r.fail(f"{name} is not 16 bytes")
        elif kind == "int":
            attrs[name] = struct.unpack("<i", value)[0] if size == 4 else r.fail(f"{name} is not 4 bytes")
        elif kind == "string":
            attrs[name] = value.decode("utf-8", "replace")
        else:
            attrs[name] = value


def _unzip(raw: bytes, expected: int, r: _Reader) -> bytes:
    """ZIP/ZIPS chunk → the uncompressed bytes (zlib, undo the predictor, undo the interleave)."""
    if len(raw) == expected:            # OpenEXR stores a chunk raw when compressing would not shrink it
        return raw
    try:
        packed = zlib.decompress(raw)
    except zlib.error as exc:
        r.fail(f"corrupt ZIP chunk ({exc})")
    if len(packed) != expected:
        r.fail(f"a ZIP chunk inflates to {len(packed)} bytes, expected {expected}")
    t = np.frombuffer(packed, dtype=np.uint8).astype(np.int64)
    t[1:] -= 128
    t = (np.cumsum(t) & 0xFF).astype(np.uint8)
    half = (expected + 1) // 2
    out = np.empty(expected, dtype=np.uint8)
    out[0::2], out[1::2] = t[:half], t[half:]
    return out.tobytes()


def _read_part(r: _Reader, header: dict, offsets: list[int], part: int | None) -> dict[str, np.ndarray]:
    for key in ("channels", "compression", "dataWindow"):
        if key not in header:
            r.fail(f"header lacks the required attribute {key!r}")
    if header.get("type", "scanlineimage") != "scanlineimage":
        r.fail(f"part type {header['type']!r}: only scanline images are read")
    codec = header["compression"]
    if codec not in LINES_PER_CHUNK:
        r.fail(f"compression {codec} is not read here (NONE, ZIPS or ZIP; OpenImageIO reads the others: "
               "pip install 'warpcam[io]')")
    x0, y0, x1, y1 = header["dataWindow"]
    width, height = x1 - x0 + 1, y1 - y0 + 1
    channels = sorted(header["channels"])
    if width <= 0 or height <= 0 or width * height > MAX_PIXELS:
        r.fail(f"data window {header['dataWindow']} is not a sensible image size")
    lines = LINES_PER_CHUNK[codec]
    n_chunks = -(-height // lines)
    if len(offsets) != n_chunks:
        r.fail(f"{len(offsets)} chunk offsets for {n_chunks} chunks")
    dtypes = [PIXEL_DTYPES[t] for _, t in channels]
    out = {name: np.empty((height, width), dtype=dt) for (name, _), dt in zip(channels, dtypes, strict=True)}
    line_bytes = sum(dt.itemsize for dt in dtypes) * width
    seen = np.zeros(n_chunks, dtype=bool)
    for offset in offsets:
        r.pos = offset
        if part is not None:
            (got_part,) = r.unpack("i")
            if got_part != part:
                r.fail(f"chunk of part {got_part} listed in part {part}'s offset table")
        y, size = r.unpack("ii")
        index, rem = divmod(y - y0, lines)
        if rem or not 0 <= index < n_chunks or seen[index]:
            r.fail(f"chunk at line {y} does not start a chunk of the data window {header['dataWindow']}")
        seen[index] = True
        n_lines = min(lines, height - index * lines)
        expected = n_lines * line_bytes
        raw = r.take(size)
        data = raw if codec == "NONE" else _unzip(raw, expected, r)
        if len(data) != expected:
            r.fail(f"chunk at line {y} holds {len(data)} bytes, expected {expected}")
        block = np.frombuffer(data, dtype=np.uint8).reshape(n_lines, line_bytes)
        start = 0
        for (name, _), dt in zip(channels, dtypes, strict=True):
            stop = start + dt.itemsize * width
            rows = block[:, start:stop].copy().view(dt).reshape(n_lines, width)
            out[name][index * lines:index * lines + n_lines] = rows
            start = stop
    return out


def read_exr_channels(path) -> list[tuple[dict, dict[str, np.ndarray]]]:
    """Every part of a scanline OpenEXR file: ``[(header, {channel name: (H, W) array}), ...]``.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.exr``.

    Returns
    -------
    list of (dict, dict)
        Per part, its header attributes (``dataWindow``, ``displayWindow`` as ``(x0, y0, x1, y1)``,
        ``compression``, ``channels``, ``name`` in multi-part files, ...) and its channels as arrays in
        their stored dtype (float16, float32 or uint32), row 0 at the top of the data window.

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist.
    ValueError
        Not an OpenEXR file, truncated or corrupt, or a feature this reader does not implement (named).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"render file {path} does not exist")
    r = _Reader(path.read_bytes(), path)
    magic, version = r.unpack("ii")
    if magic != MAGIC:
        r.fail(f"magic number {magic} is not OpenEXR's {MAGIC}")
    if version & 0xFF != 2:
        r.fail(f"file format version {version & 0xFF} (only 2 exists)")
    if version & (_TILED | _DEEP):
        r.fail("tiled or deep images are not read here")
    multipart, long_names = bool(version & _MULTIPART), bool(version & _LONG_NAMES)
    headers = []
    while True:
        headers.append(_header(r, long_names))
        if not multipart or r.data[r.pos:r.pos + 1] == b"\0":
            r.pos += multipart
            break
    tables = []
    for h in headers:
        if multipart:
            if not isinstance(h.get("chunkCount"), int):
                r.fail("a multi-part header lacks chunkCount")
            n = h["chunkCount"]
        else:
            if not isinstance(h.get("dataWindow"), tuple) or h.get("compression") not in LINES_PER_CHUNK:
                _read_part(r, h, [], None)          # raises the precise complaint
            n = -(-(h["dataWindow"][3] - h["dataWindow"][1] + 1) // LINES_PER_CHUNK[h["compression"]])
        if not 0 < n <= MAX_PIXELS:
            r.fail(f"chunk count {n}")
        tables.append(list(r.unpack(f"{n}Q")))
    return [(h, _read_part(r, h, offsets, i if multipart else None))
            for i, (h, offsets) in enumerate(zip(headers, tables, strict=True))]
