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
original NeRF files, radians) and instant-ngp's ``x_fov`` / ``y_fov`` (degrees) when ``fl_x`` / ``fl_y``
are absent (with both, they must agree to ``ANGLE_FOCAL_RTOL``: trainers differ in which one they use), with
``cx, cy`` defaulting to the image center as instant-ngp does, and ``w``, ``h`` read from each frame's image
where the file has neither (the original NeRF files: ``./train/r_0`` is ``train/r_0.png``). Non-zero
distortion (``k1 … p2``, ``distortion_params``), fisheye and f-theta lenses (``is_fisheye``, any ``ftheta_p0 …`` key,
zero or not), a rolling shutter, a ``transform_matrix_start`` / ``_end`` other than the frame's
``transform_matrix`` (motion blur), non-pinhole ``camera_model`` s and orthographic cameras are refused.
An untagged frame's ``file_path`` becomes its camera's name (a tagged one's is the tag's, below), and is
written back unchanged.
Each frame may carry ``"warpcam": {"camera": name, "frame": n}``
(written by warpcam, ignored by the trainers) so an animated camera reads back as one camera over frames,
plus, for a camera exported from Blender, ``"blender"``: its Blender settings (the ``warpcam.cameras/1``
block, checked against the frame's K, R, C), so an import into Blender restores them exactly.
"""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path

import numpy as np

from ..geometry.blender import (
    RC_from_matrix_world,
    blender_params_from_dict,
    dict_from_blender_params,
    matrix_world_from_RC,
)
from ..geometry.camera import Camera, K_from_params
from ._records import (
    _split_image_suffix,
    as_records,
    dump_json,
    image_names,
    integer,
    load_json,
    number,
    numbers,
    require_pinhole,
)
from .atomic import atomic_write
from .cameras_json import CameraRecord, _check_blender_matches
from .image_size import image_size_from_file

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


def _default_file_paths(records) -> list[str]:
    """``file_path`` per record: a name that is a path (``images/frame_00001.png``, ``./train/r_1``) kept as it
    is where no other record has it, else ``images/<distinct image name>``."""
    names = image_names(records, ".png")
    raw = [rec.camera.name for rec in records]
    counts = Counter(raw)
    return [r if r and counts[r] == 1 and r.strip() == r and _is_file_path(r) else f"images/{n}"
            for r, n in zip(raw, names, strict=True)]


def _is_file_path(name: str) -> bool:
    """A camera name that is an image's path (a transforms.json's ``file_path``, COLMAP's ``images/x.png``):
    folders and an image suffix, or the original NeRF's ``./train/r_0`` (a camera named ``rig/left`` is not)."""
    path = name.replace("\\", "/")
    return "/" in path and (bool(_split_image_suffix(path)[1]) or path.startswith(("./", "../")))


def transforms_from_records(records, file_paths=None) -> dict:
    """The ``transforms.json`` document of perspective cameras.

    Parameters
    ----------
    records : sequence of CameraRecord or Camera
    file_paths : sequence of str, optional
        ``file_path`` per frame (the rendered image, relative to the file); default: a name with a folder
        in it (a ``file_path`` read from a transforms.json or COLMAP's ``images/frame_00001.png``) as it is,
        else ``images/<name>`` from :func:`~warpcam.io._records.image_names` (``.png`` added where the name
        has no image suffix).
    """
    records = as_records(records)
    require_pinhole(records, "NeRF transforms.json")
    if file_paths is None:
        file_paths = _default_file_paths(records)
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
    T = np.array(numbers(where, value, 4 * len(value), row=4)).reshape(len(value), 4)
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
#: Field angles read with the focal lengths: the original NeRF's (radians) and instant-ngp's (degrees).
ANGLE_KEYS = ("camera_angle_x", "camera_angle_y", "x_fov", "y_fov")
#: instant-ngp's f-theta lens coefficients: any of them present makes its lens an f-theta one, zero or not.
FTHETA_KEYS = ("ftheta_p0", "ftheta_p1", "ftheta_p2", "ftheta_p3", "ftheta_p4")


def _size_from_image(where: str, frame: dict, base_dir: Path | None) -> tuple[int, int] | None:
    """``(w, h)`` of the frame's image (``file_path`` relative to the file; with ``.png`` added when it has no
    suffix, as the original NeRF loader does), or None where there is no such image."""
    path = frame.get("file_path")
    if base_dir is None or not isinstance(path, str) or not path:
        return None
    image = base_dir / path.replace("\\", "/")
    for candidate in (image, image.with_name(image.name + ".png")) if not image.suffix else (image,):
        if candidate.is_file():
            try:
                return image_size_from_file(candidate)
            except ValueError as exc:
                raise ValueError(f"{where}: the image size is neither given (w, h) nor readable: {exc}") from exc
    return None


def _intrinsics(where: str, doc: dict, frame: dict, base_dir: Path | None = None) -> tuple[np.ndarray, int, int]:
    """K, w, h of one frame from its keys and the top-level ones (w, h from its image where neither is given and
    ``base_dir``, the file's folder, holds it)."""
    values = {}
    for key in (*INTRINSIC_KEYS, *ANGLE_KEYS):
        top, own = doc.get(key), frame.get(key)
        if top is not None and own is not None and top != own:
            raise ValueError(f"{where}.{key} = {own!r} contradicts the top-level {key} = {top!r} (nerfstudio uses "
                             "the top-level value, instant-ngp the frame's)")
        if own is not None or top is not None:
            values[key] = (own if own is not None else top, f"{where}.{key}" if own is not None else key)
    if "w" not in values and "h" not in values and (size := _size_from_image(where, frame, base_dir)) is not None:
        values["w"], values["h"] = (size[0], f"{where}: its image's width"), (size[1], f"{where}: its image's height")
    for key in ("w", "h"):
        if key not in values:
            raise ValueError(f"{where} has no image size: key {key!r} is missing (top level or per frame)"
                             + ("" if base_dir is None else ", and its file_path is no image to read it from"))
    w, h = (integer(values[k][1], values[k][0]) for k in ("w", "h"))
    f = {}
    for key, side, angles in (("fl_x", w, ("camera_angle_x", "x_fov")), ("fl_y", h, ("camera_angle_y", "y_fov"))):
        focals = [(number(values[key][1], values[key][0]), f"{values[key][1]} = {values[key][0]!r} px")] \
            if key in values else []
        for angle in angles:  # radians (the original NeRF files), degrees (instant-ngp's x_fov / y_fov)
            if angle in values:
                a = number(values[angle][1], values[angle][0])
                unit, half_turn = ("°", 180.0) if angle.endswith("_fov") else (" rad", math.pi)
                if not 0 < a < half_turn:
                    raise ValueError(f"{values[angle][1]} must lie in (0, {half_turn:g}){unit}, got {a}")
                focals.append((0.5 * side / math.tan(0.5 * a * math.pi / half_turn),
                               f"{values[angle][1]} = {a!r}{unit}"))
        for value, said in focals[1:]:
            if abs(value - focals[0][0]) > ANGLE_FOCAL_RTOL * abs(focals[0][0]):
                raise ValueError(f"{focals[0][1]} contradicts {said}: focal lengths {focals[0][0]:.6g} and "
                                 f"{value:.6g} px over {side} px (trainers differ in which they use)")
        if focals:
            f[key] = focals[0][0]
    if "fl_x" not in f:
        raise ValueError(f"{where} has no focal length: key 'fl_x' (or 'camera_angle_x', 'x_fov') is missing")
    f.setdefault("fl_y", f["fl_x"])
    cx = number(values["cx"][1], values["cx"][0]) if "cx" in values else w / 2
    cy = number(values["cy"][1], values["cy"][0]) if "cy" in values else h / 2
    try:
        return K_from_params(f["fl_x"], f["fl_y"], cx, cy), w, h
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from exc


def _check_no_distortion(where: str, d: dict) -> None:
    if d.get("is_fisheye") not in (None, False, 0):
        raise ValueError(f"{where}is_fisheye = {d['is_fisheye']!r}: a fisheye lens is not a pinhole camera (warpcam "
                         "has no such lens model; undistort first)")
    for key in FTHETA_KEYS:
        if key in d:
            raise ValueError(f"{where}{key} = {d[key]!r}: an f-theta lens (instant-ngp reads the key as one) is not a "
                             "pinhole camera")
    if "rolling_shutter" in d:
        rs = d["rolling_shutter"]
        if not isinstance(rs, list) or any(number(f"{where}rolling_shutter", v) != 0.0 for v in rs):
            raise ValueError(f"{where}rolling_shutter = {rs!r:.80}: a rolling-shutter camera moves during the "
                             "exposure; warpcam reads one pose a frame")
    for key in DISTORTION_KEYS:
        if key in d and number(f"{where}{key}", d[key]) != 0.0:
            raise ValueError(f"{where}{key} = {d[key]!r}: warpcam cameras have no distortion (undistort first)")
    if "distortion_params" in d:
        params = d["distortion_params"]
        if not isinstance(params, list) or any(number(f"{where}distortion_params", v) != 0.0 for v in params):
            raise ValueError(f"{where}distortion_params = {params!r}: warpcam cameras have no distortion")


def records_from_transforms(doc, base_dir=None) -> list[CameraRecord]:
    """Validated :class:`CameraRecord` s of a parsed ``transforms.json``; errors name the key (``frames[3].w``).

    ``base_dir``: the file's folder, where the frames' images are looked up for their size when the file
    gives none (the original NeRF files: ``camera_angle_x`` and ``./train/r_0`` only)."""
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
        K, w, h = _intrinsics(where, doc, frame, None if base_dir is None else Path(base_dir))
        R, C = _RC_from_transform_matrix(f"{where}.transform_matrix", frame["transform_matrix"])
        for key in ("transform_matrix_start", "transform_matrix_end"):  # instant-ngp's motion blur
            if key in frame:
                R2, C2 = _RC_from_transform_matrix(f"{where}.{key}", frame[key])
                if np.abs(R2 - R).max() > 1e-9 or np.abs(C2 - C).max() > 1e-9 * max(1.0, np.abs(C).max()):
                    raise ValueError(f"{where}.{key} differs from its transform_matrix: a camera that moves "
                                     "during the exposure; warpcam reads one pose a frame")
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
        return records_from_transforms(doc, Path(path).parent)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from exc
