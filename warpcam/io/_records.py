"""Helpers shared by the camera-format readers and writers (COLMAP, NeRF, OpenCV, BOP).

No conversion formula lives here: only argument checks, refusals of cameras a format cannot hold,
strict JSON/number parsing with located error messages, and the all-or-nothing write of a file set.
"""

from __future__ import annotations

import json
import math
import os
from collections import Counter
from pathlib import Path

from ..geometry.blender import skew_residual_px
from ..geometry.camera import Camera, OrthographicCamera
from .atomic import AtomicFileSet
from .cameras_json import CameraRecord
from .jsonfile import loads_strict

#: Largest pixel error accepted from dropping K's skew where a format has none (effectively: no skew).
SKEW_TOL_PX = 1e-9


def as_records(cameras) -> list[CameraRecord]:
    """A list of :class:`CameraRecord` from records or bare ``Camera`` / ``OrthographicCamera`` objects."""
    if isinstance(cameras, (CameraRecord, Camera, OrthographicCamera)):
        cameras = [cameras]
    out = []
    for i, item in enumerate(cameras):
        if isinstance(item, CameraRecord):
            out.append(item)
        elif isinstance(item, (Camera, OrthographicCamera)):
            out.append(CameraRecord(item))
        else:
            raise TypeError(f"cameras[{i}] must be a CameraRecord or a warpcam camera, got {type(item).__name__}")
    if not out:
        raise ValueError("no cameras to write")
    return out


def require_pinhole(records, fmt: str, skew: bool = False) -> None:
    """Refuse what ``fmt`` cannot hold: orthographic cameras, and (unless ``skew``) a skewed K.

    Raises
    ------
    ValueError
        Naming the camera (index and name) and what the format lacks.
    """
    for i, rec in enumerate(records):
        cam = rec.camera
        label = f"camera {i} ({cam.name!r})"
        if isinstance(cam, OrthographicCamera):
            raise ValueError(f"{fmt} holds only perspective (pinhole) cameras; {label} is orthographic")
        if not skew:
            residual = skew_residual_px(cam.K, cam.height)
            if residual > SKEW_TOL_PX:
                raise ValueError(f"{fmt} has no skew; {label} has K[0, 1] = {cam.K[0, 1]:.6g}, which moves pixels "
                                 f"by up to {residual:.3g} px if dropped")


#: File suffixes taken for an image's (a camera named ``Camera.001`` has none: ``.001`` is Blender's counter).
IMAGE_SUFFIXES = frozenset((".png", ".jpg", ".jpeg", ".exr", ".tif", ".tiff", ".bmp", ".webp", ".hdr", ".ppm",
                            ".pgm", ".pfm", ".jp2", ".tga", ".dpx", ".heic", ".avif", ".gif"))


def _split_image_suffix(name: str) -> tuple[str, str]:
    """``("images/a", ".png")`` of ``"images/a.png"``; ``(name, "")`` where the suffix is not an image's."""
    stem, ext = os.path.splitext(name)
    return (stem, ext) if ext.lower() in IMAGE_SUFFIXES else (name, "")


def image_names(records, suffix: str = "") -> list[str]:
    """One distinct image name per record: the camera name, with ``_<frame>`` where names repeat.

    Unnamed cameras are ``camera``; ``suffix`` (``".png"``) is appended to names without an image suffix
    (:data:`IMAGE_SUFFIXES`). The ``_<frame>`` (or ``_<index>`` for names that still collide) goes before
    the image suffix: ``a_0003.png``.
    """
    base = [rec.camera.name or "camera" for rec in records]
    repeated = {n for n, k in Counter(base).items() if k > 1}
    names = []
    for i, (rec, name) in enumerate(zip(records, base, strict=True)):
        stem, ext = _split_image_suffix(name)
        if name in repeated:
            stem = f"{stem}_{rec.frame:04d}" if rec.frame is not None else f"{stem}_{i:04d}"
        names.append(stem + (ext or suffix))
    seen: set[str] = set()
    for i, name in enumerate(names):
        if name in seen:
            stem, ext = _split_image_suffix(name)
            names[i] = f"{stem}_{i:04d}{ext}"
        seen.add(names[i])
    return names


