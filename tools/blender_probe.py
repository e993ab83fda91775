"""Three numbers for one bpy release (run by ``tools/blender_matrix.py`` inside that release's venv).

- ``round_trip_rel``: every case of the 96-case camera matrix (tests/test_blender_bpy.py) exported with the
  add-on (``warpcam.cameras/1``), imported into an empty scene, read back: max |ΔP| / |P| (P scaled to unit
  Frobenius norm, sign fixed).
- ``world_to_camera_view_px``: the exported P of every case against Blender's own ``world_to_camera_view``
  (max pixel difference over 40 points per case).
- ``render_px``: the Cycles render check (``scenes/render_check.py`` with a VERTICAL-fit camera, lens shift
  (0.1, −0.07) and pixel aspect 2 : 1.5): max reprojection error in pixels.

Prints one JSON line.
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO / "tests"), str(REPO)]

import bpy  # noqa: E402
import numpy as np  # noqa: E402
import test_blender_bpy as cases  # noqa: E402  (the matrix and Blender's oracle, shared with the tests)

from blender_addon import operators, render_check, scene_io  # noqa: E402


def unit_P(P) -> np.ndarray:
    P = np.asarray(P, dtype=np.float64)
    P = P / np.linalg.norm(P)
    return P * np.sign(P.flat[np.argmax(np.abs(P))])


def main() -> int:
    tmp = Path(tempfile.mkdtemp(prefix="warpcam-probe-"))
    w2cv, round_trip = 0.0, 0.0
    for k, case in enumerate(cases.MATRIX):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        scene = bpy.context.scene
        obj = cases.add_camera(scene)
        cases.configure(scene, obj, *case)
        cam = scene_io.camera_from_bpy(scene, obj)
        w2cv = max(w2cv, float(cases.max_error(scene, obj, cam, seed=k)))
        path = tmp / f"case{k}.json"
        operators.export_cameras(bpy.context, path, "ALL")
        bpy.ops.wm.read_factory_settings(use_empty=True)
        (new,), _, _ = operators.import_cameras(bpy.context, path)
        back = scene_io.camera_from_bpy(bpy.context.scene, new)
        round_trip = max(round_trip, float(np.abs(unit_P(back.P) - unit_P(cam.P)).max()))
    bpy.ops.wm.read_factory_settings(use_empty=True)
    spec_path = REPO / "scenes" / "render_check.py"
    namespace: dict = {"__name__": "render_check_scene", "__file__": str(spec_path)}
    exec(compile(spec_path.read_text(), str(spec_path), "exec"), namespace)
    scene, obj = namespace["build"](markers=True)
    obj.data.sensor_fit, obj.data.shift_x, obj.data.shift_y = "VERTICAL", 0.1, -0.07
    scene.render.pixel_aspect_x, scene.render.pixel_aspect_y = 2.0, 1.5
    report = render_check.compare_camera(bpy.context, obj, tmp / "render")
    print(json.dumps({"bpy": bpy.app.version_string, "python": sys.version.split()[0], "numpy": np.__version__,
                      "round_trip_rel": round_trip, "world_to_camera_view_px": w2cv,
                      "render_px": report["dense"]["reprojection_px"]["max"],
                      "render_backend": report["dense"].get("backend", "warp"), "render_passed": report["passed"]}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
