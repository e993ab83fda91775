"""Blender scene ↔ :class:`BlenderCameraParams`: the only place that reads or writes camera settings in bpy.

The conversion to K, R, C is not done here; it is ``warpcam.geometry.blender`` (pure NumPy).
"""

from __future__ import annotations

import dataclasses

import bpy
import numpy as np
from mathutils import Matrix

from ._deps import blender, cameras_json

#: Camera-data properties keyframed when an import carries several frames of one camera.
ANIMATED_DATA_PATHS = ("lens", "shift_x", "shift_y", "ortho_scale", "clip_start", "clip_end",
                       "sensor_width", "sensor_height")
#: The object property that holds its rotation, by ``Object.rotation_mode`` (Euler orders: rotation_euler).
ROTATION_PATHS = {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}
#: Largest pixel error between an imported camera as Blender evaluates it and the file's, over the image, that
#: is Blender's float32 storage (measured: below 1e-3 px); more is reported (constraints, drivers, animation).
IMPORT_CHECK_PX = 0.01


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
        crop_border=((render.border_min_x, render.border_max_x, render.border_min_y, render.border_max_y)
                     if render.use_border and render.use_crop_to_border else None),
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
    if params.crop_border is not None:
        render.use_border = render.use_crop_to_border = True
        (render.border_min_x, render.border_max_x, render.border_min_y,
         render.border_max_y) = params.crop_border
    else:  # the whole frame is the image (a render region without the crop may stay)
        render.use_crop_to_border = False
    previous = cam_obj.rotation_euler.copy(), cam_obj.rotation_quaternion.copy()
    cam_obj.matrix_world = Matrix(params.matrix_world.tolist())  # into the object's own rotation mode
    if cam_obj.rotation_mode not in ROTATION_PATHS:
        cam_obj.rotation_euler.make_compatible(previous[0])  # keys of one camera interpolate the short way
    elif cam_obj.rotation_mode == "QUATERNION" and cam_obj.rotation_quaternion.dot(previous[1]) < 0:
        cam_obj.rotation_quaternion.negate()
    if frame is not None:
        cam_obj.keyframe_insert("location", frame=frame)
        cam_obj.keyframe_insert(ROTATION_PATHS.get(cam_obj.rotation_mode, "rotation_euler"), frame=frame)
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
                params = evaluated_params(context, scene, obj, depsgraph)
                cam = blender.camera_from_blender(params, obj.name)
                records.append(cameras_json.CameraRecord(cam, scene.frame_current, params))
    finally:
        if frames is not None:
            scene.frame_set(start[0], subframe=start[1])
    return records


def evaluated_params(context, scene, obj, depsgraph) -> blender.BlenderCameraParams:
    """:func:`params_from_bpy` of ``obj`` as Blender evaluates it at the current frame.

    A camera the view layer does not evaluate (disabled in viewports, in an excluded collection) has no
    evaluated pose of its own: its ``matrix_world`` is stale or the identity. Blender always evaluates the
    scene camera, so such a camera is made the scene camera and the current frame is evaluated again (as a
    render would: animated values not keyed are reset to their keys) while it is read, then the scene camera
    is put back.

    Raises
    ------
    ValueError
        Not a camera, settings K cannot express (:func:`params_from_bpy`), or a camera Blender still does not
        evaluate.
    """
    ev = obj.evaluated_get(depsgraph)
    if ev.is_evaluated or getattr(obj, "type", None) != "CAMERA":
        return params_from_bpy(scene, ev)
    keep = scene.camera
    try:
        scene.camera = obj
        scene.frame_set(scene.frame_current, subframe=scene.frame_subframe)  # its animation, parents, data
        ev = obj.evaluated_get(context.evaluated_depsgraph_get())
        if not ev.is_evaluated:
            raise ValueError(f"camera {obj.name!r} is not evaluated by Blender (disabled in viewports or in an "
                             "excluded collection): its pose is unknown; enable it")
        return params_from_bpy(scene, ev)
    finally:
        scene.camera = keep
        context.evaluated_depsgraph_get()


