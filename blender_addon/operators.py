"""Operators: File › Export / Import › Camera matrices (.json). They read properties, call, and report."""

from __future__ import annotations

import getpass
import os
import tempfile
from pathlib import Path

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty
from bpy_extras.io_utils import ExportHelper, ImportHelper

from . import render_check, scene_io
from ._deps import camera, cameras_json

CAMERA_SETS = (
    ("ACTIVE", "Active", "The active object if it is a camera, else the scene camera"),
    ("SELECTED", "Selected", "Every selected camera"),
    ("ALL", "All", "Every camera in the scene"),
)
FRAME_SETS = (
    ("CURRENT", "Current frame", "Only the current frame"),
    ("RANGE", "Frame range", "Every frame of a range, each through the evaluated depsgraph"),
)


def cameras_to_export(context, which: str) -> list:
    """Camera objects of the scene for ``which`` in ``'ACTIVE' | 'SELECTED' | 'ALL'``, sorted by name."""
    view_layer = context.view_layer
    if which == "ACTIVE":
        active = view_layer.objects.active
        obj = active if active is not None and active.type == "CAMERA" else context.scene.camera
        objects = [] if obj is None else [obj]
    elif which == "SELECTED":
        objects = [o for o in view_layer.objects if o.type == "CAMERA" and o.select_get(view_layer=view_layer)]
    elif which == "ALL":
        objects = [o for o in context.scene.objects if o.type == "CAMERA"]
    else:
        raise ValueError(f"cameras must be one of {[c[0] for c in CAMERA_SETS]}, got {which!r}")
    if not objects:
        raise ValueError(f"no camera to export ({which.lower()})")
    return sorted(objects, key=lambda o: o.name)


def export_cameras(context, filepath, which="ACTIVE", frames=None, write_npz=False) -> tuple[list, list[Path]]:
    """Write the chosen cameras (over ``frames`` or at the current frame); returns the records and paths."""
    npz = npz_beside(filepath) if write_npz else None
    records = scene_io.records_from_scene(context, cameras_to_export(context, which), frames)
    paths = [cameras_json.write_cameras_json(filepath, records)]
    if npz is not None:
        paths.append(cameras_json.write_cameras_npz(npz, records))
    return records, paths


def npz_beside(filepath) -> Path:
    """The ``.npz`` written beside an exported JSON; ValueError where they would be one file."""
    if Path(filepath).suffix.lower() == ".npz":
        raise ValueError(f"{filepath}: the JSON and the .npz beside it would be one file; give the .json path")
    return Path(filepath).with_suffix(".npz")


def records_from_file(filepath, width=1920, height=1080, name="Camera") -> list:
    """Records of a ``warpcam.cameras/1`` JSON, or of a bare finite 3×4 P (``.txt``/``.npy``) of the given size."""
    path = Path(filepath)
    if path.suffix.lower() == ".json":
        return cameras_json.read_cameras_json(path)
    P = cameras_json.P_from_file(path)
    return [cameras_json.CameraRecord(camera.Camera.from_P(P, width, height, name))]


def import_cameras(context, filepath, width=1920, height=1080, name="Camera",
                   max_skew_px: float = scene_io.IMPORT_SKEW_PX) -> tuple[list, float, list[str]]:
    """Read, convert (everything checked first: a bad file leaves the scene untouched), then create/update.

    ``max_skew_px``: the largest pixel error accepted from dropping a K's skew (Blender has none).
    Returns the camera objects, the largest residual in pixels and notes for the user.
    """
    return scene_io.import_records(context.scene, records_from_file(filepath, width, height, name), max_skew_px)