def load_json(path):
    """Parse a JSON file strictly (:func:`warpcam.io.jsonfile.loads_strict`); ``ValueError`` names the file and
    the line and column or the key."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path} is not UTF-8 text: {exc}") from exc
    return parse_json(path, text)


def parse_json(path, text: str):
    """:func:`load_json` of a file's ``text`` already read."""
    try:
        return loads_strict(text)  # NaN/Infinity/1e400 (with the key), duplicate keys, deep nesting refused
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: line {exc.lineno} column {exc.colno}: not valid JSON: {exc.msg}") from exc
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from exc


def dump_json(document) -> bytes:
    """UTF-8 JSON (indented, NaN refused) ending in a newline."""
    return (json.dumps(document, indent=1, allow_nan=False) + "\n").encode("utf-8")


def number(where: str, value) -> float:
    """A finite real from a parsed document (bools and strings refused); ``where`` names the key."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{where} must be finite, got {value!r}")
    return value


def integer(where: str, value, lo: int = 1) -> int:
    """An integer ≥ ``lo`` from a parsed document (``640.0`` accepted, ``640.5`` and bools refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where} must be an integer, got {value!r}")
    if isinstance(value, float) and not value.is_integer():
        raise ValueError(f"{where} must be an integer, got {value!r}")
    value = int(value)
    if value < lo:
        raise ValueError(f"{where} must be ≥ {lo}, got {value}")
    return value


def numbers(where: str, value, count: int, row: int | None = None) -> list[float]:
    """A flat list of ``count`` finite reals: a flat list, or a list of rows of equal length (row by row;
    of ``row`` numbers each where given). Deeper nesting and ragged rows are refused."""
    if not isinstance(value, list):
        raise ValueError(f"{where} must be a list of {count} numbers, got {value!r:.80}")
    if value and all(isinstance(r, list) for r in value):
        lengths = {len(r) for r in value}
        if len(lengths) != 1 or (row is not None and lengths != {row}):
            want = f"{row} numbers each" if row is not None else "the same length"
            raise ValueError(f"{where} must be rows of {want}, got rows of {[len(r) for r in value]}")
        flat = [v for r in value for v in r]
        if any(isinstance(v, list) for v in flat):
            raise ValueError(f"{where} must be a list of numbers or of rows of numbers, not nested deeper")
    elif any(isinstance(v, list) for v in value):
        raise ValueError(f"{where} must be a list of numbers or of rows of numbers, got a mix: {value!r:.80}")
    else:
        flat = value
    if len(flat) != count:
        raise ValueError(f"{where} must hold {count} numbers, got {len(flat)}")
    return [number(f"{where}[{i}]", v) for i, v in enumerate(flat)]


def write_file_set(directory, files: dict[str, bytes], stale: tuple[str, ...] = (), inputs=()) -> list[Path]:
    """Write several files into ``directory`` all-or-nothing (:class:`~warpcam.io.atomic.AtomicFileSet`).

    Every file is written to a temporary beside its target and fsynced; only when all are complete are they
    renamed into place (a missing ``directory`` is created then). Files named in ``stale`` that exist in
    ``directory`` and are not in ``files`` are removed after the renames (a COLMAP model directory must not
    keep another model's ``rigs.bin``). On any error before the renames nothing has changed.

    Parameters
    ----------
    directory : str or os.PathLike
    files : dict of str to bytes
        File name → content.
    stale : tuple of str
        File names to remove from ``directory`` once the new files are in place.
    inputs : iterable of str or os.PathLike
        Files being read by the caller, which must not be overwritten.

    Returns
    -------
    list of pathlib.Path
        The written files, in the order of ``files``.
    """
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise NotADirectoryError(f"{directory} exists and is not a directory")
    targets = [directory / name for name in files]
    file_set = AtomicFileSet(targets, inputs, make_parents=True)
    with file_set:
        for target, data in zip(targets, files.values(), strict=True):
            file_set.path(target).write_bytes(data)
    for name in stale:
        if name not in files:
            (directory / name).unlink(missing_ok=True)
    return targets
