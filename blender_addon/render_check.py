"""Render a camera with Cycles for the render check, and hand the files to the pure ``warpcam.compare``.

Settings (docs/compare.md): Cycles on the CPU, 1 sample,
box filter of width 0.01 px (one ray per pixel, through its center), no denoising, adaptive sampling,
motion blur or depth of field, Position and Depth passes, 32-bit multilayer EXR (Blender 5.0: set
``media_type = 'MULTI_LAYER_IMAGE'`` before the format; ``use_exr_interleave`` when the pixel aspect is
not 1, without which 5.0.1 fails to write the file). Scenes with markers (objects carrying the custom
property :data:`MARKER_RADIUS_PROP`, the sphere radius in object units) get a second render for centroids:
many samples and a 1 px box filter, i.e. each pixel integrates its own square.

Every setting touched is restored afterwards, so the operator leaves the user's scene as it was. Works in
Blender 3.4 (one EXR part, no ``media_type``) to 5.3. Render and comparison need only what Blender ships
(NumPy): with a full ``warpcam`` in Blender's Python the comparison uses its Warp engine, OpenImageIO and
matplotlib, without one the vendored copy's NumPy paths (:func:`compare_module`).
"""

from __future__ import annotations

import importlib
import os
import time
from contextlib import contextmanager
from pathlib import Path

import bpy
import numpy as np

from . import scene_io
from ._deps import compare_run, warpcam

#: Custom object property marking an emissive marker sphere; its value is the radius in object units.
MARKER_RADIUS_PROP = "warpcam_marker_radius"
DENSE_SAMPLES, DENSE_FILTER_PX = 1, 0.01
MARKER_SAMPLES, MARKER_FILTER_PX = 64, 1.0
DENSE_EXR, MARKERS_EXR = "dense.exr", "markers.exr"

#: Last report summary per camera object name, for the panel (this session only; report.json persists).
LAST_SUMMARY: dict[str, str] = {}


def compare_module():
    """``warpcam.compare``: a full warpcam's (Warp engine) when one imports here, else the vendored copy's.

    The vendored copy (the extension zip) needs only what Blender ships: NumPy for the projection (the float64
    geometry core), :mod:`warpcam.io.openexr` for the EXR and :mod:`warpcam.compare.raster` for the pictures.
    """
    if warpcam.__name__ != "warpcam":
        try:
            importlib.import_module("warpcam.engine")
            return importlib.import_module("warpcam.compare")
        except ImportError:
            pass
    return importlib.import_module(warpcam.__name__ + ".compare")


def preflight(directory) -> tuple[object, str]:
    """Everything the check needs, tested before the render starts: the compare module, its projection
    backend, and a writable report directory. Returns ``(compare module, backend)``; raises with the reason.
    """
    compare = compare_module()
    backend = compare.dense.resolve_backend("auto")
    directory = Path(directory).resolve()
    parent = directory
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise PermissionError(f"cannot write the report into {directory}: {parent} is not a writable directory")
    return compare, backend


class _Settings:
    """Set attributes that exist in this Blender, remembering the old values; restore in reverse order."""

    def __init__(self):
        self._saved = []

    def remember(self, owner, attrs) -> None:
        """Record the current values first (setting one image-format value can change others)."""
        for attr in attrs:
            if hasattr(owner, attr) and not any(o == owner and a == attr for o, a, _ in self._saved):
                self._saved.append((owner, attr, getattr(owner, attr)))

    def put(self, owner, attr: str, value) -> bool:
        if not hasattr(owner, attr):
            return False
        self.remember(owner, (attr,))
        setattr(owner, attr, value)
        return True

    def restore(self) -> None:
        # Image-format settings go back in the order they were set: a format's allowed colour depths and
        # (Blender 5.0) formats depend on what was set before them. Everything else goes back in reverse.
        image = [s for s in self._saved if type(s[0]).__name__ == "ImageFormatSettings"]
        other = [s for s in self._saved if type(s[0]).__name__ != "ImageFormatSettings"]
        for owner, attr, value in image + other[::-1]:
            setattr(owner, attr, value)
        self._saved.clear()


@contextmanager
def check_render_settings(scene, view_layer, cam_obj, filepath, *, samples: int = DENSE_SAMPLES,
                          filter_width: float = DENSE_FILTER_PX):
    """Temporarily configure ``scene`` to render ``cam_obj`` into a multilayer EXR at ``filepath``.

    Parameters
    ----------
    scene : bpy.types.Scene
    view_layer : bpy.types.ViewLayer
        The layer to render; gets the Combined, Position and Depth passes.
    cam_obj : bpy.types.Object
        Becomes ``scene.camera`` for the render; its depth of field is switched off.
    filepath : str or Path
        The ``.exr`` to write.
    samples : int
        Cycles samples per pixel.
    filter_width : float
        Box filter width in pixels (0.01 is Blender's minimum).

    ``max_bounces`` is 0: the passes and the markers' emission are what camera rays see first; indirect light
    only costs time.
    """
    s = _Settings()
    render, cyc, ims = scene.render, scene.cycles, scene.render.image_settings
    try:
        s.put(render, "engine", "CYCLES")
        s.put(scene, "camera", cam_obj)
        for attr, value in (("device", "CPU"), ("samples", samples), ("use_adaptive_sampling", False),
                            ("use_denoising", False), ("pixel_filter_type", "BOX"), ("filter_width", filter_width),
                            ("max_bounces", 0)):
            s.put(cyc, attr, value)
        for attr, value in (("use_motion_blur", False), ("use_border", False), ("use_compositing", False),
                            ("use_sequencer", False), ("use_file_extension", False), ("use_multiview", False),
                            ("filepath", str(filepath))):
            s.put(render, attr, value)
        for other in scene.view_layers:  # one layer in the EXR (Blender writes every layer in use)
            if other != view_layer:
                s.put(other, "use", False)
        s.put(cam_obj.data.dof, "use_dof", False)
        for attr in ("use_pass_combined", "use_pass_position", "use_pass_z"):
            s.put(view_layer, attr, True)
        s.remember(ims, ("media_type", "file_format", "color_depth", "exr_codec", "use_exr_interleave"))
        s.put(ims, "media_type", "MULTI_LAYER_IMAGE")          # Blender ≥ 5.0: before the file format
        s.put(ims, "file_format", "OPEN_EXR_MULTILAYER")
        s.put(ims, "color_depth", "32")
        s.put(ims, "exr_codec", "ZIP")
        if render.pixel_aspect_x != render.pixel_aspect_y:
            s.put(ims, "use_exr_interleave", True)              # 5.0.1 cannot write it otherwise
        yield
    finally:
        s.restore()


