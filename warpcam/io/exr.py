"""Read Cycles' multilayer OpenEXR render passes with OpenImageIO (``warpcam[io]``) or, without it, NumPy.

Blender names multilayer channels ``<view layer>.<pass>.<channel>``: ``ViewLayer.Position.X/Y/Z`` (world
position of the surface seen through the pixel), ``ViewLayer.Depth.Z`` (planar depth along the camera's
axis, 1e10 on background), ``ViewLayer.Combined.R/G/B/A``. Blender 5.0 writes one EXR part (OIIO subimage)
per pass, Blender 3.4–4.5 one part with every channel: the reader gathers channels over all subimages.
OIIO rows start at the top of the image (row 0 = v ∈ [0, 1)), as warpcam's pixels do.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..resources import check_memory
from .atomic import atomic_path
from .oiio import have_oiio, import_oiio

#: Depth Cycles writes where a pixel sees no geometry (1e10); anything at or beyond this is background.
BACKGROUND_DEPTH = 1e9

#: Channels of each pass, by the suffix after the view layer name.
PASS_CHANNELS = {
    "position": ("Position.X", "Position.Y", "Position.Z"),
    "depth": ("Depth.Z",),
    "combined": ("Combined.R", "Combined.G", "Combined.B", "Combined.A"),
}


@dataclass(frozen=True, eq=False)
class RenderPasses:
    """Render passes of one view layer, row 0 at the top.

    Attributes
    ----------
    position : (H, W, 3) float32 ndarray or None
        World coordinates of the surface point each pixel's (single) sample hit; 0 on background.
    depth : (H, W) float32 ndarray or None
        Planar depth (camera z) in world units; ≥ :data:`BACKGROUND_DEPTH` on background.
    combined : (H, W, 4) float32 ndarray or None
        Linear RGBA.
    layer : str
        The view layer the channels came from.
    path : pathlib.Path or None
        The file read.
    """

    position: np.ndarray | None
    depth: np.ndarray | None
    combined: np.ndarray | None
    layer: str
    path: Path | None = None

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)`` in pixels."""
        for a in (self.depth, self.position, self.combined):
            if a is not None:
                return a.shape[0], a.shape[1]
        raise ValueError("RenderPasses holds no pass")

    @property
    def geometry_mask(self) -> np.ndarray:
        """(H, W) bool: pixels whose sample hit geometry (``depth < BACKGROUND_DEPTH``, finite)."""
        if self.depth is None:
            raise ValueError("the geometry mask needs the Depth pass, which was not read")
        return np.isfinite(self.depth) & (self.depth < BACKGROUND_DEPTH)


def _read_channels_numpy(path: Path) -> dict[str, np.ndarray]:
    """:func:`_read_channels` through the pure-NumPy :mod:`warpcam.io.openexr` (Blender's Python, no OIIO)."""
    from .openexr import read_exr_channels

    channels: dict[str, np.ndarray] = {}
    size = None
    for sub, (header, part) in enumerate(read_exr_channels(path)):
        data, display = header["dataWindow"], header.get("displayWindow", header["dataWindow"])
        if data != display:
            raise ValueError(f"{path} part {sub}: data window {data} differs from the display window {display} "
                             "(border/crop render): pixel indices would not be image coordinates")
        shape = (data[3] - data[1] + 1, data[2] - data[0] + 1)
        if size is None:
            size = shape
        elif size != shape:
            raise ValueError(f"{path}: part {sub} is {shape[1]}×{shape[0]}, part 0 is {size[1]}×{size[0]}")
        for name, values in part.items():
            channels.setdefault(name, values.astype(np.float32))
    return channels


#: EXR readers of :func:`read_render_passes`: "auto" is OpenImageIO when installed, else NumPy.
READERS = ("auto", "oiio", "numpy")


def _read_channels(path: Path, reader: str = "auto") -> dict[str, np.ndarray]:
    """Every channel of every subimage as (H, W) float32, by full channel name; checks one common size.

    Through OpenImageIO (``reader="oiio"``, or "auto" when it is installed), else through
    :mod:`warpcam.io.openexr` (NumPy only).
    """
    if reader not in READERS:
        raise ValueError(f"reader must be one of {READERS}, got {reader!r}")
    if reader == "numpy" or (reader == "auto" and not have_oiio()):
        return _read_channels_numpy(path)
    oiio = import_oiio("reading and writing EXR render passes")
    if not path.is_file():
        raise FileNotFoundError(f"render file {path} does not exist")
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise ValueError(f"{path} is not a readable image: {oiio.geterror() or 'unknown format'}")
    channels: dict[str, np.ndarray] = {}
    size = None
    try:
        sub = 0
        while inp.seek_subimage(sub, 0):
            spec = inp.spec()
            if (spec.x, spec.y, spec.width, spec.height) != (spec.full_x, spec.full_y, spec.full_width,
                                                             spec.full_height):
                raise ValueError(
                    f"{path} subimage {sub}: data window {spec.width}×{spec.height}+{spec.x}+{spec.y} differs from the "
                    f"display window {spec.full_width}×{spec.full_height}+{spec.full_x}+{spec.full_y} "
                    "(border/crop render): pixel indices would not be image coordinates"
                )
            if size is None:
                size = (spec.height, spec.width)
            elif size != (spec.height, spec.width):
                raise ValueError(f"{path}: subimage {sub} is {spec.width}×{spec.height}, subimage 0 is "
                                 f"{size[1]}×{size[0]}")
            check_memory(12.0 * spec.width * spec.height * spec.nchannels,  # the pixels and two float32 copies
                         f"{path} subimage {sub} ({spec.width}×{spec.height}, {spec.nchannels} channels)",
                         "render at a lower resolution")
            pixels = inp.read_image(sub, 0, 0, spec.nchannels, "float")
            if pixels is None:
                raise ValueError(f"{path} subimage {sub} could not be read: {inp.geterror()}")
            pixels = np.asarray(pixels, dtype=np.float32).reshape(spec.height, spec.width, spec.nchannels)
            for c, name in enumerate(spec.channelnames):
                channels.setdefault(name, pixels[:, :, c].copy())
            sub += 1
        if sub == 0:
            raise ValueError(f"{path} holds no image: {inp.geterror()}")
    finally:
        inp.close()
    return channels


