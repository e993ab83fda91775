"""Readers and writers: camera files. No math is hidden here; no bpy, no Warp."""

from .cameras_json import (
    CAMERAS_FORMAT,
    PIXEL_CONVENTION,
    CameraRecord,
    P_from_file,
    read_cameras_json,
    write_cameras_json,
    write_cameras_npz,
)

__all__ = [
    "CAMERAS_FORMAT",
    "PIXEL_CONVENTION",
    "CameraRecord",
    "P_from_file",
    "read_cameras_json",
    "write_cameras_json",
    "write_cameras_npz",
]
