"""Build ``checkerboard.blend``: a 1 m checkerboard on the ground, a sun, and a camera looking at it.

Usage: ``python scenes/checkerboard.py [--out scenes/checkerboard.blend]`` (needs the ``bpy`` module),
or ``blender -b --python-exit-code 1 -P scenes/checkerboard.py -- --out ...``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import bpy

sys.path.insert(0, str(Path(__file__).resolve().parent))  # _common beside this script, inside Blender too

from _common import build_and_save


def build(squares: int = 8, square_m: float = 1.0):
    """Replace the open file's content with the checkerboard scene; returns (scene, camera object)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    size = squares * square_m
    mesh = bpy.data.meshes.new("Board")
    h = size / 2
    mesh.from_pydata([(-h, -h, 0), (h, -h, 0), (h, h, 0), (-h, h, 0)], [], [(0, 1, 2, 3)])
    mesh.uv_layers.new(name="UVMap")
    board = bpy.data.objects.new("Board", mesh)
    scene.collection.objects.link(board)
    mat = bpy.data.materials.new("Checker")           # Blender ≥ 5.0 materials always have a node tree
    if mat.node_tree is None:
        mat.use_nodes = True                              # Blender 4.x
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    checker = nodes.new("ShaderNodeTexChecker")
    checker.inputs["Scale"].default_value = squares
    checker.inputs["Color1"].default_value = (1.0, 1.0, 1.0, 1.0)
    checker.inputs["Color2"].default_value = (0.0, 0.0, 0.0, 1.0)
    links.new(checker.outputs["Color"], nodes["Principled BSDF"].inputs["Base Color"])
    mesh.materials.append(mat)
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.rotation_euler = (0.6, 0.2, 0.0)
    scene.collection.objects.link(sun)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.location, cam.rotation_euler = (0.0, -9.0, 6.0), (0.98, 0.0, 0.0)
    cam.data.lens = 35.0
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.resolution_x, scene.render.resolution_y = 1280, 720
    bpy.context.view_layer.update()
    return scene, cam


def main(argv: list[str] | None = None) -> int:
    return build_and_save(__file__, "checkerboard", build, argv)


if __name__ == "__main__":
    sys.exit(main())
