"""The ``warpcam.cameras/1`` JSON camera file (and a NumPy ``.npz`` twin), with atomic writes.

Layout::

    {"format": "warpcam.cameras/1",
     "pixel_convention": "top-left corner origin, pixel centres at +0.5",
     "cameras": [{"name": str, "frame": int | null, "width": int, "height": int,
                  "type": "perspective" | "orthographic",
                  "K": 3×3, "R": 3×3, "C": 3, "P": 3×4,
                  "blender": {BlenderCameraParams fields} | null}]}

K, R, C are the camera (``x_cam = R (X − C)``, ``P = K R [I | −C]``, or the affine P of an
:class:`~warpcam.geometry.camera.OrthographicCamera`); P is stored for readers that want only it and is
checked against K, R, C on reading, as is the ``blender`` block. Readers validate everything and raise
``ValueError`` naming the offending entry (``cameras[2].R``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..geometry.blender import (
    BlenderCameraParams,
    P_pixel_error_px,
    blender_params_from_dict,
    camera_from_blender,
    dict_from_blender_params,
)
from ..geometry.camera import Camera, OrthographicCamera
from ..geometry.checks import as_float_array, as_P, as_rotation
from ..geometry.decompose import unit_scale_P
from .atomic import atomic_write
from .jsonfile import read_json, write_json
from .points import P_from_text, load_npy

CAMERAS_FORMAT = "warpcam.cameras/1"
PIXEL_CONVENTION = "top-left corner origin, pixel centres at +0.5"
_TYPES: dict[type[Camera] | type[OrthographicCamera], str] = {Camera: "perspective",
                                                              OrthographicCamera: "orthographic"}
_CLASSES: dict[str, type[Camera] | type[OrthographicCamera]] = {v: k for k, v in _TYPES.items()}
#: Also read: Blender's enum values, which this format's documentation once showed for ``type``.
_LEGACY_TYPES: dict[str, type[Camera] | type[OrthographicCamera]] = {"PERSP": Camera, "ORTHO": OrthographicCamera}
_REQUIRED = ("name", "frame", "width", "height", "type", "K", "R", "C", "P")
#: Largest pixel disagreement over the image between a file's P and its K, R, C (P written rounded by other tools).
P_TOLERANCE_PX = 1e-4


@dataclass(frozen=True, eq=False)
class CameraRecord:
    """One camera of a camera file: the camera, the frame it belongs to, and its Blender settings.

    Parameters
    ----------
    camera : Camera or OrthographicCamera
    frame : int, optional
        Scene frame (Blender's frame number), None for a still.
    blender : BlenderCameraParams, optional
        The Blender settings the camera came from (or should be written as).
    """

    camera: Camera | OrthographicCamera
    frame: int | None = None
    blender: BlenderCameraParams | None = None

    def __post_init__(self):
        if not isinstance(self.camera, (Camera, OrthographicCamera)):
            raise TypeError(f"camera must be a Camera or OrthographicCamera, got {type(self.camera).__name__}")
        if self.frame is not None and (isinstance(self.frame, bool) or not isinstance(self.frame, (int, np.integer))):
            raise TypeError(f"frame must be an int or None, got {self.frame!r}")
        if self.frame is not None:
            object.__setattr__(self, "frame", int(self.frame))
        if self.blender is not None and not isinstance(self.blender, BlenderCameraParams):
            raise TypeError(f"blender must be BlenderCameraParams or None, got {type(self.blender).__name__}")


def dict_from_cameras(records) -> dict:
    """The ``warpcam.cameras/1`` document (plain dicts and lists) of a sequence of :class:`CameraRecord`."""
    records = list(records)
    for i, rec in enumerate(records):
        if not isinstance(rec, CameraRecord):
            raise TypeError(f"records[{i}] must be a CameraRecord, got {type(rec).__name__}")
    cameras = []
    for rec in records:
        cam = rec.camera
        cameras.append({
            "name": cam.name,
            "frame": rec.frame,
            "width": cam.width,
            "height": cam.height,
            "type": _TYPES[type(cam)],
            "K": cam.K.tolist(),
            "R": cam.R.tolist(),
            "C": cam.C.tolist(),
            "P": cam.P.tolist(),
            "blender": None if rec.blender is None else dict_from_blender_params(rec.blender),
        })
    return {"format": CAMERAS_FORMAT, "pixel_convention": PIXEL_CONVENTION, "cameras": cameras}


def _record_from_dict(i: int, entry) -> CameraRecord:
    where = f"cameras[{i}]"
    if not isinstance(entry, dict):
        raise ValueError(f"{where} must be an object, got {type(entry).__name__}")
    missing = [k for k in _REQUIRED if k not in entry]
    if missing:
        raise ValueError(f"{where} is missing keys {missing}")
    unknown = sorted(set(entry) - set(_REQUIRED) - {"blender"})
    if unknown:  # a misspelt "blendr" would drop the Blender settings without a word
        raise ValueError(f"{where} has unknown keys {unknown} (a camera has {[*_REQUIRED, 'blender']})")
    name, frame = entry["name"], entry["frame"]
    if name is not None and not isinstance(name, str):
        raise ValueError(f"{where}.name must be a string or null, got {name!r}")
    if frame is not None and (isinstance(frame, bool) or not isinstance(frame, int)):
        raise ValueError(f"{where}.frame must be an integer or null, got {frame!r}")
    if frame is not None and not -2**63 <= frame < 2**63:
        raise ValueError(f"{where}.frame {frame} does not fit in 64 bits")
    cls = (_CLASSES.get(entry["type"]) or _LEGACY_TYPES.get(entry["type"])) if isinstance(entry["type"], str) \
        else None
    if cls is None:
        raise ValueError(f"{where}.type must be one of {sorted(_CLASSES)}, got {entry['type']!r}")
    try:
        K = as_float_array(f"{where}.K", entry["K"], (3, 3))
        R = as_rotation(f"{where}.R", entry["R"])
        C = as_float_array(f"{where}.C", entry["C"], (3,))
        P = as_float_array(f"{where}.P", entry["P"], (3, 4))
        cam = cls(K, R, C, entry["width"], entry["height"], name)
        # P at any scale, no overflow in the products; a K, R, C whose P overflows is refused here
        P, P_cam = unit_scale_P(P), unit_scale_P(cam.P)
    except (TypeError, ValueError) as exc:
        raise ValueError(str(exc) if str(exc).startswith(where) else f"{where}: {exc}") from exc
    scale = float(np.vdot(P, P_cam) / np.vdot(P_cam, P_cam))
    err = np.abs(P - scale * P_cam).max() / np.abs(P_cam).max()
    # in pixels too: far from the origin P's entries hide cx and an orthographic camera's scale; points as far
    # in front as the camera is from the origin (nearer ones lose digits to P X's cancellation)
    reach = max(1.0, float(np.abs(cam.C).max()))
    err_px = P_pixel_error_px(cam, P, (reach, 100.0 * reach)) if scale != 0 else math.inf
    if scale == 0 or err > 1e-9 or err_px > P_TOLERANCE_PX:
        raise ValueError(f"{where}.P disagrees with K, R, C (relative error {err:.3g} at the best scale, "
                         f"{err_px:.3g} px over the image)")
    blender = entry.get("blender")
    if blender is not None:
        try:
            blender = blender_params_from_dict(blender)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{where}.blender: {exc}") from exc
        _check_blender_matches(where, blender, cam)
    return CameraRecord(cam, frame, blender)


def _check_blender_matches(where: str, params: BlenderCameraParams, cam) -> None:
    """Refuse a ``blender`` block that describes another camera than K, R, C."""
    other = camera_from_blender(params)
    if type(other) is not type(cam) or (other.width, other.height) != (cam.width, cam.height):
        raise ValueError(f"{where}.blender describes a {type(other).__name__} of {other.width}×{other.height}, "
                         f"not the {type(cam).__name__} of {cam.width}×{cam.height}")
    dK = np.abs(other.K - cam.K).max() / np.abs(cam.K).max()
    dR = np.abs(other.R - cam.R).max()
    dC = np.abs(other.C - cam.C).max() / (1.0 + np.abs(cam.C).max())
    if max(dK, dR, dC) > 1e-7:
        raise ValueError(f"{where}.blender disagrees with K, R, C (relative differences K {dK:.3g}, "
                         f"R {dR:.3g}, C {dC:.3g})")


def cameras_from_dict(data) -> list[CameraRecord]:
    """Validated :class:`CameraRecord` list of a parsed ``warpcam.cameras/1`` document."""
    if not isinstance(data, dict):
        raise ValueError(f"a {CAMERAS_FORMAT} document must be a JSON object, got {type(data).__name__}")
    for key in ("format", "pixel_convention", "cameras"):
        if key not in data:
            raise ValueError(f"camera file is missing key {key!r}")
    if data["format"] != CAMERAS_FORMAT:
        raise ValueError(f"format must be {CAMERAS_FORMAT!r}, got {data['format']!r}")
    if data["pixel_convention"] != PIXEL_CONVENTION:
        raise ValueError(f"pixel_convention must be {PIXEL_CONVENTION!r}, got {data['pixel_convention']!r}")
    unknown = sorted(set(data) - {"format", "pixel_convention", "cameras"})
    if unknown:
        raise ValueError(f"camera file has unknown keys {unknown} (it has format, pixel_convention, cameras)")
    if not isinstance(data["cameras"], list):
        raise ValueError(f"cameras must be a list, got {type(data['cameras']).__name__}")
    return [_record_from_dict(i, entry) for i, entry in enumerate(data["cameras"])]


def write_cameras_json(path, records) -> Path:
    """Write :class:`CameraRecord` s as a ``warpcam.cameras/1`` JSON file, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Target file; its directory must exist. Replaced only once the whole file is written.
    records : iterable of CameraRecord

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    return write_json(path, dict_from_cameras(records))


def read_cameras_json(path) -> list[CameraRecord]:
    """Read and validate a ``warpcam.cameras/1`` JSON file.

    Raises
    ------
    ValueError
        Not JSON, wrong format tag, missing or duplicate keys, NaN/Infinity (which Python's ``json``
        writes) or overflowing numbers, a non-rotation R, a P or ``blender`` block inconsistent with K, R, C;
        the message names the entry.
    OSError
        The file cannot be read.
    """
    path = Path(path)
    data = read_json(path, "camera file")
    try:
        return cameras_from_dict(data)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from exc


def write_cameras_npz(path, records) -> Path:
    """Write the cameras as stacked arrays in a ``.npz``, atomically.

    Arrays: ``K, R`` (N, 3, 3), ``C`` (N, 3), ``P`` (N, 3, 4), ``width, height, frame`` (N,) int64
    (frame −1 for a still), ``has_frame`` (N,) bool (False for a still: frame −1 is also a frame),
    ``orthographic`` (N,) bool, ``name`` (N,) unicode, ``format`` () unicode.
    """
    records = list(cameras_from_dict(dict_from_cameras(records)))
    cams = [r.camera for r in records]
    arrays: dict[str, Any] = {
        "format": np.array(CAMERAS_FORMAT),
        "K": np.array([c.K for c in cams]).reshape(-1, 3, 3),
        "R": np.array([c.R for c in cams]).reshape(-1, 3, 3),
        "C": np.array([c.C for c in cams]).reshape(-1, 3),
        "P": np.array([c.P for c in cams]).reshape(-1, 3, 4),
        "width": np.array([c.width for c in cams], dtype=np.int64),
        "height": np.array([c.height for c in cams], dtype=np.int64),
        "frame": np.array([-1 if r.frame is None else r.frame for r in records], dtype=np.int64),
        "has_frame": np.array([r.frame is not None for r in records], dtype=bool),
        "orthographic": np.array([isinstance(c, OrthographicCamera) for c in cams], dtype=bool),
        "name": np.array(["" if c.name is None else c.name for c in cams], dtype=str),
    }
    return atomic_write(path, lambda f: np.savez(f, **arrays))


def P_from_file(path) -> np.ndarray:
    """(3, 4) float64 camera matrix from a bare ``.npy``, or a ``.txt`` / ``.json`` file (12 numbers, JSON or a
    Python list: :func:`warpcam.io.points.P_from_text`).

    Raises
    ------
    ValueError
        Unknown suffix, unparsable text, wrong shape, non-finite entries or rank < 3.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".npy":
        try:
            P = load_npy(path, "P", (4,))
        except ValueError as exc:
            raise ValueError(f"{path}: cannot read a 3×4 P: {str(exc).removeprefix(f'{path}: ')}") from None
    elif suffix in (".txt", ".json"):
        if path.stat().st_size > 100_000:
            raise ValueError(f"{path}: {path.stat().st_size} bytes is not a 3×4 P")
        try:
            text = path.read_bytes().decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise ValueError(f"{path}: not a UTF-8 text file ({exc.reason} at byte {exc.start})") from None
        P = P_from_text(text, f"{path}: cannot read a 3×4 P")
    else:
        raise ValueError(f"a bare P must be a .npy or .txt file (or .json), got {path.name!r}")
    return as_P(f"P in {path.name}", P)
