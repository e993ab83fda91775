"""Build ``terrain.blend``: a height-map terrain mesh lit by a low sun, and a camera looking across it.

The height map is ``warpcam.terrain.lunar_heightmap(size, seed=seed)`` (fractal noise and craters, heights
in grid-pixel units) when ``warpcam`` is importable (the ``bpy`` module), else :func:`fractal_heightmap`
(NumPy only, so the script also runs in Debian's Blender binary); the scene property
``warpcam_heightmap_source`` says which. Vertex ``j · size + i`` is at
``((i − (size − 1)/2) · spacing, (j − (size − 1)/2) · spacing, h[j, i] · spacing)``: rows of ``h`` run along
+y, columns along +x, and heights scale with the grid spacing so crater shapes keep their proportions.
The mesh is written with ``foreach_set`` (quads, one per grid cell). The sun shines from azimuth
``--sun-azimuth`` (degrees from +x towards +y) at ``--sun-elevation`` degrees; the camera stands above the
−y edge and looks across the terrain towards +y, slightly down.

Usage: ``python scenes/terrain.py [--out scenes/terrain.blend] [--size 128] [--seed 0] [--spacing 1.0]``
(``bpy`` module), or ``blender -b --python-exit-code 1 -P scenes/terrain.py -- --out ...``.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import bpy
import numpy as np
from mathutils import Vector

sys.path.insert(0, str(Path(__file__).resolve().parent))  # _common beside this script, inside Blender too

from _common import blend_parser, material, save_blend, script_argv


def fractal_heightmap(size: int, seed: int = 0, beta: float = 3.2, relief: float = 0.05) -> np.ndarray:
    """(size, size) periodic 1/f^β noise, zero mean, standard deviation ``relief · size`` (grid-pixel units)."""
    rng = np.random.default_rng(seed)
    f = np.fft.fftfreq(size)
    fr = np.hypot(*np.meshgrid(f, f, indexing="ij"))
    fr[0, 0] = np.inf
    spectrum = (rng.normal(size=(size, size)) + 1j * rng.normal(size=(size, size))) * fr ** (-beta / 2)
    h = np.fft.ifft2(spectrum).real
    return (h - h.mean()) / h.std() * relief * size


def heightmap(size: int, seed: int = 0) -> tuple[np.ndarray, str]:
    """The height map and its source, ``"lunar"`` (warpcam) or ``"fractal"`` (the built-in fallback)."""
    try:
        from warpcam.terrain import lunar_heightmap
    except ImportError:
        return fractal_heightmap(size, seed), "fractal"
    return lunar_heightmap(size, seed=seed), "lunar"


def grid_mesh(name: str, h: np.ndarray, spacing: float = 1.0):
    """A mesh of (n, n) heights ``h`` (see the module docstring for the layout), built with ``foreach_set``."""
    n = h.shape[0]
    if h.shape != (n, n) or n < 2:
        raise ValueError(f"height map must be square and at least 2 × 2, got shape {h.shape}")
    coords = (np.arange(n) - (n - 1) / 2) * spacing
    verts = np.empty((n, n, 3))
    verts[..., 0] = coords[None, :]
    verts[..., 1] = coords[:, None]
    verts[..., 2] = h * spacing
    idx = np.arange(n * n).reshape(n, n)
    quads = np.stack([idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]], axis=-1).reshape(-1, 4)
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(n * n)
    mesh.vertices.foreach_set("co", verts.astype(np.float32).ravel())
    mesh.loops.add(quads.size)
    mesh.loops.foreach_set("vertex_index", quads.astype(np.int32).ravel())
    mesh.polygons.add(len(quads))
    mesh.polygons.foreach_set("loop_start", np.arange(0, quads.size, 4, dtype=np.int32))
    if not bpy.types.MeshPolygon.bl_rna.properties["loop_total"].is_readonly:   # Blender < 4.0
        mesh.polygons.foreach_set("loop_total", np.full(len(quads), 4, dtype=np.int32))
    mesh.update(calc_edges=True)
    return mesh


def sun_direction(azimuth_deg: float, elevation_deg: float) -> Vector:
    """Unit vector from the ground towards the sun."""
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    return Vector((math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)))


def build(size: int = 128, seed: int = 0, spacing: float = 1.0, sun_azimuth: float = 200.0,
          sun_elevation: float = 8.0, lens_mm: float = 24.0, resolution=(1280, 720)):
    """Replace the open file's content with the terrain scene; returns (scene, camera object, height map)."""
    h, source = heightmap(size, seed)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene["warpcam_heightmap_source"] = source
    scene["warpcam_terrain"] = {"size": int(size), "seed": int(seed), "spacing": float(spacing)}
    terrain = bpy.data.objects.new("Terrain", grid_mesh("Terrain", h, spacing))
    terrain.data.materials.append(material("Regolith", colour=(0.35, 0.35, 0.33, 1.0)))
    scene.collection.objects.link(terrain)
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.data.energy = 3.0
    # a sun lamp shines along its local −Z: point −Z away from the sun
    sun.rotation_euler = (-sun_direction(sun_azimuth, sun_elevation)).to_track_quat("-Z", "Y").to_euler()
    scene.collection.objects.link(sun)
    half = (size - 1) / 2 * spacing
    top = float(h.max()) * spacing
    eye = Vector((0.0, -1.1 * half, top + 0.15 * half))
    target = Vector((0.0, 0.4 * half, float(np.median(h)) * spacing))
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.data.lens = lens_mm
    cam.data.clip_start, cam.data.clip_end = 0.01 * half, 10.0 * half
    cam.location = eye
    cam.rotation_euler = (target - eye).to_track_quat("-Z", "Y").to_euler()
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.resolution_x, scene.render.resolution_y = resolution
    bpy.context.view_layer.update()
    return scene, cam, h


def main(argv: list[str] | None = None) -> int:
    argv = script_argv(argv)
    parser = blend_parser(__file__, "terrain")
    parser.add_argument("--size", type=int, default=128, help="grid vertices per side (default 128)")
    parser.add_argument("--seed", type=int, default=0, help="height-map seed (default 0)")
    parser.add_argument("--spacing", type=float, default=1.0, help="grid spacing, scene units (default 1)")
    parser.add_argument("--sun-azimuth", type=float, default=200.0, help="degrees from +x towards +y")
    parser.add_argument("--sun-elevation", type=float, default=8.0, help="degrees above the horizon (default 8)")
    args = parser.parse_args(argv)
    if args.size < 8:
        parser.error(f"--size must be at least 8, got {args.size}")
    scene, _, _ = build(args.size, args.seed, args.spacing, args.sun_azimuth, args.sun_elevation)
    save_blend(args.out)
    print(f"{args.out}: {args.size}² vertices ({scene['warpcam_heightmap_source']} height map)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
