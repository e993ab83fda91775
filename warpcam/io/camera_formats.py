"""One entry point for every camera file warpcam reads and writes, the format guessed from the name.

- ``warpcam``: ``*.json`` (``warpcam.cameras/1``), ``*.npz`` (writing only): :mod:`warpcam.io.cameras_json`;
- ``colmap`` / ``colmap-bin``: a model directory with ``cameras.txt`` + ``images.txt`` / ``cameras.bin`` +
  ``images.bin`` (or one of its files): :mod:`warpcam.io.colmap`;
- ``nerf``: ``transforms*.json``: :mod:`warpcam.io.nerf`;
- ``opencv``: ``*.yml`` / ``*.yaml``, or a ``*.json`` with ``camera_matrix``: :mod:`warpcam.io.opencv_calib`;
- ``bop``: ``scene_camera*.json``: :mod:`warpcam.io.bop`.

Reading guesses from the path and, for ``.json``, from the content (the ``format`` tag, ``frames``,
``camera_matrix``, image-id keys). Writing guesses from the name only; a COLMAP directory needs
``fmt="colmap"`` or ``"colmap-bin"`` unless it already holds a model. Every reader returns, and every writer
takes, :class:`~warpcam.io.cameras_json.CameraRecord` s (bare cameras are accepted by the writers).
"""

from __future__ import annotations

from pathlib import Path

from . import bop, colmap, nerf, opencv_calib
from ._records import as_records, load_json
from .cameras_json import CAMERAS_FORMAT, CameraRecord, read_cameras_json, write_cameras_json, write_cameras_npz

FORMATS = ("warpcam", "colmap", "colmap-bin", "nerf", "opencv", "bop")


def _check_fmt(fmt: str) -> str:
    if fmt not in FORMATS:
        raise ValueError(f"camera format must be one of {list(FORMATS)}, got {fmt!r}")
    return fmt


def _sniff_json(path: Path) -> str:
    doc = load_json(path)
    if isinstance(doc, dict):
        if "format" in doc:
            if doc["format"] != CAMERAS_FORMAT:
                raise ValueError(f"{path}: unknown camera file format {doc['format']!r} (warpcam reads "
                                 f"{CAMERAS_FORMAT!r})")
            return "warpcam"
        if "frames" in doc:
            return "nerf"
        if "camera_matrix" in doc:
            return "opencv"
        if doc and all(k.lstrip("-").isdigit() for k in doc) and all(isinstance(v, dict) and "cam_K" in v
                                                                    for v in doc.values()):
            return "bop"
    raise ValueError(f"{path}: not a camera file warpcam knows: no 'format' tag ({CAMERAS_FORMAT}), no 'frames' "
                     "(transforms.json), no 'camera_matrix' (OpenCV), no image ids with 'cam_K' (BOP)")


def guess_format(path, writing: bool = False) -> str:
    """The format of ``path`` (see the module table); ``ValueError`` when it cannot be told.

    Parameters
    ----------
    path : str or os.PathLike
    writing : bool
        Guess for a file to be written (from the name only; nothing need exist).
    """
    path = Path(path)
    suffix, name = path.suffix.lower(), path.name.lower()
    kind = colmap.colmap_kind(path) if path.is_dir() or path.name in colmap.MODEL_FILES else None
    if kind is not None:
        return kind
    if suffix in (".yml", ".yaml"):
        return "opencv"
    if suffix == ".npz" and writing:
        return "warpcam"
    if suffix == ".json":
        if writing or not path.is_file():
            if name.startswith("transforms"):
                return "nerf"
            if name.startswith("scene_camera"):
                return "bop"
            if writing:
                return "warpcam"
        else:
            return _sniff_json(path)
    if path.is_dir() and not writing:
        raise ValueError(f"{path} is a directory without a COLMAP model (cameras.txt + images.txt or "
                         "cameras.bin + images.bin)")
    if writing and not suffix:
        raise ValueError(f"cannot tell the camera format of {path} from its name: give one of {list(FORMATS)} "
                         "(a COLMAP model directory: colmap or colmap-bin)")
    raise ValueError(f"cannot tell the camera format of {path} from its name (.json, .yml/.yaml, a COLMAP model "
                     f"directory{', .npz' if writing else ''}); give one of {list(FORMATS)}")


