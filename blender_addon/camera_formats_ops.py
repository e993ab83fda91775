"""Operators: File › Export / Import › COLMAP, NeRF transforms.json, OpenCV calibration, BOP scene_camera.json.

They read properties and call: the cameras come from :func:`scene_io.records_from_scene` (the same path as the
``warpcam.cameras/1`` export, over a frame range through the evaluated depsgraph), go out through
``warpcam.io.camera_formats.write_cameras`` and come back through ``read_cameras`` →
:func:`scene_io.plan_import` → :func:`scene_io.apply_import` (everything checked before the scene changes).
An animated camera exports one image entry per frame, its ``file_path`` (NeRF) or image name (COLMAP) being
the frame the render output pattern (``scene.render.filepath``, ``####``) would write.
"""

from __future__ import annotations

import importlib
import os
from pathlib import Path

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty
from bpy_extras.io_utils import ExportHelper, ImportHelper

from . import operators, scene_io
from ._deps import warpcam

camera_formats = importlib.import_module(warpcam.__name__ + ".io.camera_formats")

#: Enum item → (warpcam.io format, default file suffix, menu label).
FORMATS = {
    "COLMAP": ("colmap", "", "COLMAP model (text)"),
    "COLMAP_BIN": ("colmap-bin", "", "COLMAP model (binary)"),
    "NERF": ("nerf", ".json", "NeRF transforms.json"),
    "OPENCV": ("opencv", ".yml", "OpenCV calibration (.yml/.json)"),
    "BOP": ("bop", ".json", "BOP scene_camera.json"),
}
FORMAT_ITEMS = tuple((key, label, f"Cameras as {label}") for key, (_, _, label) in FORMATS.items())
DEFAULT_NAMES = {"NERF": "transforms.json", "BOP": "scene_camera.json", "OPENCV": "camera.yml"}


def render_file_paths(scene, records, relative_to, multiple_cameras: bool) -> list[str]:
    """The rendered image of each record: ``scene.render.frame_path(frame)``, relative to ``relative_to`` when
    both are absolute; with several cameras ``_<camera name>`` goes before the extension."""
    out = []
    for rec in records:
        frame = scene.frame_current if rec.frame is None else rec.frame
        path = bpy.path.abspath(scene.render.frame_path(frame=frame))
        if multiple_cameras:
            stem, ext = os.path.splitext(path)
            path = f"{stem}_{bpy.path.clean_name(rec.camera.name or 'camera')}{ext}"
        if os.path.isabs(path) and os.path.isabs(str(relative_to)):
            path = os.path.relpath(path, str(relative_to))
        out.append(Path(path).as_posix())
    return out


def export_camera_format(context, filepath, fmt: str, which="ACTIVE", frames=None) -> tuple[list, list[Path]]:
    """Write the chosen cameras (over ``frames`` or at the current frame) in ``fmt`` (a warpcam.io format).

    NeRF frames get ``file_path`` relative to the file; COLMAP images are named by the rendered file's name.
    """
    objects = operators.cameras_to_export(context, which)
    records = scene_io.records_from_scene(context, objects, frames)
    file_paths = None
    if fmt == "nerf":
        file_paths = render_file_paths(context.scene, records, Path(filepath).resolve().parent, len(objects) > 1)
    elif fmt in ("colmap", "colmap-bin"):
        file_paths = [Path(p).name for p in render_file_paths(context.scene, records, "", len(objects) > 1)]
    return records, camera_formats.write_cameras(filepath, records, fmt, file_paths=file_paths)


def import_camera_format(context, filepath, fmt: str | None = None,
                         max_skew_px: float = scene_io.IMPORT_SKEW_PX) -> tuple[list, float, list[str]]:
    """Read any camera file (``fmt`` None: guessed), check and plan everything, then create/update cameras.

    ``max_skew_px``: the largest pixel error accepted from dropping a K's skew (Blender has none).
    Returns the camera objects, the largest residual in pixels and notes for the user.
    """
    return scene_io.import_records(context.scene, camera_formats.read_cameras(filepath, fmt), max_skew_px)


def _frames(op, scene):
    if op.frames != "RANGE":
        return None
    start, end = (scene.frame_start, scene.frame_end) if op.use_scene_range else (op.frame_start, op.frame_end)
    if end < start:
        raise ValueError(f"frame range {start}-{end} is empty")
    return range(start, end + 1)