def render_exr(scene, view_layer, cam_obj, filepath, **settings) -> float:
    """Render ``cam_obj`` into ``filepath`` (see :func:`check_render_settings`); returns the seconds taken."""
    filepath = Path(filepath)
    with check_render_settings(scene, view_layer, cam_obj, filepath, **settings):
        start = time.perf_counter()
        bpy.ops.render.render(write_still=True, layer=view_layer.name, scene=scene.name)
        seconds = time.perf_counter() - start
    if not filepath.is_file():
        raise RuntimeError(f"Blender did not write {filepath} (see Blender's log)")
    return seconds


def markers_in_scene(scene, depsgraph) -> dict | None:
    """Names, world centers (K, 3) and radii (K,) of the rendered marker objects, or None without markers.

    Rendered: not hidden from renders itself or by its collection, and in the view layer (not in an excluded
    collection); a marker hidden another way (behind geometry, a parent collection) is told apart by the
    Depth pass in the comparison (:func:`warpcam.compare.markers.marker_check`'s ``depth``). A marker's radius
    is its :data:`MARKER_RADIUS_PROP` times the largest scale of its evaluated matrix.
    """
    names, centers, radii = [], [], []
    layer_objects = {o.name for o in depsgraph.view_layer.objects}  # not in an excluded collection
    for obj in sorted(scene.objects, key=lambda o: o.name):
        if (MARKER_RADIUS_PROP not in obj.keys() or obj.hide_render or obj.name not in layer_objects
                or all(c.hide_render for c in obj.users_collection)):  # shown through any visible collection
            continue
        mw = np.array(obj.evaluated_get(depsgraph).matrix_world, dtype=np.float64)
        names.append(obj.name)
        centers.append(mw[:3, 3].tolist())
        radii.append(float(obj[MARKER_RADIUS_PROP]) * float(np.linalg.norm(mw[:3, :3], axis=0).max()))
    if not names:
        return None
    return {"exr": MARKERS_EXR, "names": names, "centers": centers, "radii": radii}


def render_check_dir(context, cam_obj, directory, frame: int | None = None, *, markers: bool = True) -> Path:
    """Render stage: write ``dense.exr`` (and ``markers.exr``) and ``inputs.json`` into ``directory``.

    Needs only NumPy and warpcam's geometry (so it runs in any Blender ≥ 3.4). The scene's frame is set
    to ``frame`` for the render and restored after.

    Returns
    -------
    pathlib.Path
        ``directory``.
    """
    scene, view_layer = context.scene, context.view_layer
    if getattr(cam_obj, "type", None) != "CAMERA":
        raise ValueError(f"{getattr(cam_obj, 'name', cam_obj)!r} is not a camera object")
    directory = Path(directory).resolve()
    directory.mkdir(parents=True, exist_ok=True)
    start = (scene.frame_current, scene.frame_subframe)
    try:
        if frame is not None:
            scene.frame_set(frame)
        (record,) = scene_io.records_from_scene(context, [cam_obj])
        record = scene_io.whole_frame(record)  # the check renders the whole frame (use_border off)
        marker_doc = markers_in_scene(scene, context.evaluated_depsgraph_get()) if markers else None
        seconds = {"dense": render_exr(scene, view_layer, cam_obj, directory / DENSE_EXR)}
        if marker_doc is None:
            (directory / MARKERS_EXR).unlink(missing_ok=True)  # an earlier run's: not this scene's render
        else:
            seconds["markers"] = render_exr(scene, view_layer, cam_obj, directory / MARKERS_EXR,
                                            samples=MARKER_SAMPLES, filter_width=MARKER_FILTER_PX)
    finally:
        scene.frame_set(start[0], subframe=start[1])
    doc = compare_run.inputs_document(record, dense_exr=DENSE_EXR, markers=marker_doc,
                                      blender_version=bpy.app.version_string, blend=bpy.data.filepath or None,
                                      render_seconds=seconds)
    compare_run.write_json(directory / compare_run.INPUTS_NAME, doc)
    return directory


def compare_camera(context, cam_obj, directory, frame: int | None = None, **options) -> dict:
    """Render stage + :func:`warpcam.compare.compare_render_dir`; returns the report (also written)."""
    compare, _ = preflight(directory)
    render_check_dir(context, cam_obj, directory, frame)
    report = compare.compare_render_dir(directory, **options)
    LAST_SUMMARY[cam_obj.name] = compare.summary_line(report)
    return report
