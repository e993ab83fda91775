"""Draw a picture of the add-on's camera panel for the README (Blender's UI cannot be drawn headless).

The text is exactly what the panel shows (``blender_addon.panel.panel_items``) for a camera of
``scenes/orbit.py``-like settings: 35 mm lens, VERTICAL fit, portrait 1080 × 1350, shift, pixel aspect.

    python scenes/panel_preview.py [--out docs/img/panel.png]      (needs the bpy module)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import bpy

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from blender_addon import panel, scene_io  # noqa: E402


def preview_camera():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    data = bpy.data.cameras.new("Camera")
    data.lens, data.sensor_fit, data.sensor_height = 35.0, "VERTICAL", 24.0
    data.shift_x, data.shift_y = 0.05, -0.03
    obj = bpy.data.objects.new("Camera", data)
    scene.collection.objects.link(obj)
    obj.location = (7.4, -6.5, 5.3)
    obj.rotation_euler = (1.1093, 0.0, 0.8149)
    scene.render.resolution_x, scene.render.resolution_y = 1080, 1350
    scene.render.pixel_aspect_x, scene.render.pixel_aspect_y = 1.0, 1.1
    scene.camera = obj
    bpy.context.view_layer.update()  # matrix_world follows location/rotation only after an update
    return scene_io.camera_from_bpy(scene, obj)


def draw(items, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    line_h = 0.32
    height = line_h * (len(items) + 4)
    fig = plt.figure(figsize=(6.4, height), dpi=110, facecolor="#303030")
    ax = fig.add_axes([0, 0, 1, 1])
    ax.set_axis_off()
    ax.set_xlim(0, 6.4)
    ax.set_ylim(height, 0)
    ax.add_patch(plt.Rectangle((0.1, 0.1), 6.2, line_h * 1.2, color="#3d3d3d"))
    ax.text(0.25, 0.1 + line_h * 0.6, "▾  warpcam Camera Matrix", color="#e6e6e6", va="center", fontsize=10)
    y = 0.2 + line_h * 1.6
    for kind, text in items:
        if kind == "box":
            ax.add_patch(plt.Rectangle((0.25, y - line_h * 0.5), 5.9, line_h, color="#262626"))
            ax.text(0.35, y, text, color="#e6e6e6", va="center", fontsize=9, weight="bold")
        elif kind == "row":
            ax.add_patch(plt.Rectangle((0.25, y - line_h * 0.5), 5.9, line_h, color="#262626"))
            ax.text(0.35, y, text, color="#cfcfcf", va="center", fontsize=8.5, family="monospace")
        else:
            ax.text(0.3, y, text, color="#e6e6e6", va="center", fontsize=9)
        y += line_h
    for x0, label in ((0.3, "⇪  Export…"), (3.25, "⇩  Import…")):
        ax.add_patch(plt.Rectangle((x0, y - line_h * 0.45), 2.85, line_h * 0.9, color="#545454"))
        ax.text(x0 + 1.42, y, label, color="#f0f0f0", va="center", ha="center", fontsize=9)
    y += line_h * 1.1
    ax.add_patch(plt.Rectangle((0.3, y - line_h * 0.45), 5.8, line_h * 0.9, color="#545454"))
    ax.text(3.2, y, "Check against Cycles render", color="#f0f0f0", va="center", ha="center", fontsize=9)
    fig.savefig(out, facecolor=fig.get_facecolor())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "img" / "panel.png")
    args = ap.parse_args()
    draw(panel.panel_items(preview_camera()), args.out)
    print("wrote", args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