class WARPCAM_OT_export_camera_format(bpy.types.Operator, ExportHelper):  # noqa: N801  (Blender: PREFIX_OT_name)
    """Export cameras as a COLMAP model, NeRF transforms.json, OpenCV calibration or BOP scene_camera.json"""

    bl_idname = "warpcam.export_camera_format"
    bl_label = "Export Cameras"
    bl_options = {"REGISTER"}  # noqa: RUF012  (Blender reads a plain set)

    filename_ext = ""
    filter_glob: StringProperty(default="*.json;*.yml;*.yaml;*.txt;*.bin", options={"HIDDEN"})
    camera_format: EnumProperty(name="Format", items=FORMAT_ITEMS, default="COLMAP")
    cameras: EnumProperty(name="Cameras", items=operators.CAMERA_SETS, default="ACTIVE")
    frames: EnumProperty(name="Frames", items=operators.FRAME_SETS, default="CURRENT")
    use_scene_range: BoolProperty(name="Scene Range", description="Use the scene's frame range", default=True)
    frame_start: IntProperty(name="Start", default=1)
    frame_end: IntProperty(name="End", default=250)

    def invoke(self, context, event):
        if not self.filepath:
            self.filepath = DEFAULT_NAMES.get(self.camera_format, "sparse")
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        fmt, suffix, label = FORMATS[self.camera_format]
        path = Path(self.filepath)
        if suffix and not path.suffix:
            path = path.with_name(path.name + suffix)
        try:
            records, paths = export_camera_format(context, path, fmt, self.cameras, _frames(self, context.scene))
        except (ValueError, TypeError, OSError) as exc:
            self.report({"ERROR"}, f"warpcam export failed, nothing written: {exc}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"Exported {len(records)} camera(s) as {label} to {', '.join(map(str, paths))}")
        return {"FINISHED"}


class WARPCAM_OT_import_camera_format(bpy.types.Operator, ImportHelper):  # noqa: N801  (Blender: PREFIX_OT_name)
    """Import cameras from a COLMAP model (any of its files), NeRF transforms.json, OpenCV calibration or BOP
    scene_camera.json"""

    bl_idname = "warpcam.import_camera_format"
    bl_label = "Import Cameras"
    bl_options = {"REGISTER", "UNDO"}  # noqa: RUF012  (Blender reads a plain set)

    filter_glob: StringProperty(default="*.json;*.yml;*.yaml;*.txt;*.bin", options={"HIDDEN"})
    camera_format: EnumProperty(name="Format", items=FORMAT_ITEMS, default="COLMAP")
    guess: BoolProperty(name="Guess Format", description="Tell the format from the file's name and content",
                        default=True)
    max_skew_px: FloatProperty(name="Max Skew Error (px)", description="Largest pixel error accepted from "
                               "dropping a camera's skew (Blender has none); more is refused",
                               default=scene_io.IMPORT_SKEW_PX, min=0.0)

    def execute(self, context):
        fmt = None if self.guess else FORMATS[self.camera_format][0]
        try:
            objects, residual, notes = import_camera_format(context, self.filepath, fmt, self.max_skew_px)
        except (ValueError, TypeError, OSError) as exc:
            self.report({"ERROR"}, f"warpcam import failed, scene unchanged: {exc}")
            return {"CANCELLED"}
        for note in notes:
            self.report({"WARNING"}, note)
        self.report({"WARNING"} if residual > scene_io.SKEW_NOISE_PX else {"INFO"},
                    f"Imported {len(objects)} camera(s); largest residual {residual:.3g} px")
        return {"FINISHED"}


#: Import menu: (format item, label, guess) — a COLMAP directory is read binary first, as COLMAP does.
IMPORT_MENU = (("COLMAP", "COLMAP model (text or binary)", True), *((k, FORMATS[k][2], False)
                                                                   for k in ("NERF", "OPENCV", "BOP")))


def _menu_export(self, context):
    for key, (_, _, label) in FORMATS.items():
        self.layout.operator(WARPCAM_OT_export_camera_format.bl_idname, text=f"Cameras: {label}").camera_format = key


def _menu_import(self, context):
    for key, label, guess in IMPORT_MENU:
        op = self.layout.operator(WARPCAM_OT_import_camera_format.bl_idname, text=f"Cameras: {label}")
        op.camera_format, op.guess = key, guess


CLASSES = (WARPCAM_OT_export_camera_format, WARPCAM_OT_import_camera_format)


register, unregister = operators.registration(CLASSES, _menu_export, _menu_import)
