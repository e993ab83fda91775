"""COLMAP sparse models: ``cameras``, ``images``, ``points3D`` in text (``.txt``) or binary (``.bin``).

Conversion (``docs/formats.md``, *COLMAP*):

- pixels: COLMAP puts the origin at the top-left image corner and the center of the top-left pixel at
  (0.5, 0.5) (``src/colmap/sensor/models.h``), warpcam's convention, so ``cx, cy`` are copied unchanged;
- intrinsics: ``SIMPLE_PINHOLE f cx cy`` when ``fx == fy`` exactly, else ``PINHOLE fx fy cx cy``; one COLMAP
  camera per distinct (model, width, height, params); no skew (refused);
- pose: ``QW QX QY QZ TX TY TZ`` is world → camera, ``x_cam = R(q) X + t`` (Hamilton quaternion, scalar
  first), so ``t = −R C`` and ``C = −Rᵀ t``; camera axes +x right, +y down, +z forward as in warpcam.

Reading accepts ``SIMPLE_PINHOLE``, ``PINHOLE`` and the distortion models ``SIMPLE_RADIAL``, ``RADIAL``,
``OPENCV``, ``FULL_OPENCV`` when all their distortion parameters are zero (warpcam has no distortion);
anything else is refused with the model name. ``points3D`` and COLMAP ≥ 3.12's ``rigs`` / ``frames`` files
are not read (``images`` holds every image's world → camera pose); writing produces the legacy three-file
model, which COLMAP and pycolmap read with trivial rigs.

Binary layout (little endian, ``src/colmap/scene/reconstruction_io_binary.cc``): ``cameras.bin`` =
``u64 n`` then per camera ``u32 camera_id, i32 model_id, u64 width, u64 height, f64 params[k]``;
``images.bin`` = ``u64 n`` then per image ``u32 image_id, f64 qw qx qy qz tx ty tz, u32 camera_id,
name NUL-terminated, u64 n_points2D, (f64 x, f64 y, u64 point3D_id)[n_points2D]``; ``points3D.bin`` =
``u64 n`` then ``u64 id, f64 xyz[3], u8 rgb[3], f64 error, u64 track_length, (u32, u32)[track_length]``.
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..geometry.camera import Camera, K_from_params
from ..geometry.rotation_formats import C_from_Rt, R_from_quaternion, quaternion_from_R
from ._records import as_records, image_names, require_pinhole, write_file_set
from .cameras_json import CameraRecord

#: COLMAP camera models: name → (model_id, number of params) (``src/colmap/sensor/models.h``).
COLMAP_MODELS = {
    "SIMPLE_PINHOLE": (0, 3), "PINHOLE": (1, 4), "SIMPLE_RADIAL": (2, 4), "RADIAL": (3, 5), "OPENCV": (4, 8),
    "OPENCV_FISHEYE": (5, 8), "FULL_OPENCV": (6, 12), "FOV": (7, 5), "SIMPLE_RADIAL_FISHEYE": (8, 4),
    "RADIAL_FISHEYE": (9, 5), "THIN_PRISM_FISHEYE": (10, 12), "RAD_TAN_THIN_PRISM_FISHEYE": (11, 16),
    "SIMPLE_DIVISION": (12, 4), "DIVISION": (13, 5), "SIMPLE_FISHEYE": (14, 3), "FISHEYE": (15, 4),
    "EUCM": (16, 6), "EQUIRECTANGULAR": (17, 2),
}
_MODEL_NAMES = {mid: name for name, (mid, _) in COLMAP_MODELS.items()}
#: Models that are a pinhole when their trailing distortion parameters are zero: name → (single focal?, k).
_PINHOLE_LIKE = {"SIMPLE_PINHOLE": True, "PINHOLE": False, "SIMPLE_RADIAL": True, "RADIAL": True,
                 "OPENCV": False, "FULL_OPENCV": False}
MODEL_FILES = tuple(f"{stem}.{ext}" for ext in ("txt", "bin") for stem in ("cameras", "images", "points3D",
                                                                          "rigs", "frames"))


@dataclass(frozen=True)
class ColmapCamera:
    """One line of ``cameras.txt``: model name, image size, parameters (pixels)."""

    model: str
    width: int
    height: int
    params: tuple[float, ...]


@dataclass(frozen=True)
class ColmapImage:
    """One image of ``images.txt``: world → camera quaternion (w, x, y, z) and translation, camera id, name."""

    image_id: int
    qvec: tuple[float, ...]
    tvec: tuple[float, ...]
    camera_id: int
    name: str


def colmap_camera_from_camera(cam: Camera) -> ColmapCamera:
    """``SIMPLE_PINHOLE (f, cx, cy)`` if ``fx == fy`` else ``PINHOLE (fx, fy, cx, cy)``; K's skew is dropped
    (callers refuse skewed cameras first, see :func:`write_colmap`)."""
    K = cam.K
    fx, fy, cx, cy = (float(v) for v in (K[0, 0], K[1, 1], K[0, 2], K[1, 2]))
    if fx == fy:
        return ColmapCamera("SIMPLE_PINHOLE", cam.width, cam.height, (fx, cx, cy))
    return ColmapCamera("PINHOLE", cam.width, cam.height, (fx, fy, cx, cy))


def K_from_colmap_camera(camera: ColmapCamera) -> np.ndarray:
    """(3, 3) K of a pinhole-like COLMAP camera (distortion parameters must be zero).

    Raises
    ------
    ValueError
        A model warpcam cannot hold (fisheye, FOV, ...), or non-zero distortion.
    """
    if camera.model not in _PINHOLE_LIKE:
        raise ValueError(f"camera model {camera.model} is not a pinhole; warpcam reads SIMPLE_PINHOLE and PINHOLE "
                         f"(and {', '.join(m for m in _PINHOLE_LIKE if 'PINHOLE' not in m)} with zero distortion)")
    single = _PINHOLE_LIKE[camera.model]
    n_k = 3 if single else 4
    extra = camera.params[n_k:]
    if any(v != 0.0 for v in extra):
        raise ValueError(f"camera model {camera.model} has distortion parameters {list(extra)}; warpcam cameras "
                         "have no distortion (undistort the images first, COLMAP image_undistorter)")
    if single:
        f, cx, cy = camera.params[:3]
        return K_from_params(f, f, cx, cy)
    fx, fy, cx, cy = camera.params[:4]
    return K_from_params(fx, fy, cx, cy)


def model_from_records(records, names=None) -> tuple[dict[int, ColmapCamera], list[ColmapImage]]:
    """COLMAP cameras (one per distinct intrinsics, ids from 1) and images (ids from 1, in record order).

    ``names`` are the image names (default :func:`~warpcam.io._records.image_names`: the camera names).
    """
    records = as_records(records)
    require_pinhole(records, "COLMAP's PINHOLE / SIMPLE_PINHOLE models")
    names = image_names(records) if names is None else list(names)
    if len(names) != len(records) or not all(isinstance(n, str) and n for n in names) or len(set(names)) != len(names):
        raise ValueError(f"image names must be {len(records)} distinct non-empty strings, got {names!r:.200}")
    cameras: dict[int, ColmapCamera] = {}
    ids: dict[ColmapCamera, int] = {}
    images = []
    for image_id, (rec, name) in enumerate(zip(records, names, strict=True), start=1):
        cc = colmap_camera_from_camera(rec.camera)
        if cc not in ids:
            ids[cc] = len(ids) + 1
            cameras[ids[cc]] = cc
        q = tuple(float(v) for v in quaternion_from_R(rec.camera.R))
        t = tuple(float(v) for v in rec.camera.t)
        images.append(ColmapImage(image_id, q, t, ids[cc], name))
    return cameras, images


def records_from_model(cameras: dict[int, ColmapCamera], images: list[ColmapImage], where: str = "") -> list:
    """:class:`CameraRecord` s (``frame=None``, name = image name) of a parsed model, sorted by image id."""
    prefix = f"{where}: " if where else ""
    records = []
    for img in sorted(images, key=lambda i: i.image_id):
        if img.camera_id not in cameras:
            raise ValueError(f"{prefix}image {img.image_id} ({img.name!r}) refers to camera {img.camera_id}, "
                             f"which is not in the cameras file (ids {sorted(cameras)})")
        cc = cameras[img.camera_id]
        try:
            K = K_from_colmap_camera(cc)
            R = R_from_quaternion(img.qvec)
            cam = Camera(K, R, C_from_Rt(R, img.tvec), cc.width, cc.height, img.name)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{prefix}image {img.image_id} ({img.name!r}), camera {img.camera_id}: {exc}") from exc
        records.append(CameraRecord(cam))
    return records


# -- text -------------------------------------------------------------------------------------------------------

def _fmt(value: float) -> str:
    """Shortest decimal that reads back as the same float64."""
    return repr(float(value))


def cameras_text(cameras: dict[int, ColmapCamera]) -> str:
    """``cameras.txt``: COLMAP's header comments, then ``CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]`` per camera."""
    lines = ["# Camera list with one line of data per camera:", "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]",
             f"# Number of cameras: {len(cameras)}"]
    for cid, c in cameras.items():
        lines.append(" ".join([str(cid), c.model, str(c.width), str(c.height), *map(_fmt, c.params)]))
    return "\n".join(lines) + "\n"


