"""Readers and writers, the only layer that touches files: camera files (warpcam, COLMAP, NeRF, OpenCV, BOP),
points and bare P (:mod:`.points`), images (:mod:`.images`, :mod:`.png`), EXR render passes (:mod:`.exr`,
:mod:`.openexr`), height maps (:mod:`.heightmaps`), the commands' tables (:mod:`.tables`), strict JSON
(:mod:`.jsonfile`), all written through :mod:`.atomic`. No math is hidden here; no bpy, no Warp."""

from .bop import read_bop, write_bop
from .camera_formats import FORMATS, guess_format, read_cameras, write_cameras
from .cameras_json import (
    CAMERAS_FORMAT,
    PIXEL_CONVENTION,
    CameraRecord,
    P_from_file,
    read_cameras_json,
    write_cameras_json,
    write_cameras_npz,
)
from .colmap import read_colmap, write_colmap
from .nerf import read_nerf, write_nerf
from .opencv_calib import read_opencv, write_opencv

__all__ = [
    "CAMERAS_FORMAT",
    "FORMATS",
    "PIXEL_CONVENTION",
    "CameraRecord",
    "P_from_file",
    "guess_format",
    "read_bop",
    "read_cameras",
    "read_cameras_json",
    "read_colmap",
    "read_nerf",
    "read_opencv",
    "write_bop",
    "write_cameras",
    "write_cameras_json",
    "write_cameras_npz",
    "write_colmap",
    "write_nerf",
    "write_opencv",
]
