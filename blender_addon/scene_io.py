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
#: Largest pixel error from dropping K's skew (Blender has none) that an import accepts by default.
IMPORT_SKEW_PX = 0.01
#: A skew error below this is rounding from a decomposition (1e-13 px), not skew: no warning.
SKEW_NOISE_PX = 1e-9
#: The frames Blender can show (its MINAFRAME, MAXFRAME): keys beyond are never evaluated.
FRAME_RANGE = (-1048574, 1048574)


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
                try:
                    params = evaluated_params(context, scene, obj, depsgraph)
                    cam = blender.camera_from_blender(params, obj.name)
                except ValueError as exc:  # which camera and frame, in an export of many
                    raise ValueError(f"camera {obj.name!r} at frame {scene.frame_current}: {exc}") from exc
                records.append(cameras_json.CameraRecord(cam, scene.frame_current, params))
    finally:
        if frames is not None:
            scene.frame_set(start[0], subframe=start[1])
    return records


def evaluated_params(context, scene, obj, depsgraph) -> blender.BlenderCameraParams:
    """:func:`params_from_bpy` of ``obj`` as Blender evaluates it at the current frame.

    A camera the view layer does not evaluate (disabled in viewports, in an excluded collection) has no
    evaluated pose of its own: its ``matrix_world`` is stale or the identity, and frame changes do not reach
    its animation. Blender always evaluates the scene camera, so such a camera is made the scene camera, its
    animation — and that of every other object the view layer did not evaluate, its parents say — tagged for
    the current frame (``update_tag(refresh={'TIME'})``: their animated values are set from their keys, as a
    render would; the objects the view layer evaluates are not re-evaluated, so their unkeyed edits stay)
    while it is read, then the scene camera is put back.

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
        scene.camera = obj  # in the depsgraph now, with what it depends on (parents, constraint targets)
        for other in bpy.data.objects:  # the animation of those the view layer did not evaluate: at this frame
            if not other.evaluated_get(depsgraph).is_evaluated:
                other.update_tag(refresh={"OBJECT", "DATA", "TIME"})
                if other.data is not None:
                    other.data.update_tag(refresh={"TIME"})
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


def blender_name(name: str, reserve: int = 0) -> str:
    """``name`` as Blender stores an ID's name: at most 63 bytes of UTF-8 before Blender 5.0, 255 from 5.0 (cut
    at a character's boundary), so that a second import finds the camera the first one made; ``reserve``
    bytes are left free (for a suffix)."""
    limit = (255 if bpy.app.version >= (5, 0, 0) else 63) - reserve
    return name.encode("utf-8")[:limit].decode("utf-8", errors="ignore")


def import_names(records) -> tuple[list[str], list[str]]:
    """The camera object name of each record, and notes: records of one name are one camera over frames when
    their frames are distinct; otherwise (no frames, or a frame repeated: several cameras of one name, as
    unnamed cameras are) each is its own camera, ``<name>_<index in the file>``. Names are cut to Blender's
    length (:func:`blender_name`); a name then taken by another camera of the file (names alike up to the
    cut, a made name equal to a given one) ends in ``_<index>`` too, so no two cameras share an object."""
    given = [rec.camera.name or "Camera" for rec in records]
    keys: list[tuple] = [(name,) for name in given]  # one key per camera of the file: its records share it
    made = list(given)
    notes, split = [], []
    for name, idx in _groups(given).items():
        frames = [records[i].frame for i in idx]
        if len(idx) > 1 and (None in frames or len(set(frames)) < len(frames)):
            for i in idx:
                keys[i], made[i] = (name, i), f"{name}_{i:04d}"
            split.append((name, idx))
    out = [blender_name(n) for n in made]
    first: dict[tuple, int] = {}
    for i, k in enumerate(keys):
        first.setdefault(k, i)
    clashes = 0
    for _ in range(len(records) + 1):  # each pass settles at least one camera
        owner: dict[str, tuple] = {}
        order = sorted(range(len(keys)), key=lambda i: (len(keys[i]), i))  # names given in the file keep theirs
        clash = [i for i in order if owner.setdefault(out[i], keys[i]) != keys[i]]
        if not clash:
            break
        for i in clash:  # every record of the camera the same new name: its first record's index
            suffix = f"_{first[keys[i]]:04d}"
            out[i] = blender_name(out[i], reserve=len(suffix.encode())) + suffix
        clashes += len({keys[i] for i in clash})
    for name, idx in split:
        notes.append(f"{len(idx)} cameras named {name!r} without distinct frames: imported as {len(idx)} cameras "
                     f"{out[idx[0]]!r} … {out[idx[-1]]!r}")
    if clashes:
        notes.append(f"{clashes} camera names taken by another camera of the file (alike within Blender's name "
                     "length, or a made name): renamed with their index in the file")
    return out, notes


def _groups(names) -> dict[str, list[int]]:
    groups: dict[str, list[int]] = {}
    for i, name in enumerate(names):
        groups.setdefault(name, []).append(i)
    return groups


def plan_import(records, max_residual_px: float = IMPORT_SKEW_PX) -> tuple[list, float, list[str]]:
    """Blender parameters for each record, computed before the scene is touched.

    Parameters
    ----------
    records : sequence of CameraRecord
    max_residual_px : float
        Largest pixel error accepted from dropping a K's skew (Blender has none); more is refused.

    Returns
    -------
    plan : list of (name, frame, BlenderCameraParams)
        ``name``: the camera object's (:func:`import_names`).
    max_residual_px : float
        Largest pixel error of the Blender cameras against the records' K (skew Blender cannot hold).
    notes : list of str
        Cameras renamed apart (:func:`import_names`).

    Raises
    ------
    ValueError
        A camera Blender cannot represent (lens < 1 mm, pixel aspect beyond 200, a skew moving pixels by more
        than ``max_residual_px``, a frame beyond Blender's ±1,048,574, ...), naming the camera and frame.
    """
    names, notes = import_names(records)
    plan, worst = [], 0.0
    for rec, name in zip(records, names, strict=True):
        where = f"camera {rec.camera.name!r}" + ("" if rec.frame is None else f" at frame {rec.frame}")
        if rec.frame is not None and not FRAME_RANGE[0] <= rec.frame <= FRAME_RANGE[1]:
            raise ValueError(f"{where}: Blender's frames go from {FRAME_RANGE[0]} to {FRAME_RANGE[1]}")
        try:
            if rec.blender is not None:
                params, residual = rec.blender, 0.0
            else:
                params, residual = blender.blender_from_camera(rec.camera, max_residual_px=max_residual_px)
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from exc
        worst = max(worst, residual)
        plan.append((name, rec.frame, params))
    return plan, worst, notes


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


def import_records(scene, records, max_skew_px: float = IMPORT_SKEW_PX) -> tuple[list, float, list[str]]:
    """:func:`plan_import` (everything checked before the scene changes), then :func:`apply_import`: the camera
    objects, the largest skew residual in pixels and the notes of both."""
    plan, residual, notes = plan_import(records, max_skew_px)
    objects, applied = apply_import(scene, plan)
    return objects, residual, notes + applied


def _render_key(p) -> tuple:
    """The render settings a scene holds once, whatever its cameras."""
    return (p.resolution_x, p.resolution_y, p.resolution_percentage, p.pixel_aspect_x, p.pixel_aspect_y,
            p.crop_border)


def _float32_error_px(params, camera) -> float:
    """The pixel error of ``camera`` (of ``params``) from Blender's float32 storage of the camera's numbers and
    matrix_world: a telephoto of a wide image has far more than :data:`IMPORT_CHECK_PX` (0.46 px at f = 50 W,
    65536 px)."""
    f32 = {k: float(np.float32(v)) for k, v in dataclasses.asdict(params).items() if isinstance(v, float)}
    loc, rot, scale = Matrix(params.matrix_world.tolist()).decompose()  # mathutils: float32, as Blender stores
    mw = np.array(Matrix.LocRotScale(loc, rot.to_euler("XYZ"), scale), dtype=np.float64)
    stored = dataclasses.replace(params, **f32, matrix_world=mw)
    try:
        return blender.pixel_error_px(camera, blender.camera_from_blender(stored))
    except ValueError:  # float32 rounding of a nearly sheared matrix: no bound from it
        return 0.0


def _animated(obj) -> bool:
    """Whether the camera object or its data has an action or drivers (keys that re-evaluate on frame_set)."""
    return any(ad is not None and (ad.action is not None or len(ad.drivers) > 0)
               for ad in (obj.animation_data, obj.data.animation_data))


def _check_applied(context, scene, applied) -> list[str]:
    """Notes for the imported cameras that Blender does not evaluate to what was written (a constraint, a
    driver, a parent's motion...): the largest pixel error over the image, at depths 1 to 100 in front,
    between the evaluated camera and the file's (more than :data:`IMPORT_CHECK_PX`)."""
    notes = []
    if not applied:
        return notes
    start = (scene.frame_current, scene.frame_subframe)
    last_unkeyed = {obj.name: (obj, frame, params) for obj, frame, params in applied if frame is None}
    checks = [a for a in applied if a[1] is not None] + list(last_unkeyed.values())  # what the scene holds
    scene_key = _render_key(applied[-1][2])  # the render settings written last are the scene's
    try:
        for obj, frame, params in checks:
            if _render_key(params) != scene_key:
                continue  # the scene's one render setting is another camera's: said by apply_import's note
            at = start[0] if frame is None else frame  # an unkeyed camera: as the scene's current frame shows it
            if at != scene.frame_current:
                scene.frame_set(at)
            where = f"camera {obj.name!r}" + ("" if frame is None else f" at frame {frame}")
            want = blender.camera_from_blender(params)
            try:
                got = blender.camera_from_blender(evaluated_params(context, scene, obj,
                                                                   context.evaluated_depsgraph_get()))
            except ValueError as exc:  # a sheared parent, say: Blender renders what K, R, C cannot hold
                notes.append(f"{where}: as Blender evaluates it, {exc} (a parent or constraint overrides the import)")
                continue
            err = blender.pixel_error_px(want, got)
            if err > IMPORT_CHECK_PX + 4.0 * _float32_error_px(params, want):
                notes.append(f"{where}: Blender evaluates it {err:.3g} px off the imported camera "
                             "(constraints, drivers, a parent or other animation on it override the import)")
    finally:
        if scene.frame_current != start[0] or scene.frame_subframe != start[1]:
            scene.frame_set(start[0], subframe=start[1])
    return notes