def images_text(images: list[ColmapImage]) -> str:
    """``images.txt``: per image ``IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME`` and an empty POINTS2D line."""
    lines = ["# Image list with two lines of data per image:",
             "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME", "#   POINTS2D[] as (X, Y, POINT3D_ID)",
             f"# Number of images: {len(images)}, mean observations per image: 0"]
    for im in images:
        lines.append(" ".join([str(im.image_id), *map(_fmt, im.qvec), *map(_fmt, im.tvec), str(im.camera_id),
                               im.name]))
        lines.append("")
    return "\n".join(lines) + "\n"


POINTS3D_TEXT = ("# 3D point list with one line of data per point:\n"
                 "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
                 "# Number of points: 0, mean track length: 0\n")


def _data_lines(path: Path):
    """(line number, stripped line) of a text file; ``ValueError`` if it is not UTF-8."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path} is not a COLMAP text file (not UTF-8: {exc})") from exc
    return [(n, line.strip()) for n, line in enumerate(text.splitlines(), start=1)]


#: Numbers as COLMAP's text reader takes them (Python's int() and float() also take ``6_40`` and non-ASCII digits).
_INT = re.compile(r"[-+]?[0-9]+")
_FLOAT = re.compile(r"[-+]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][-+]?[0-9]+)?|[-+]?(inf|infinity|nan)", re.IGNORECASE)


def _parse_int(path, n, token, what, lo=0, hi=2**64 - 1) -> int:
    if not _INT.fullmatch(token):
        raise ValueError(f"{path}:{n}: {what} must be an integer, got {token!r}")
    value = int(token)
    if not lo <= value <= hi:
        raise ValueError(f"{path}:{n}: {what} must lie in [{lo}, {hi}], got {value}")
    return value


def _parse_float(path, n, token, what) -> float:
    if not _FLOAT.fullmatch(token):
        raise ValueError(f"{path}:{n}: {what} must be a number, got {token!r}")
    value = float(token)
    if not np.isfinite(value):
        raise ValueError(f"{path}:{n}: {what} must be finite, got {token!r}")
    return value


def read_cameras_text(path) -> dict[int, ColmapCamera]:
    """Parse ``cameras.txt``: ``CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]``; errors name ``file:line``."""
    path = Path(path)
    cameras: dict[int, ColmapCamera] = {}
    for n, line in _data_lines(path):
        if not line or line.startswith("#"):
            continue
        tok = line.split()
        if len(tok) < 4:
            raise ValueError(f"{path}:{n}: a camera line needs CAMERA_ID MODEL WIDTH HEIGHT PARAMS[], got {line!r}")
        cid = _parse_int(path, n, tok[0], "CAMERA_ID", 0, 2**32 - 1)
        model = tok[1]
        if model not in COLMAP_MODELS:
            raise ValueError(f"{path}:{n}: unknown camera model {model!r} (COLMAP has {sorted(COLMAP_MODELS)})")
        width = _parse_int(path, n, tok[2], "WIDTH", 1)
        height = _parse_int(path, n, tok[3], "HEIGHT", 1)
        k = COLMAP_MODELS[model][1]
        if len(tok) - 4 != k:
            raise ValueError(f"{path}:{n}: camera model {model} has {k} parameters, got {len(tok) - 4}")
        params = tuple(_parse_float(path, n, t, f"parameter {i} of camera {cid}") for i, t in enumerate(tok[4:]))
        if cid in cameras:
            raise ValueError(f"{path}:{n}: camera id {cid} appears twice")
        cameras[cid] = ColmapCamera(model, width, height, params)
    return cameras


def read_images_text(path) -> list[ColmapImage]:
    """Parse ``images.txt`` (two lines per image, the second the 2-D points); errors name ``file:line``."""
    path = Path(path)
    lines = _data_lines(path)
    images, seen = [], set()
    i = 0
    while i < len(lines):
        n, line = lines[i]
        i += 1
        if not line or line.startswith("#"):
            continue
        tok = line.split()
        if len(tok) < 10:
            raise ValueError(f"{path}:{n}: an image line needs IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME, "
                             f"got {len(tok)} fields")
        if len(tok) > 10:
            raise ValueError(f"{path}:{n}: an image line has 10 fields (NAME without spaces), got {len(tok)}")
        image_id = _parse_int(path, n, tok[0], "IMAGE_ID", 0, 2**32 - 1)
        values = [_parse_float(path, n, t, k) for t, k in zip(tok[1:8], ("QW", "QX", "QY", "QZ", "TX", "TY", "TZ"),
                                                              strict=True)]
        camera_id = _parse_int(path, n, tok[8], "CAMERA_ID", 0, 2**32 - 1)
        if image_id in seen:
            raise ValueError(f"{path}:{n}: image id {image_id} appears twice")
        seen.add(image_id)
        if i < len(lines):  # the POINTS2D line: (X, Y, POINT3D_ID) triples, possibly empty
            pn, points = lines[i]
            i += 1
            if len(points.split()) % 3:
                raise ValueError(f"{path}:{pn}: the POINTS2D line of image {image_id} must hold (X, Y, POINT3D_ID) "
                                 f"triples, got {len(points.split())} numbers")
        try:
            R_from_quaternion(values[:4])
        except ValueError as exc:
            raise ValueError(f"{path}:{n}: image {image_id}: {exc}") from exc
        images.append(ColmapImage(image_id, tuple(values[:4]), tuple(values[4:]), camera_id, tok[9]))
    return images


# -- binary -----------------------------------------------------------------------------------------------------

class _Reader:
    """Little-endian struct reader that names the file, byte offset and item on truncation."""

    def __init__(self, path: Path):
        self.path, self.data, self.pos = path, path.read_bytes(), 0

    def read(self, fmt: str, what: str):
        size = struct.calcsize("<" + fmt)
        if self.pos + size > len(self.data):
            raise ValueError(f"{self.path}: truncated at byte {self.pos} reading {what} "
                             f"(needs {size} bytes, {len(self.data) - self.pos} left)")
        out = struct.unpack_from("<" + fmt, self.data, self.pos)
        self.pos += size
        return out

    def cstring(self, what: str) -> str:
        end = self.data.find(b"\0", self.pos)
        if end < 0:
            raise ValueError(f"{self.path}: truncated at byte {self.pos} reading {what} (no NUL terminator)")
        raw, self.pos = self.data[self.pos:end], end + 1
        try:
            return raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ValueError(f"{self.path}: byte {self.pos}: {what} is not UTF-8: {exc}") from exc

    def count(self, what: str, item_size: int) -> int:
        (n,) = self.read("Q", what)
        if n * item_size > len(self.data) - self.pos:
            raise ValueError(f"{self.path}: byte {self.pos - 8}: {what} = {n} cannot fit in the "
                             f"{len(self.data) - self.pos} bytes left (truncated or not a COLMAP file)")
        return n

    def done(self) -> None:
        if self.pos != len(self.data):
            raise ValueError(f"{self.path}: {len(self.data) - self.pos} unexpected bytes after the last entry "
                             f"(byte {self.pos})")


def read_cameras_binary(path) -> dict[int, ColmapCamera]:
    """Parse ``cameras.bin``; errors name the file, the byte offset and the camera."""
    r = _Reader(Path(path))
    cameras: dict[int, ColmapCamera] = {}
    for i in range(r.count("the number of cameras", 24)):
        cid, model_id, width, height = r.read("IiQQ", f"camera {i}")
        if model_id not in _MODEL_NAMES:
            raise ValueError(f"{r.path}: camera {cid}: unknown camera model id {model_id}")
        model = _MODEL_NAMES[model_id]
        params = r.read("d" * COLMAP_MODELS[model][1], f"the parameters of camera {cid}")
        if not np.all(np.isfinite(params)):
            raise ValueError(f"{r.path}: camera {cid}: parameters must be finite, got {list(params)}")
        if width < 1 or height < 1:
            raise ValueError(f"{r.path}: camera {cid}: image size must be positive, got {width}×{height}")
        if cid in cameras:
            raise ValueError(f"{r.path}: camera id {cid} appears twice")
        cameras[cid] = ColmapCamera(model, int(width), int(height), tuple(float(p) for p in params))
    r.done()
    return cameras


def read_images_binary(path) -> list[ColmapImage]:
    """Parse ``images.bin``; errors name the file, the byte offset and the image."""
    r = _Reader(Path(path))
    images, seen = [], set()
    for i in range(r.count("the number of images", 64)):
        image_id, *values, camera_id = r.read("IdddddddI", f"image {i}")
        name = r.cstring(f"the name of image {image_id}")
        n_points = r.count(f"the number of 2-D points of image {image_id}", 24)
        r.read("ddQ" * n_points, f"the 2-D points of image {image_id}")
        if not np.all(np.isfinite(values)):
            raise ValueError(f"{r.path}: image {image_id} ({name!r}): pose must be finite, got {values}")
        try:
            R_from_quaternion(values[:4])
        except ValueError as exc:
            raise ValueError(f"{r.path}: image {image_id} ({name!r}): {exc}") from exc
        if image_id in seen:
            raise ValueError(f"{r.path}: image id {image_id} appears twice")
        seen.add(image_id)
        images.append(ColmapImage(image_id, tuple(values[:4]), tuple(values[4:]), camera_id, name))
    r.done()
    return images


def cameras_binary(cameras: dict[int, ColmapCamera]) -> bytes:
    """``cameras.bin`` (layout in the module docstring)."""
    out = [struct.pack("<Q", len(cameras))]
    for cid, c in cameras.items():
        out.append(struct.pack("<IiQQ", cid, COLMAP_MODELS[c.model][0], c.width, c.height))
        out.append(struct.pack("<" + "d" * len(c.params), *c.params))
    return b"".join(out)


def images_binary(images: list[ColmapImage]) -> bytes:
    """``images.bin`` without 2-D points (layout in the module docstring)."""
    out = [struct.pack("<Q", len(images))]
    for im in images:
        out.append(struct.pack("<IdddddddI", im.image_id, *im.qvec, *im.tvec, im.camera_id))
        out.append(im.name.encode("utf-8") + b"\0")
        out.append(struct.pack("<Q", 0))
    return b"".join(out)


# -- the model directory ----------------------------------------------------------------------------------------

def _model_dir(path) -> Path:
    path = Path(path)
    return path.parent if path.name in MODEL_FILES else path


def colmap_kind(path) -> str | None:
    """``'colmap-bin'`` or ``'colmap'`` if ``path`` holds a binary / text model, else None: a model directory
    (binary first, as COLMAP prefers it), or one of its files (that file's encoding: ``images.txt`` names the
    text model even where a binary one lies beside it, as ``colmap model_converter`` leaves them)."""
    path = Path(path)
    d = _model_dir(path)
    for ext in (path.suffix[1:],) if path.name in MODEL_FILES else ("bin", "txt"):
        if (d / f"cameras.{ext}").is_file() and (d / f"images.{ext}").is_file():
            return "colmap-bin" if ext == "bin" else "colmap"
    return None


def read_colmap(path, binary: bool | None = None) -> list[CameraRecord]:
    """Read a COLMAP sparse model into :class:`CameraRecord` s (one per image, sorted by image id).

    Parameters
    ----------
    path : str or os.PathLike
        The model directory (``sparse/0``) or one of its files.
    binary : bool, optional
        Read the ``.bin`` (True) or ``.txt`` (False) files; default: the named file's encoding, or for a
        directory binary when both exist, as COLMAP does.

    Raises
    ------
    ValueError
        Missing files, malformed lines (``file:line``), truncated binary files (byte offset), unknown or
        distorted camera models, non-unit quaternions, images referring to missing cameras.
    """
    d = _model_dir(path)
    if binary is None:
        kind = colmap_kind(path)
        if kind is None:
            raise ValueError(f"{d} holds no COLMAP model (cameras.txt + images.txt or cameras.bin + images.bin)")
        binary = kind == "colmap-bin"
    ext = "bin" if binary else "txt"
    for stem in ("cameras", "images"):
        if not (d / f"{stem}.{ext}").is_file():
            raise ValueError(f"{d} has no {stem}.{ext}: not a COLMAP {'binary' if binary else 'text'} model")
    if binary:
        cameras, images = read_cameras_binary(d / "cameras.bin"), read_images_binary(d / "images.bin")
    else:
        cameras, images = read_cameras_text(d / "cameras.txt"), read_images_text(d / "images.txt")
    if not images:
        raise ValueError(f"{d / f'images.{ext}'} has no images (no camera poses)")
    return records_from_model(cameras, images, str(d))


def write_colmap(directory, records, binary: bool = False, names=None) -> list[Path]:
    """Write cameras as a COLMAP sparse model (``cameras``, ``images``, empty ``points3D``), all-or-nothing.

    Parameters
    ----------
    directory : str or os.PathLike
        The model directory; created if missing, with its parents (``sparse/0``). Other model files there
        (``rigs``, ``frames``, the other encoding) are removed so COLMAP reads this model.
    records : sequence of CameraRecord or Camera
        Image names are the camera names (``_<frame>`` appended where a name repeats).
    binary : bool
        ``.bin`` files instead of ``.txt``.
    names : sequence of str, optional
        Image names (the image files, relative to COLMAP's image folder) instead of the camera names.

    Raises
    ------
    ValueError
        An orthographic camera, a skewed K, or (text) an image name with whitespace.
    """
    cameras, images = model_from_records(records, names)
    for im in images:
        bad = "\0" if "\0" in im.name else None
        if not binary and any(ch.isspace() for ch in im.name):
            bad = "whitespace"
        if bad:
            raise ValueError(f"image name {im.name!r} contains {bad!r}, which a COLMAP "
                             f"{'binary' if binary else 'text'} model cannot hold")
    if binary:
        files = {"cameras.bin": cameras_binary(cameras), "images.bin": images_binary(images),
                 "points3D.bin": struct.pack("<Q", 0)}
    else:
        files = {"cameras.txt": cameras_text(cameras).encode("utf-8"),
                 "images.txt": images_text(images).encode("utf-8"), "points3D.txt": POINTS3D_TEXT.encode("utf-8")}
    return write_file_set(directory, files, stale=MODEL_FILES)
