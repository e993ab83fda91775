"""Shared by the scene scripts (which run with the bpy module or inside a Blender binary via ``-P``)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path


def script_argv(argv: list[str] | None) -> list[str]:
    """The script's own arguments: after ``--`` inside Blender (``blender -b -P X.py -- ...``), else argv[1:]."""
    if argv is not None:
        return argv
    return sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]


def blend_parser(script: str, what: str) -> argparse.ArgumentParser:
    """The scene script's parser, with ``--out`` defaulting to ``<script name>.blend`` beside the script."""
    parser = argparse.ArgumentParser(description=f"build the {what} scene")
    parser.add_argument("--out", type=Path, default=Path(script).with_suffix(".blend"))
    return parser


def save_blend(out: Path) -> None:
    """Save the current file as ``out`` (needs bpy: inside Blender or with the bpy module)."""
    import bpy

    bpy.ops.wm.save_as_mainfile(filepath=str(Path(out).resolve()))


def build_and_save(script: str, what: str, build, argv: list[str] | None = None) -> int:
    """``main`` of a scene script without options of its own: parse ``--out``, build, save, print the path."""
    args = blend_parser(script, what).parse_args(script_argv(argv))
    build()
    save_blend(args.out)
    print(args.out)
    return 0


def material(name: str, *, colour=(0.8, 0.8, 0.8, 1.0), emission: float | None = None):
    """A new material: Principled BSDF of ``colour``, or, with ``emission``, an emission shader of that strength."""
    import bpy

    mat = bpy.data.materials.new(name)
    if mat.node_tree is None:                      # Blender < 5.0: nodes are opt-in
        mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    if emission is None:
        nodes["Principled BSDF"].inputs["Base Color"].default_value = colour
        return mat
    for node in list(nodes):
        if node.type != "OUTPUT_MATERIAL":
            nodes.remove(node)
    emit = nodes.new("ShaderNodeEmission")
    emit.inputs["Strength"].default_value = emission
    links.new(emit.outputs["Emission"], nodes["Material Output"].inputs["Surface"])
    return mat


def uv_sphere_mesh(name: str, radius: float, segments: int, rings: int):
    """A mesh datablock of :func:`uv_sphere`."""
    import bpy

    verts, faces = uv_sphere(radius, segments, rings)
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts, [], faces)
    return mesh


def uv_sphere(radius: float, segments: int, rings: int) -> tuple[list, list]:
    """Vertices and faces of a UV sphere (poles on ±z): triangle fans at the poles, quads between."""
    verts = [(0.0, 0.0, radius)]
    for r in range(1, rings):
        t = math.pi * r / rings
        verts += [(radius * math.sin(t) * math.cos(2 * math.pi * s / segments),
                   radius * math.sin(t) * math.sin(2 * math.pi * s / segments), radius * math.cos(t))
                  for s in range(segments)]
    verts.append((0.0, 0.0, -radius))
    faces = [(0, 1 + (s + 1) % segments, 1 + s) for s in range(segments)]
    for r in range(rings - 2):
        a, b = 1 + r * segments, 1 + (r + 1) * segments
        faces += [(a + s, a + (s + 1) % segments, b + (s + 1) % segments, b + s) for s in range(segments)]
    last = len(verts) - 1
    base = 1 + (rings - 2) * segments
    faces += [(base + s, base + (s + 1) % segments, last) for s in range(segments)]
    return verts, faces
