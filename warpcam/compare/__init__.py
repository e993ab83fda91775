"""Check a camera model against Blender's own renders (pure: NumPy, OpenImageIO, Warp; no ``bpy``).

- :mod:`.exr`: read Cycles' multilayer EXR passes (Position, Depth, Combined) over all subimages.
- :mod:`.dense`: project every pixel's world position with the Warp engine; error vs the pixel center,
  planar-depth error, coverage.
- :mod:`.markers`: blob centroids of emissive spheres vs the analytic images of their centers.
- :mod:`.report`: JSON, error heat map and marker overlay, written atomically.
- :mod:`.run`: a render-check directory (``inputs.json`` + EXRs from ``blender_addon/render_check.py``) → report.
- :mod:`.cli`: ``warpcam compare scene.blend --out report/``.

OpenImageIO, Warp and matplotlib are imported only when a function needs them.
"""

from ..io.exr import BACKGROUND_DEPTH, RenderPasses, read_render_passes, write_render_passes
from .dense import TOL_DEPTH_REL, TOL_PX, ReprojectionReport, pixel_centers, reprojection_check
from .markers import MarkerReport, detect_blobs, label_components, marker_check, sphere_image_center
from .report import write_error_heatmap, write_json, write_marker_overlay
from .run import compare_render_dir, inputs_document, read_inputs, summary_line

__all__ = [
    "BACKGROUND_DEPTH",
    "TOL_DEPTH_REL",
    "TOL_PX",
    "MarkerReport",
    "RenderPasses",
    "ReprojectionReport",
    "compare_render_dir",
    "detect_blobs",
    "inputs_document",
    "label_components",
    "marker_check",
    "pixel_centers",
    "read_inputs",
    "read_render_passes",
    "reprojection_check",
    "sphere_image_center",
    "summary_line",
    "write_error_heatmap",
    "write_json",
    "write_marker_overlay",
    "write_render_passes",
]
