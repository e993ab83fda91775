"""Blender scene ↔ :class:`BlenderCameraParams`: the only place that reads or writes camera settings in bpy.

The conversion to K, R, C is not done here; it is ``warpcam.geometry.blender`` (pure NumPy).
"""

from __future__ import annotations

import bpy
import numpy as np
from mathutils import Matrix

from ._deps import blender, cameras_json

#: Camera-data properties keyframed when an import carries several frames of one camera.
ANIMATED_DATA_PATHS = ("lens", "shift_x", "shift_y", "ortho_scale", "clip_start", "clip_end",
                       "sensor_width", "sensor_height")


def params_from_bpy(scene, cam_obj) -> blender.BlenderCameraParams:
    """Read a camera object and its scene's render settings.

    Parameters
    ----------
    scene : bpy.types.Scene
        Supplies resolution, percentage and pixel aspect.
    cam_obj : bpy.types.Object
        A camera object, original or evaluated (``obj.evaluated_get(depsgraph)`` for animated values).

    Raises
    ------
    ValueError
        Not a camera, or a panoramic camera, or settings Blender allows but K cannot express.
    """
    if getattr(cam_obj, "type", None) != "CAMERA":
        raise ValueError(f"{getattr(cam_obj, 'name', cam_obj)!r} is not a camera object")
    cam, render = cam_obj.data, scene.render
    return blender.BlenderCameraParams(
        lens_mm=cam.lens,
        sensor_width_mm=cam.sensor_width,
        sensor_height_mm=cam.sensor_height,
        sensor_fit=cam.sensor_fit,
        shift_x=cam.shift_x,
        shift_y=cam.shift_y,
        resolution_x=render.resolution_x,
        resolution_y=render.resolution_y,
        resolution_percentage=render.resolution_percentage,
        pixel_aspect_x=render.pixel_aspect_x,
        pixel_aspect_y=render.pixel_aspect_y,
        type=cam.type,
        ortho_scale=cam.ortho_scale,
        clip_start=cam.clip_start,
        clip_end=cam.clip_end,
        matrix_world=np.array(cam_obj.matrix_world, dtype=np.float64),
    )


def camera_from_bpy(scene, cam_obj, name: str | None = None):
    """warpcam ``Camera`` / ``OrthographicCamera`` of a Blender camera object (see :func:`params_from_bpy`)."""
    return blender.camera_from_blender(params_from_bpy(scene, cam_obj), cam_obj.name if name is None else name)


def params_to_bpy(params, scene, cam_obj, frame: int | None = None) -> None:
    """Write parameters into a camera object and the scene's render settings.

    With ``frame``, the object's location/rotation and the camera data in :data:`ANIMATED_DATA_PATHS` are
    keyframed at that frame.
    """
    cam, render = cam_obj.data, scene.render
    cam.type = params.type
    cam.sensor_fit = params.sensor_fit
    cam.lens_unit = "MILLIMETERS"
    for attr, value in (("lens", params.lens_mm), ("sensor_width", params.sensor_width_mm),
                        ("sensor_height", params.sensor_height_mm), ("shift_x", params.shift_x),
                        ("shift_y", params.shift_y), ("ortho_scale", params.ortho_scale),
                        ("clip_start", params.clip_start), ("clip_end", params.clip_end)):
        setattr(cam, attr, value)
    render.resolution_x = params.resolution_x
    render.resolution_y = params.resolution_y
    render.resolution_percentage = params.resolution_percentage
    render.pixel_aspect_x = params.pixel_aspect_x
    render.pixel_aspect_y = params.pixel_aspect_y
    cam_obj.matrix_world = Matrix(params.matrix_world.tolist())
    if frame is not None:
        cam_obj.keyframe_insert("location", frame=frame)
        cam_obj.keyframe_insert("rotation_euler", frame=frame)
        for path in ANIMATED_DATA_PATHS:
            cam.keyframe_insert(path, frame=frame)


def records_from_scene(context, objects, frames=None) -> list:
    """:class:`~warpcam.io.cameras_json.CameraRecord` s of camera objects, at the current frame or over frames.

    Parameters
    ----------
    context : bpy.types.Context
        Supplies the scene and the evaluated depsgraph.
    objects : sequence of bpy.types.Object
        Camera objects.
    frames : iterable of int, optional
        Frames to evaluate (``scene.frame_set`` each, then the evaluated depsgraph is read); None reads
        the current state with ``frame = scene.frame_current``. The current frame is restored after.
    """
    scene = context.scene
    start = (scene.frame_current, scene.frame_subframe)
    records = []
    try:
        for frame in [None] if frames is None else frames:
            if frame is not None:
                scene.frame_set(frame)
            depsgraph = context.evaluated_depsgraph_get()
            for obj in objects:
                params = params_from_bpy(scene, obj.evaluated_get(depsgraph))
                cam = blender.camera_from_blender(params, obj.name)
                records.append(cameras_json.CameraRecord(cam, scene.frame_current, params))
    finally:
        if frames is not None:
            scene.frame_set(start[0], subframe=start[1])
    return records


def plan_import(records) -> tuple[list, float]:
    """Blender parameters for each record, computed before the scene is touched.

    Returns
    -------
    plan : list of (name, frame, BlenderCameraParams)
    max_residual_px : float
        Largest pixel error of the Blender cameras against the records' K (skew Blender cannot hold).

    Raises
    ------
    ValueError
        A camera Blender cannot represent (lens < 1 mm, pixel aspect beyond 200, ...).
    """
    plan, worst = [], 0.0
    for rec in records:
        if rec.blender is not None:
            params, residual = rec.blender, 0.0
        else:
            params, residual = blender.blender_from_camera(rec.camera)
        worst = max(worst, residual)
        plan.append((rec.camera.name or "Camera", rec.frame, params))
    return plan, worst


def apply_import(scene, plan) -> tuple[list, list[str]]:
    """Create or update camera objects from :func:`plan_import`'s plan.

    A name with several frames is keyframed at each; a single entry is set without keys. Objects are
    matched by name (a non-camera object of that name is left alone and a new camera made).

    Returns
    -------
    objects : list of bpy.types.Object
        The cameras created or updated, in first-seen order.
    notes : list of str
        Things the user should know (render settings differing between cameras: the scene's last wins).
    """
    groups: dict[str, list] = {}
    for name, frame, params in plan:
        groups.setdefault(name, []).append((frame, params))
    render_keys = {(p.resolution_x, p.resolution_y, p.resolution_percentage, p.pixel_aspect_x, p.pixel_aspect_y)
                   for _, _, p in plan}
    notes = []
    if len(render_keys) > 1:
        notes.append(f"cameras need {len(render_keys)} different render resolutions / pixel aspects; "
                     "Blender has one per scene, the last camera's is set")
    objects = []
    for name, items in groups.items():
        obj = bpy.data.objects.get(name)
        if obj is None or obj.type != "CAMERA":
            obj = bpy.data.objects.new(name, bpy.data.cameras.new(name))
            scene.collection.objects.link(obj)
        keyed = len(items) > 1
        for frame, params in items:
            params_to_bpy(params, scene, obj, frame if keyed and frame is not None else None)
        objects.append(obj)
    if scene.camera is None and objects:
        scene.camera = objects[0]
    scene.frame_set(scene.frame_current)
    return objects, notes
