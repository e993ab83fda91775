"""Build ``orbit.blend``: a camera orbiting the origin over frames 1–120 (parent rotation + Track To).

The camera's own channels are not animated: its motion comes from its parent and a constraint, so an
exporter must read the evaluated depsgraph. The lens is keyframed too (a slow zoom).

Usage: ``python scenes/orbit.py [--out scenes/orbit.blend]`` or
``blender -b --python-exit-code 1 -P scenes/orbit.py -- --out ...``.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import bpy

sys.path.insert(0, str(Path(__file__).resolve().parent))  # _common beside this script, inside Blender too

from _common import build_and_save


def build(frames: int = 120, radius: float = 10.0, height: float = 4.0):
    """Replace the open file's content with the orbit scene; returns (scene, camera object)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, frames
    target = bpy.data.objects.new("Target", None)
    scene.collection.objects.link(target)
    pivot = bpy.data.objects.new("Pivot", None)
    scene.collection.objects.link(pivot)
    for frame, angle in ((1, 0.0), (frames, 2 * math.pi)):
        pivot.rotation_euler = (0.0, 0.0, angle)
        pivot.keyframe_insert("rotation_euler", frame=frame)
    cam = bpy.data.objects.new("OrbitCam", bpy.data.cameras.new("OrbitCam"))
    scene.collection.objects.link(cam)
    cam.parent = pivot
    cam.location = (0.0, -radius, height)
    track = cam.constraints.new("TRACK_TO")
    track.target, track.track_axis, track.up_axis = target, "TRACK_NEGATIVE_Z", "UP_Y"
    for frame, lens in ((1, 28.0), (frames, 70.0)):
        cam.data.lens = lens
        cam.data.keyframe_insert("lens", frame=frame)
    scene.camera = cam
    scene.render.resolution_x, scene.render.resolution_y = 960, 540
    scene.frame_set(1)
    return scene, cam


def main(argv: list[str] | None = None) -> int:
    return build_and_save(__file__, "orbit", build, argv)


if __name__ == "__main__":
    sys.exit(main())
