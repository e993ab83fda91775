"""Properties › Camera data › warpcam: the live K, R, C, P, FOV and principal point of the camera."""

from __future__ import annotations

import bpy

from . import render_check, scene_io
from ._deps import camera


def format_rows(M, precision: int = 6) -> list[str]:
    """One string per row of a 1-D or 2-D array, fixed width, for panel labels."""
    rows = [M] if getattr(M, "ndim", 2) == 1 else M
    return ["  ".join(f"{x: .{precision}g}".rjust(precision + 7) for x in row) for row in rows]


def panel_items(cam) -> list[tuple[str, str]]:
    """What the panel shows for a camera, as (kind, text) pairs: kind is "label", "box" (a box's title) or
    "row" (a line in the last box). Pure, so a picture of the panel can be drawn outside Blender's UI."""
    items = [("label", f"{cam.width} × {cam.height} px, pixel centers at +0.5")]
    for title, M in (("K", cam.K), ("R (world → camera)", cam.R), ("C (center)", cam.C), ("P", cam.P)):
        items.append(("box", title))
        items += [("row", row) for row in format_rows(M)]
    cx, cy = cam.K[0, 2], cam.K[1, 2]
    items.append(("label", f"principal point ({cx:.4f}, {cy:.4f}) px"))
    if isinstance(cam, camera.Camera):
        fov = cam.fov_deg
        items.append(("label", f"FOV h {fov.horizontal:.4f}°  v {fov.vertical:.4f}°  d {fov.diagonal:.4f}°"))
    else:
        items.append(("label", f"orthographic: {cam.K[0, 0]:.6g} px per unit (x), {cam.K[1, 1]:.6g} (y)"))
    return items


class WARPCAM_PT_camera_matrices(bpy.types.Panel):  # noqa: N801  (Blender requires PREFIX_OT_name)
    """warpcam camera matrices of the active camera (pixel origin top-left, centers at +0.5)"""

    bl_label = "warpcam Camera Matrix"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "data"
    bl_options = {"DEFAULT_CLOSED"}  # noqa: RUF012  (Blender reads a plain set)

    @classmethod
    def poll(cls, context):
        obj = context.object
        return obj is not None and obj.type == "CAMERA"

    def draw(self, context):
        layout = self.layout
        try:
            cam = scene_io.camera_from_bpy(context.scene, context.object)
        except ValueError as exc:
            layout.label(text=str(exc), icon="ERROR")
            return
        box = None
        for kind, text in panel_items(cam):
            if kind == "box":
                box = layout.box()
                box.label(text=text)
            elif kind == "row":
                box.label(text=text)
            else:
                layout.label(text=text)
        row = layout.row()
        row.operator("warpcam.export_cameras", text="Export…", icon="EXPORT")
        row.operator("warpcam.import_cameras", text="Import…", icon="IMPORT")
        box = layout.box()
        box.operator("warpcam.compare_render", text="Check against Cycles render", icon="RENDER_STILL")
        summary = render_check.LAST_SUMMARY.get(context.object.name)
        if summary is not None:
            box.label(text=summary, icon="CHECKMARK" if summary.endswith("PASS") else "ERROR")


def register():
    bpy.utils.register_class(WARPCAM_PT_camera_matrices)


def unregister():
    bpy.utils.unregister_class(WARPCAM_PT_camera_matrices)