def _layers(channels, suffix: str) -> list[str]:
    return sorted(name[: -len(suffix) - 1] for name in channels if name.endswith("." + suffix))


def read_render_passes(path, passes=("position", "depth"), *, layer: str | None = None,
                       reader: str = "auto") -> RenderPasses:
    """Read passes of one view layer from a Blender multilayer EXR.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.exr`` Blender wrote (``OPEN_EXR_MULTILAYER``).
    passes : iterable of {'position', 'depth', 'combined'}
        Passes that must be present; the others are read when present.
    layer : str, optional
        View layer name (default: the only layer holding the first requested pass).
    reader : {'auto', 'oiio', 'numpy'}
        OpenImageIO, or the NumPy-only :mod:`warpcam.io.openexr` (scanline NONE/ZIPS/ZIP files, what the
        render check asks Blender for); "auto" takes OpenImageIO when it is installed.

    Returns
    -------
    RenderPasses

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist.
    ValueError
        Not an image, a required channel missing (the message lists the channels found), several view layers
        and no ``layer``, subimages of different sizes, or a cropped data window.
    """
    path = Path(path)
    passes = tuple(passes)
    unknown = [p for p in passes if p not in PASS_CHANNELS]
    if unknown or not passes:
        raise ValueError(f"passes must be a non-empty subset of {sorted(PASS_CHANNELS)}, got {list(passes)}")
    channels = _read_channels(path, reader)
    if layer is None:
        layers = _layers(channels, PASS_CHANNELS[passes[0]][0])
        if len(layers) != 1:
            found = "no layer" if not layers else f"layers {layers}"
            raise ValueError(f"{path}: {found} with a {PASS_CHANNELS[passes[0]][0]} channel; pass layer= "
                             f"(channels found: {sorted(channels)})")
        layer = layers[0]
    out: dict[str, np.ndarray | None] = {}
    for name, suffixes in PASS_CHANNELS.items():
        full = [f"{layer}.{s}" for s in suffixes]
        missing = [c for c in full if c not in channels]
        if missing and name in passes:
            raise ValueError(f"{path} is missing channels {missing} of the {name} pass "
                             f"(channels found: {sorted(channels)})")
        if missing:
            out[name] = None
            continue
        stack = np.stack([channels[c] for c in full], axis=-1)
        out[name] = stack[:, :, 0] if name == "depth" else stack
    return RenderPasses(out["position"], out["depth"], out["combined"], layer, path)


def write_render_passes(path, *, position=None, depth=None, combined=None, layer: str = "ViewLayer") -> Path:
    """Write passes in Blender's multilayer channel layout (one EXR part), for tests and synthetic scenes.

    Parameters
    ----------
    path : str or os.PathLike
        Destination ``.exr`` (float32, written to a temporary file then ``os.replace``-d).
    position : (H, W, 3) array_like, optional
    depth : (H, W) array_like, optional
    combined : (H, W, 4) array_like, optional
    layer : str

    Returns
    -------
    pathlib.Path
    """
    oiio = import_oiio("reading and writing EXR render passes")
    arrays, names = [], []
    for key, value in (("position", position), ("depth", depth), ("combined", combined)):
        if value is None:
            continue
        a = np.asarray(value, dtype=np.float32)
        a = a[:, :, None] if a.ndim == 2 else a
        want = len(PASS_CHANNELS[key])
        if a.ndim != 3 or a.shape[2] != want:
            raise ValueError(f"{key} must have shape (H, W{', ' + str(want) if want > 1 else ''}), "
                             f"got {np.shape(value)}")
        arrays.append(a)
        names += [f"{layer}.{s}" for s in PASS_CHANNELS[key]]
    if not arrays:
        raise ValueError("write_render_passes needs at least one pass")
    if len({a.shape[:2] for a in arrays}) != 1:
        raise ValueError(f"passes differ in size: {[a.shape[:2] for a in arrays]}")
    pixels = np.ascontiguousarray(np.concatenate(arrays, axis=-1))
    spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], pixels.shape[2], "float")
    spec.channelnames = tuple(names)
    spec.attribute("compression", "zip")

    def write(tmp):
        out = oiio.ImageOutput.create(tmp)
        if out is None or not out.open(tmp, spec) or not out.write_image(pixels) or not out.close():
            raise OSError(f"could not write {path}: {oiio.geterror() or (out.geterror() if out else '')}")

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        write(str(tmp))
    return path
