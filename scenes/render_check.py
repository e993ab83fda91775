"""Build ``render_check.blend``: geometry at many depths for the dense render check, plus emissive markers.

A ground plane, a cube, a cylinder and a UV sphere lit by a sun (the dense check needs surfaces, not
lighting), and small emissive spheres ("stars"/landmarks) above the horizon against the black world, each
carrying the ``warpcam_marker_radius`` custom property the render check looks for. The camera renders
160 × 120 px so a Cycles check takes a fraction of a second.

Usage: ``python scenes/render_check.py [--out scenes/render_check.blend] [--no-markers]`` (``bpy`` module),
or ``blender -b --python-exit-code 1 -P scenes/render_check.py -- --out ...``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import bpy

sys.path.insert(0, str(Path(__file__).resolve().parent))  # _common beside this script, inside Blender too

from _common import blend_parser, material, save_blend, script_argv, uv_sphere_mesh

MARKER_RADIUS_PROP = "warpcam_marker_radius"  # blender_addon.render_check.MARKER_RADIUS_PROP
#: Marker sphere centers and radius (world units): 0.3 units at 13–20 units is a 2–3 px radius at 160 px.
MARKERS = ((-3.0, 4.0, 5.0), (0.0, 6.0, 6.3), (2.5, 3.0, 4.2), (4.5, 9.0, 5.6), (-2.0, 11.0, 5.8))
MARKER_RADIUS = 0.3


def _add(obj, scene, mat=None):
    scene.collection.objects.link(obj)
    if mat is not None:
        obj.data.materials.append(mat)
    return obj


def _mesh(name, verts, faces):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts, [], faces)
    return bpy.data.objects.new(name, mesh)


def _uv_sphere(name, radius, segments=48, rings=24):
    return bpy.data.objects.new(name, uv_sphere_mesh(name, radius, segments, rings))


def _box(name, size):
    h = size / 2
    verts = [(x, y, z) for x in (-h, h) for y in (-h, h) for z in (-h, h)]
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return _mesh(name, verts, faces)


def build(markers: bool = True, resolution=(160, 120), marker_radius: float = MARKER_RADIUS, marker_segments: int = 48,
          room: float | None = None):
    """Replace the open file's content with the render-check scene; returns (scene, camera object).

    ``room``: also enclose everything in a box of this half-size (world units), so a camera anywhere inside,
    looking anywhere, sees geometry in every pixel (for cameras built from arbitrary K, R, C).
    """
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    grey = material("Grey")
    _add(_mesh("Ground", [(-30, -30, 0), (30, -30, 0), (30, 30, 0), (-30, 30, 0)], [(0, 1, 2, 3)]), scene, grey)
    cube = _add(_box("Cube", 2.0), scene, material("Red", colour=(0.8, 0.1, 0.1, 1.0)))
    cube.location, cube.rotation_euler = (2.0, 2.0, 1.0), (0.0, 0.0, 0.5)
    ball = _add(_uv_sphere("Ball", 1.5), scene, material("Blue", colour=(0.1, 0.2, 0.8, 1.0)))
    ball.location = (-2.0, 3.0, 1.5)
    tower = _add(_box("Tower", 1.0), scene, grey)
    tower.location, tower.scale = (0.5, 8.0, 2.0), (1.0, 1.0, 4.0)
    if room is not None:
        _add(_box("Room", 2.0 * room), scene, grey)
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.rotation_euler = (0.6, 0.2, 0.0)
    scene.collection.objects.link(sun)
    if markers:
        glow = material("Marker", emission=20.0)   # 10× the sunlit ground: the brightest things in view
        for k, center in enumerate(MARKERS):
            star = _add(_uv_sphere(f"Marker.{k:03d}", marker_radius, marker_segments, marker_segments // 2), scene,
                        glow)
            star.location = center
            star[MARKER_RADIUS_PROP] = marker_radius
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.location, cam.rotation_euler = (0.5, -9.0, 4.0), (1.35, 0.0, 0.05)
    cam.data.lens = 30.0
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.resolution_x, scene.render.resolution_y = resolution
    bpy.context.view_layer.update()
    return scene, cam


def main(argv: list[str] | None = None) -> int:
    argv = script_argv(argv)
    parser = blend_parser(__file__, "render-check")
    parser.add_argument("--no-markers", action="store_true", help="leave out the emissive marker spheres")
    args = parser.parse_args(argv)
    build(markers=not args.no_markers)
    save_blend(args.out)
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