def whole_frame(record):
    """``record`` (exported from Blender) for the whole frame: without its render region's crop, if any."""
    if record.blender is None or record.blender.crop_border is None:
        return record
    params = dataclasses.replace(record.blender, crop_border=None)
    return cameras_json.CameraRecord(blender.camera_from_blender(params, record.camera.name), record.frame, params)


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

    A name with several frames is keyframed at each; a single entry is set without keys, unless the camera is
    already animated (then keyed, at the current frame for an entry without one). Objects are matched by name
    (a non-camera object of that name is left alone and a new camera made). Each camera is then evaluated as
    Blender does and compared with the file's (notes where they differ).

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
    render_keys = {_render_key(p) for _, _, p in plan}
    notes = []
    if len(render_keys) > 1:
        notes.append(f"cameras need {len(render_keys)} different render resolutions / pixel aspects / crops; "
                     "Blender has one per scene, the last camera's is set")
    objects, applied = [], []
    for name, items in groups.items():
        obj = bpy.data.objects.get(name)
        if obj is None or obj.type != "CAMERA":
            obj = bpy.data.objects.new(name, bpy.data.cameras.new(name))
            scene.collection.objects.link(obj)
        # several frames are keyed at theirs; a camera already animated is keyed (at the current frame for a
        # record without one), else its keys would undo the import when the frame is evaluated
        animated = _animated(obj)
        for frame, params in items:
            if frame is not None and (len(items) > 1 or animated):
                at = frame
            else:
                at = scene.frame_current if animated else None
            params_to_bpy(params, scene, obj, at)
            applied.append((obj, at, params))
        objects.append(obj)
    if scene.camera is None and objects:
        scene.camera = objects[0]
    scene.frame_set(scene.frame_current)
    notes += _check_applied(bpy.context, scene, applied)
    return objects, notes


def _render_key(p) -> tuple:
    """The render settings a scene holds once, whatever its cameras."""
    return (p.resolution_x, p.resolution_y, p.resolution_percentage, p.pixel_aspect_x, p.pixel_aspect_y,
            p.crop_border)


def _animated(obj) -> bool:
    """Whether the camera object or its data has an action or drivers (keys that re-evaluate on frame_set)."""
    return any(ad is not None and (ad.action is not None or len(ad.drivers) > 0)
               for ad in (obj.animation_data, obj.data.animation_data))


def _check_applied(context, scene, applied) -> list[str]:
    """Notes for the imported cameras that Blender does not evaluate to what was written (a constraint, a
    driver, a parent's motion...): the largest pixel error over the image, at depths 1 to 100 in front,
    between the evaluated camera and the file's (more than :data:`IMPORT_CHECK_PX`)."""
    notes = []
    start = (scene.frame_current, scene.frame_subframe)
    last_unkeyed = {obj.name: (obj, frame, params) for obj, frame, params in applied if frame is None}
    checks = [a for a in applied if a[1] is not None] + list(last_unkeyed.values())  # what the scene holds
    try:
        for obj, frame, params in checks:
            at = start[0] if frame is None else frame  # an unkeyed camera: as the scene's current frame shows it
            if at != scene.frame_current:
                scene.frame_set(at)
            held = evaluated_params(context, scene, obj, context.evaluated_depsgraph_get())
            if _render_key(held) != _render_key(params):
                continue  # the scene's one render setting is another camera's: said by apply_import's note
            want, got = blender.camera_from_blender(params), blender.camera_from_blender(held)
            err = blender.pixel_error_px(want, got)
            if err > IMPORT_CHECK_PX:
                at = "" if frame is None else f" at frame {frame}"
                notes.append(f"camera {obj.name!r}{at}: Blender evaluates it {err:.3g} px off the imported camera "
                             "(constraints, drivers, a parent or other animation on it override the import)")
    finally:
        if scene.frame_current != start[0] or scene.frame_subframe != start[1]:
            scene.frame_set(start[0], subframe=start[1])
    return notes
