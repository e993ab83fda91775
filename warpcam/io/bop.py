"""BOP ``scene_camera.json`` (Benchmark for 6D Object Pose Estimation): per-image K and world → camera pose.

Layout (``bop_toolkit/docs/bop_datasets_format.md``): a JSON object keyed by image id (``"0"``, ``"1"``, …),
each ``{"cam_K": 9 numbers (3×3 row-wise), "cam_R_w2c": 9 numbers (row-wise), "cam_t_w2c": 3 numbers (mm),
"depth_scale": float}``; ``P = K [R_w2c | t_w2c]``.

Conversion (``docs/formats.md``, *BOP*):

- pixels: BOP's camera frame is "as in OpenCV", and its toolkit back-projects pixel (x, y) with
  ``(x − cx)/fx`` (``misc.depth_im_to_dist_im_fast``), BlenderProc (which writes the synthetic BOP
  sets) sets ``cx = (W − 1)/2 − shift_x·…``: integer pixel centers, so ``cx_bop = cx − 0.5``,
  ``cy_bop = cy − 0.5``;
- units: ``cam_t_w2c`` is in millimetres: ``t_mm = world_unit_mm · t`` with ``t = −R C`` in world units
  (default ``world_unit_mm = 1000``, a world in metres);
- ``depth_scale`` (depth image × depth_scale = mm) is written as given (default 1) and checked positive on
  reading; it does not change the camera.

The image size is not part of BOP's per-image record. warpcam writes ``"width"`` and ``"height"`` into
each entry (the BOP toolkit keeps unknown keys); reading takes them from there, else from the
``width_px`` / ``height_px`` arguments, else from the dataset's ``camera.json`` (``width``, ``height``) in
the file's directory or up to three levels above (``DATASET/camera.json`` for ``DATASET/test/000001/``).
Entries without ``cam_R_w2c`` / ``cam_t_w2c`` (optional in BOP) and orthographic cameras are refused;
skew is kept (``cam_K`` is a full 3×3).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..geometry.camera import Camera, K_from_K_pixel_convention
from ..geometry.rotation_formats import C_from_Rt, R_from_rounded
from ._records import as_records, dump_json, integer, load_json, number, numbers, require_pinhole
from .atomic import atomic_write
from .cameras_json import CameraRecord

#: Millimetres per world unit assumed when none is given (a world in metres).
WORLD_UNIT_MM = 1000.0
#: Rotation accuracy accepted from a file (BOP files store ~8 significant digits); R is made orthonormal.
ROTATION_ATOL = 1e-6


def scene_camera_from_records(records, world_unit_mm: float = WORLD_UNIT_MM, depth_scale=1.0) -> dict:
    """The ``scene_camera.json`` document; keys are the records' frames when all are distinct, else 0, 1, …

    ``depth_scale`` is one number for every image or a sequence of one per record (:func:`depth_scales`
    of a BOP file being converted)."""
    records = as_records(records)
    require_pinhole(records, "BOP scene_camera.json", skew=True)
    world_unit_mm = number("world_unit_mm", world_unit_mm)
    if world_unit_mm <= 0:
        raise ValueError(f"world_unit_mm must be positive, got {world_unit_mm}")
    if isinstance(depth_scale, (list, tuple, np.ndarray)):
        if len(depth_scale) != len(records):
            raise ValueError(f"depth_scale must be one number or {len(records)} (one per camera), "
                             f"got {len(depth_scale)}")
        scales = [number(f"depth_scale[{i}]", d.item() if isinstance(d, np.generic) else d)
                  for i, d in enumerate(depth_scale)]
    else:
        scales = [number("depth_scale", depth_scale)] * len(records)
    if min(scales) <= 0:
        raise ValueError(f"depth_scale must be positive, got {min(scales)}")
    frames = [r.frame for r in records]
    use_frames = None not in frames and len(set(frames)) == len(frames) and min(frames) >= 0
    doc = {}
    for i, (rec, scale) in enumerate(zip(records, scales, strict=True)):
        cam = rec.camera
        K_bop = K_from_K_pixel_convention(cam.K, "corner", "opencv")
        doc[str(rec.frame if use_frames else i)] = {
            "cam_K": K_bop.ravel().tolist(),
            "cam_R_w2c": cam.R.ravel().tolist(),
            "cam_t_w2c": (world_unit_mm * cam.t).tolist(),
            "depth_scale": scale,
            "width": cam.width,
            "height": cam.height,
        }
    return doc


def _size_from_camera_json(path: Path) -> tuple[int, int] | None:
    for d in [path.parent, *list(path.parents)[1:4]]:
        cj = d / "camera.json"
        if cj.is_file():
            doc = load_json(cj)
            if not isinstance(doc, dict) or "width" not in doc or "height" not in doc:
                raise ValueError(f"{cj} has no 'width' and 'height' keys (BOP's camera.json has both)")
            return integer(f"{cj}: width", doc["width"]), integer(f"{cj}: height", doc["height"])
    return None


def records_from_scene_camera(doc, world_unit_mm: float = WORLD_UNIT_MM, size=None) -> list[CameraRecord]:
    """Validated records (name ``%06d`` of the image id, ``frame`` = image id), sorted by image id.

    ``size`` is the ``(width, height)`` used for entries without ``width`` / ``height``.
    """
    if not isinstance(doc, dict) or not doc:
        raise ValueError("a scene_camera.json document must be a non-empty JSON object keyed by image id")
    world_unit_mm = number("world_unit_mm", world_unit_mm)
    if world_unit_mm <= 0:
        raise ValueError(f"world_unit_mm must be positive, got {world_unit_mm}")
    records = []
    for key, entry in doc.items():
        where = f"[{key!r}]"
        try:
            im_id = int(key)
        except ValueError:
            raise ValueError(f"key {key!r} is not an image id (an integer)") from None
        if not isinstance(entry, dict):
            raise ValueError(f"{where} must be an object, got {type(entry).__name__}")
        if "cam_model" in entry:
            raise ValueError(f"{where} has a BOP24 'cam_model'; warpcam reads the pinhole 'cam_K'")
        for k in ("cam_K", "cam_R_w2c", "cam_t_w2c"):
            if k not in entry:
                raise ValueError(f"{where} is missing key {k!r}" + (" (optional in BOP, but warpcam needs the pose)"
                                                                   if k != "cam_K" else ""))
        if "depth_scale" in entry and number(f"{where}.depth_scale", entry["depth_scale"]) <= 0:
            raise ValueError(f"{where}.depth_scale must be positive, got {entry['depth_scale']!r}")
        if "width" in entry or "height" in entry:
            for k in ("width", "height"):
                if k not in entry:
                    raise ValueError(f"{where} has one of width / height but is missing key {k!r}")
            w, h = integer(f"{where}.width", entry["width"]), integer(f"{where}.height", entry["height"])
        elif size is not None:
            w, h = size
        else:
            raise ValueError(f"{where} has no image size: keys 'width', 'height' are missing and no camera.json "
                             "was found (give the size explicitly)")
        K_bop = np.array(numbers(f"{where}.cam_K", entry["cam_K"], 9, row=3)).reshape(3, 3)
        R = R_from_rounded(f"{where}.cam_R_w2c", np.array(numbers(f"{where}.cam_R_w2c", entry["cam_R_w2c"], 9, row=3))
                           .reshape(3, 3), ROTATION_ATOL)
        t = np.array(numbers(f"{where}.cam_t_w2c", entry["cam_t_w2c"], 3)) / world_unit_mm
        try:
            K = K_from_K_pixel_convention(K_bop, "opencv", "corner")
            cam = Camera(K, R, C_from_Rt(R, t), w, h, f"{im_id:06d}")
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from exc
        records.append((im_id, CameraRecord(cam, im_id)))
    ids = [i for i, _ in records]
    if len(set(ids)) != len(ids):
        raise ValueError(f"image ids repeat: {sorted(ids)}")
    return [rec for _, rec in sorted(records, key=lambda item: item[0])]


def depth_scales(path, records) -> list[float]:
    """The ``depth_scale`` of each of ``records`` in the BOP file ``path`` (matched by image id, the records'
    ``frame``); 1 where an entry has none. For converting BOP to BOP."""
    doc = load_json(path)
    out = []
    for rec in records:
        entry = doc.get(str(rec.frame)) if isinstance(doc, dict) and rec.frame is not None else None
        value = entry.get("depth_scale", 1.0) if isinstance(entry, dict) else 1.0
        out.append(number(f"{path}: [{str(rec.frame)!r}].depth_scale", value))
    return out


def write_bop(path, records, world_unit_mm: float = WORLD_UNIT_MM, depth_scale=1.0) -> Path:
    """Write ``scene_camera.json`` atomically (see :func:`scene_camera_from_records`)."""
    data = dump_json(scene_camera_from_records(records, world_unit_mm, depth_scale))
    return atomic_write(path, lambda f: f.write(data))


def read_bop(path, world_unit_mm: float = WORLD_UNIT_MM, width_px: int | None = None,
             height_px: int | None = None) -> list[CameraRecord]:
    """Read a BOP ``scene_camera.json``; ``ValueError`` names the file and the image id / key."""
    path = Path(path)
    doc = load_json(path)
    if (width_px is None) != (height_px is None):
        raise ValueError("give both width_px and height_px, or neither")
    size = (integer("width_px", width_px), integer("height_px", height_px)) if width_px is not None else None
    try:
        needs_size = isinstance(doc, dict) and any(isinstance(e, dict) and "width" not in e for e in doc.values())
        if size is None and needs_size:
            size = _size_from_camera_json(path)
        return records_from_scene_camera(doc, world_unit_mm, size)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from exc