class WARPCAM_OT_export_cameras(bpy.types.Operator, ExportHelper):  # noqa: N801  (Blender requires PREFIX_OT_name)
    """Export camera matrices K, R, C, P (warpcam.cameras/1 JSON)"""

    bl_idname = "warpcam.export_cameras"
    bl_label = "Export Camera Matrices"
    bl_options = {"REGISTER"}  # noqa: RUF012  (Blender reads a plain set)

    filename_ext = ".json"
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})
    cameras: EnumProperty(name="Cameras", items=CAMERA_SETS, default="ACTIVE")
    frames: EnumProperty(name="Frames", items=FRAME_SETS, default="CURRENT")
    use_scene_range: BoolProperty(name="Scene Range", description="Use the scene's frame range", default=True)
    frame_start: IntProperty(name="Start", default=1)
    frame_end: IntProperty(name="End", default=250)
    write_npz: BoolProperty(name="Also .npz", description="Write stacked NumPy arrays next to the JSON",
                            default=False)

    def execute(self, context):
        scene = context.scene
        frames = None
        if self.frames == "RANGE":
            start, end = ((scene.frame_start, scene.frame_end) if self.use_scene_range
                          else (self.frame_start, self.frame_end))
            if end < start:
                self.report({"ERROR"}, f"frame range {start}-{end} is empty")
                return {"CANCELLED"}
            frames = range(start, end + 1)
        try:
            records, paths = export_cameras(context, self.filepath, self.cameras, frames, self.write_npz)
        except (ValueError, OSError) as exc:
            self.report({"ERROR"}, f"warpcam export failed: {exc}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"Exported {len(records)} camera matrices to {', '.join(map(str, paths))}")
        return {"FINISHED"}


class WARPCAM_OT_import_cameras(bpy.types.Operator, ImportHelper):  # noqa: N801  (Blender requires PREFIX_OT_name)
    """Import cameras from a warpcam.cameras/1 JSON or a bare 3×4 P (.txt, .npy)"""

    bl_idname = "warpcam.import_cameras"
    bl_label = "Import Camera Matrices"
    bl_options = {"REGISTER", "UNDO"}  # noqa: RUF012  (Blender reads a plain set)

    filename_ext = ".json"
    filter_glob: StringProperty(default="*.json;*.txt;*.npy", options={"HIDDEN"})
    width: IntProperty(name="Width", description="Image width of a bare P (px)", default=1920, min=4, max=65536)
    height: IntProperty(name="Height", description="Image height of a bare P (px)", default=1080, min=4, max=65536)
    camera_name: StringProperty(name="Name", description="Camera name for a bare P", default="Camera")
    max_skew_px: FloatProperty(name="Max Skew Error (px)", description="Largest pixel error accepted from "
                               "dropping a camera's skew (Blender has none); more is refused",
                               default=scene_io.IMPORT_SKEW_PX, min=0.0)

    def execute(self, context):
        try:
            objects, residual, notes = import_cameras(context, self.filepath, self.width, self.height,
                                                      self.camera_name, self.max_skew_px)
        except (ValueError, TypeError, OSError) as exc:
            self.report({"ERROR"}, f"warpcam import failed, scene unchanged: {exc}")
            return {"CANCELLED"}
        for note in notes:
            self.report({"WARNING"}, note)
        level = {"WARNING"} if residual > scene_io.SKEW_NOISE_PX else {"INFO"}
        self.report(level, f"Imported {len(objects)} camera(s); largest residual {residual:.3g} px "
                           "(Blender has no skew)")
        return {"FINISHED"}


def compare_directory(cam_name: str, directory: str = "") -> Path:
    """``directory``, or a per-camera folder in the user's own folder of the system's temporary directory (not
    Blender's session one, which Blender deletes when it quits, report included)."""
    if directory:
        return Path(bpy.path.abspath(directory))
    try:
        user = getpass.getuser()
    except (KeyError, OSError, ImportError):  # no login name (a container's uid without a passwd entry)
        user = str(os.getuid()) if hasattr(os, "getuid") else "user"
    user = bpy.path.clean_name(user)
    return Path(tempfile.gettempdir()) / f"warpcam_compare-{user}" / bpy.path.clean_name(cam_name)


class WARPCAM_OT_compare_render(bpy.types.Operator):  # noqa: N801  (Blender requires PREFIX_OT_name)
    """Render the camera with Cycles (1 sample, Position + Depth) and check warpcam's K, R, C against it"""

    bl_idname = "warpcam.compare_render"
    bl_label = "Check Camera Against Render"
    bl_options = {"REGISTER"}  # noqa: RUF012  (Blender reads a plain set)

    directory: StringProperty(name="Report Folder", subtype="DIR_PATH", default="",
                              description="Where report.json and the heat map go (empty: a temporary folder)")

    @classmethod
    def poll(cls, context):
        obj = context.object
        return (obj is not None and obj.type == "CAMERA") or context.scene.camera is not None

    def execute(self, context):
        obj = context.object if context.object is not None and context.object.type == "CAMERA" else context.scene.camera
        out = compare_directory(obj.name, self.directory)
        try:
            report = render_check.compare_camera(context, obj, out)
        except (ValueError, OSError, RuntimeError, ImportError) as exc:
            self.report({"ERROR"}, f"warpcam render check failed: {exc}")
            return {"CANCELLED"}
        self.report({"INFO"} if report["passed"] else {"WARNING"},
                    f"{obj.name}: {render_check.LAST_SUMMARY[obj.name]} (report in {out})")
        return {"FINISHED"}


def _menu_export(self, context):
    self.layout.operator(WARPCAM_OT_export_cameras.bl_idname, text="Camera matrices (.json)")


def _menu_import(self, context):
    self.layout.operator(WARPCAM_OT_import_cameras.bl_idname, text="Camera matrices (.json)")


CLASSES = (WARPCAM_OT_export_cameras, WARPCAM_OT_import_cameras, WARPCAM_OT_compare_render)


def registration(classes, menu_export, menu_import):
    """``(register, unregister)`` for operator ``classes`` with entries in File › Export and File › Import."""

    def register():
        for cls in classes:
            bpy.utils.register_class(cls)
        bpy.types.TOPBAR_MT_file_export.append(menu_export)
        bpy.types.TOPBAR_MT_file_import.append(menu_import)

    def unregister():
        bpy.types.TOPBAR_MT_file_import.remove(menu_import)
        bpy.types.TOPBAR_MT_file_export.remove(menu_export)
        for cls in reversed(classes):
            bpy.utils.unregister_class(cls)

    return register, unregister


register, unregister = registration(CLASSES, _menu_export, _menu_import)