def read_cameras(path, fmt: str | None = None, **options) -> list[CameraRecord]:
    """Read cameras from any supported file (see the module table).

    Parameters
    ----------
    path : str or os.PathLike
    fmt : str, optional
        One of :data:`FORMATS`; guessed by :func:`guess_format` when None.
    **options
        For ``bop``: ``world_unit_mm``, ``width_px``, ``height_px`` (:func:`warpcam.io.bop.read_bop`).

    Raises
    ------
    ValueError
        Unknown format or any validation error of the reader (naming the file and line or key).
    OSError
        The file cannot be read.
    """
    if not Path(path).exists():
        raise FileNotFoundError(f"{path} does not exist")
    fmt = guess_format(path) if fmt is None else _check_fmt(fmt)
    if options and fmt != "bop":
        raise TypeError(f"options {sorted(options)} apply to the bop reader only, not {fmt}")
    if fmt == "warpcam":
        return read_cameras_json(path)
    if fmt in ("colmap", "colmap-bin"):
        return colmap.read_colmap(path, binary=fmt == "colmap-bin")
    if fmt == "nerf":
        return nerf.read_nerf(path)
    if fmt == "opencv":
        return opencv_calib.read_opencv(path)
    return bop.read_bop(path, **options)


def write_cameras(path, cameras, fmt: str | None = None, *, file_paths=None, world_unit_mm: float | None = None,
                  depth_scale=None) -> list[Path]:
    """Write cameras in any supported format, atomically (a COLMAP model all-or-nothing).

    Parameters
    ----------
    path : str or os.PathLike
        File, or the model directory for COLMAP.
    cameras : sequence of CameraRecord or Camera
    fmt : str, optional
        One of :data:`FORMATS`; guessed from the name when None (:func:`guess_format`).
    file_paths : sequence of str, optional
        ``nerf``: each frame's ``file_path``; ``colmap`` / ``colmap-bin``: each image's NAME (the rendered
        images; default: from the camera names).
    world_unit_mm, depth_scale : float, optional
        ``bop`` only (defaults 1000 mm per world unit and 1); ``depth_scale`` may also be a sequence of one
        per camera.

    Returns
    -------
    list of pathlib.Path
        The files written.

    Raises
    ------
    ValueError
        What the format cannot hold (orthographic cameras, skew, several cameras in an OpenCV file, ...).
    """
    fmt = guess_format(path, writing=True) if fmt is None else _check_fmt(fmt)
    records = as_records(cameras)
    if file_paths is not None and fmt not in ("nerf", "colmap", "colmap-bin"):
        raise TypeError(f"file_paths applies to the nerf and colmap formats only, not {fmt}")
    if (world_unit_mm is not None or depth_scale is not None) and fmt != "bop":
        raise TypeError(f"world_unit_mm / depth_scale apply to the bop format only, not {fmt}")
    if fmt == "warpcam":
        if Path(path).suffix.lower() == ".npz":
            return [write_cameras_npz(path, records)]
        return [write_cameras_json(path, records)]
    if fmt in ("colmap", "colmap-bin"):
        return colmap.write_colmap(path, records, binary=fmt == "colmap-bin", names=file_paths)
    if fmt == "nerf":
        return [nerf.write_nerf(path, records, file_paths)]
    if fmt == "opencv":
        return [opencv_calib.write_opencv(path, records)]
    return [bop.write_bop(path, records, bop.WORLD_UNIT_MM if world_unit_mm is None else world_unit_mm,
                          1.0 if depth_scale is None else depth_scale)]
