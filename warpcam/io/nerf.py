"""NeRF ``transforms.json`` (nerfstudio, instant-ngp): pinhole intrinsics and camera → world matrices.

Conversion (``docs/formats.md``, *NeRF*):

- pixels: nerfstudio casts the ray of pixel (row i, column j) through ``(j + 0.5, i + 0.5)``
  (``Cameras.get_image_coords(pixel_offset=0.5)``) with ``x = (u − cx)/fl_x``, ``y = −(v − cy)/fl_y``, so
  ``fl_x, fl_y, cx, cy`` are warpcam's ``fx, fy, cx, cy`` unchanged (no skew: refused);
- pose: ``transform_matrix`` is camera → world with OpenGL camera axes (+x right, +y up, +z backwards,
  the camera looks down −z), exactly Blender's ``matrix_world`` of a camera:
  ``T = [[Rᵀ diag(1, −1, −1), C], [0, 0, 0, 1]]`` (:func:`~warpcam.geometry.blender.matrix_world_from_RC`),
  and back ``R = diag(1, −1, −1) Tᵣᵀ``, ``C = T[:3, 3]``.

Intrinsics are written once at the top level when every frame shares them, else per frame. Reading
accepts them at either level (a frame value that contradicts the top-level one is refused: nerfstudio
would use the top-level one, instant-ngp the frame's), and ``camera_angle_x`` / ``camera_angle_y`` (the
original NeRF files) when ``fl_x`` / ``fl_y`` are absent (with both, they must agree to
``ANGLE_FOCAL_RTOL``), with ``cx, cy`` defaulting to the image center as instant-ngp does. Non-zero
distortion (``k1 … p2``, ``distortion_params``), non-pinhole ``camera_model`` s and orthographic cameras are
refused. Each frame may carry ``"warpcam": {"camera": name, "frame": n}``
(written by warpcam, ignored by the trainers) so an animated camera reads back as one camera over frames,
plus, for a camera exported from Blender, ``"blender"``: its Blender settings (the ``warpcam.cameras/1``
block, checked against the frame's K, R, C), so an import into Blender restores them exactly.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..geometry.blender import (
    RC_from_matrix_world,
    blender_params_from_dict,
    dict_from_blender_params,
    matrix_world_from_RC,
)
from ..geometry.camera import Camera, K_from_params
from ._records import as_records, dump_json, image_names, integer, load_json, number, numbers, require_pinhole
from .atomic import atomic_write
from .cameras_json import CameraRecord, _check_blender_matches

INTRINSIC_KEYS = ("fl_x", "fl_y", "cx", "cy", "w", "h")
DISTORTION_KEYS = ("k1", "k2", "k3", "k4", "p1", "p2")
#: ``camera_model`` values nerfstudio maps to its PERSPECTIVE (pinhole) camera (``CAMERA_MODEL_TO_TYPE``).
PINHOLE_MODELS = ("SIMPLE_PINHOLE", "PINHOLE", "SIMPLE_RADIAL", "RADIAL", "OPENCV")
#: Largest deviation of a rotation column from unit length accepted (float32 files); scale is not dropped.
ROTATION_ATOL = 1e-5


def nerf_intrinsics_from_camera(cam: Camera) -> dict:
    """``{"fl_x", "fl_y", "cx", "cy", "w", "h"}`` of a camera (pixels, the same pixel convention)."""
    K = cam.K
    return {"fl_x": float(K[0, 0]), "fl_y": float(K[1, 1]), "cx": float(K[0, 2]), "cy": float(K[1, 2]),
            "w": cam.width, "h": cam.height}


def transforms_from_records(records, file_paths=None) -> dict:
    """The ``transforms.json`` document of perspective cameras.

    Parameters
    ----------
    records : sequence of CameraRecord or Camera
    file_paths : sequence of str, optional
        ``file_path`` per frame (the rendered image, relative to the file); default
        ``images/<name>.png`` from :func:`~warpcam.io._records.image_names`.
    """
    records = as_records(records)
    require_pinhole(records, "NeRF transforms.json")
    if file_paths is None:
        file_paths = [f"images/{n}" for n in image_names(records, ".png")]
    file_paths = list(file_paths)
    if len(file_paths) != len(records) or not all(isinstance(p, str) and p for p in file_paths):
        raise ValueError(f"file_paths must be {len(records)} non-empty strings, got {file_paths!r}")
    intr = [nerf_intrinsics_from_camera(r.camera) for r in records]
    shared = all(i == intr[0] for i in intr)
    doc: dict = {"camera_model": "OPENCV", **(intr[0] if shared else {})}
    frames = []
    for rec, fi, path in zip(records, intr, file_paths, strict=True):
        frame = {"file_path": path, **({} if shared else fi),
                 "transform_matrix": matrix_world_from_RC(rec.camera.R, rec.camera.C).tolist()}
        tag = {"camera": rec.camera.name, "frame": rec.frame}
        if rec.blender is not None:
            tag["blender"] = dict_from_blender_params(rec.blender)
        if any(v is not None for v in tag.values()):
            frame["warpcam"] = tag
        frames.append(frame)
    doc["frames"] = frames
    return doc


def _RC_from_transform_matrix(where: str, value) -> tuple[np.ndarray, np.ndarray]:
    """R (world → camera) and C of a 4×4 or 3×4 OpenGL camera → world matrix."""
    if not isinstance(value, list) or len(value) not in (3, 4) or not all(isinstance(r, list) for r in value):
        raise ValueError(f"{where} must be a 4×4 (or 3×4) list of rows, got {value!r:.80}")
    T = np.array(numbers(where, value, 4 * len(value))).reshape(len(value), 4)
    if len(T) == 4 and np.abs(T[3] - [0, 0, 0, 1]).max() > 1e-9:
        raise ValueError(f"{where} must have the last row [0, 0, 0, 1], got {T[3].tolist()}")
    norms = np.linalg.norm(T[:3, :3], axis=0)
    if np.abs(norms - 1.0).max() > ROTATION_ATOL:
        raise ValueError(f"{where} must have a rotation block (unit columns), got column lengths {norms.tolist()}: "
                         "a scaled camera → world matrix changes nerfstudio's rays")
    try:
        return RC_from_matrix_world(np.vstack([T[:3], [0.0, 0.0, 0.0, 1.0]]), atol=ROTATION_ATOL)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from exc


#: How far a focal length may differ from the one its field angle gives (both given: angles written rounded).
ANGLE_FOCAL_RTOL = 1e-3


def _intrinsics(where: str, doc: dict, frame: dict) -> tuple[np.ndarray, int, int]:
    """K, w, h of one frame from its keys and the top-level ones."""
    values = {}
    for key in (*INTRINSIC_KEYS, "camera_angle_x", "camera_angle_y"):
        top, own = doc.get(key), frame.get(key)
        if top is not None and own is not None and top != own:
            raise ValueError(f"{where}.{key} = {own!r} contradicts the top-level {key} = {top!r} (nerfstudio uses "
                             "the top-level value, instant-ngp the frame's)")
        if own is not None or top is not None:
            values[key] = (own if own is not None else top, f"{where}.{key}" if own is not None else key)
    for key in ("w", "h"):
        if key not in values:
            raise ValueError(f"{where} has no image size: key {key!r} is missing (top level or per frame)")
    w, h = (integer(values[k][1], values[k][0]) for k in ("w", "h"))
    f = {}
    for key, angle, side in (("fl_x", "camera_angle_x", w), ("fl_y", "camera_angle_y", h)):
        from_angle = None
        if angle in values:
            a = number(values[angle][1], values[angle][0])
            if not 0 < a < math.pi:
                raise ValueError(f"{values[angle][1]} must lie in (0, π) radians, got {a}")
            from_angle = 0.5 * side / math.tan(0.5 * a)
        if key in values:
            f[key] = number(values[key][1], values[key][0])
            if from_angle is not None and abs(f[key] - from_angle) > ANGLE_FOCAL_RTOL * abs(f[key]):
                raise ValueError(f"{values[key][1]} = {f[key]!r} px contradicts {values[angle][1]} = {a!r} rad, "
                                 f"a focal length of {from_angle:.6g} px over {side} px")
        elif from_angle is not None:
            f[key] = from_angle
    if "fl_x" not in f:
        raise ValueError(f"{where} has no focal length: key 'fl_x' (or 'camera_angle_x') is missing")
    f.setdefault("fl_y", f["fl_x"])
    cx = number(values["cx"][1], values["cx"][0]) if "cx" in values else w / 2
    cy = number(values["cy"][1], values["cy"][0]) if "cy" in values else h / 2
    try:
        return K_from_params(f["fl_x"], f["fl_y"], cx, cy), w, h
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from exc


def _check_no_distortion(where: str, d: dict) -> None:
    for key in DISTORTION_KEYS:
        if key in d and number(f"{where}{key}", d[key]) != 0.0:
            raise ValueError(f"{where}{key} = {d[key]!r}: warpcam cameras have no distortion (undistort first)")
    if "distortion_params" in d:
        params = d["distortion_params"]
        if not isinstance(params, list) or any(number(f"{where}distortion_params", v) != 0.0 for v in params):
            raise ValueError(f"{where}distortion_params = {params!r}: warpcam cameras have no distortion")


def records_from_transforms(doc) -> list[CameraRecord]:
    """Validated :class:`CameraRecord` s of a parsed ``transforms.json``; errors name the key (``frames[3].w``)."""
    if not isinstance(doc, dict):
        raise ValueError(f"a transforms.json document must be a JSON object, got {type(doc).__name__}")
    model = doc.get("camera_model", "OPENCV")
    if model not in PINHOLE_MODELS:
        raise ValueError(f"camera_model {model!r} is not a pinhole camera (warpcam reads {list(PINHOLE_MODELS)})")
    _check_no_distortion("", doc)
    frames = doc.get("frames")
    if not isinstance(frames, list) or not frames:
        raise ValueError(f"key 'frames' must be a non-empty list, got {frames!r:.80}")
    records = []
    for i, frame in enumerate(frames):
        where = f"frames[{i}]"
        if not isinstance(frame, dict):
            raise ValueError(f"{where} must be an object, got {type(frame).__name__}")
        for key in ("file_path", "transform_matrix"):
            if key not in frame:
                raise ValueError(f"{where} is missing key {key!r}")
        if not isinstance(frame["file_path"], str):
            raise ValueError(f"{where}.file_path must be a string, got {frame['file_path']!r}")
        if "camera_model" in frame and frame["camera_model"] not in PINHOLE_MODELS:
            raise ValueError(f"{where}.camera_model {frame['camera_model']!r} is not a pinhole camera")
        _check_no_distortion(f"{where}.", frame)
        K, w, h = _intrinsics(where, doc, frame)
        R, C = _RC_from_transform_matrix(f"{where}.transform_matrix", frame["transform_matrix"])
        name, frame_no = frame["file_path"], None
        tag = frame.get("warpcam")
        if tag is not None:
            if not isinstance(tag, dict) or set(tag) - {"camera", "frame", "blender"}:
                raise ValueError(f"{where}.warpcam must be an object with keys 'camera', 'frame', 'blender', "
                                 f"got {tag!r:.200}")
            if tag.get("camera") is not None:
                if not isinstance(tag["camera"], str):
                    raise ValueError(f"{where}.warpcam.camera must be a string, got {tag['camera']!r}")
                name = tag["camera"]
            if tag.get("frame") is not None:
                frame_no = integer(f"{where}.warpcam.frame", tag["frame"], lo=-(2**31))
        try:
            cam = Camera(K, R, C, w, h, name)
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from exc
        blender = None
        if tag is not None and tag.get("blender") is not None:
            try:
                blender = blender_params_from_dict(tag["blender"])
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{where}.warpcam.blender: {exc}") from exc
            _check_blender_matches(f"{where}.warpcam.blender", blender, cam)
        records.append(CameraRecord(cam, frame_no, blender))
    return records


def write_nerf(path, records, file_paths=None) -> Path:
    """Write ``transforms.json`` atomically (see :func:`transforms_from_records`)."""
    data = dump_json(transforms_from_records(records, file_paths))
    return atomic_write(path, lambda f: f.write(data))


def read_nerf(path) -> list[CameraRecord]:
    """Read a ``transforms.json``; ``ValueError`` names the file and the key."""
    doc = load_json(path)
    try:
        return records_from_transforms(doc)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from exc
