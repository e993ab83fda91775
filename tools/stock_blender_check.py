"""The panel's render check in a stock Blender: only what Blender ships (NumPy) in its Python.

Run with the bpy module of a venv holding nothing but bpy (``tools/blender_matrix.py --stock``), or inside
any Python with bpy, where a meta-path finder then refuses ``warp``, ``OpenImageIO``, ``matplotlib`` and
``warpcam`` (``tests/test_stock_blender.py``). It installs the extension zip (into the user resources
directory: set ``BLENDER_USER_RESOURCES`` to a throw-away one), builds ``scenes/render_check.py`` with a
VERTICAL-fit camera with lens shift (0.1, −0.07) and pixel aspect 2 : 1.5, runs the operator
``warpcam.compare_render`` and writes what happened to OUT_JSON.

Usage: ``python tools/stock_blender_check.py ZIP SCENE_SCRIPT REPORT_DIR OUT_JSON``
"""

import importlib.abc
import importlib.util
import json
import sys
from pathlib import Path

#: What a stock Blender's Python lacks (``warpcam``: the add-on must use its vendored copy).
BLOCKED = ("warp", "OpenImageIO", "matplotlib", "warpcam")


class Refuse(importlib.abc.MetaPathFinder):
    """Import of a :data:`BLOCKED` package fails, as in a Python that does not have it."""

    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ModuleNotFoundError(f"No module named {name!r} (stock Blender)")
        return None


def main(argv: list[str]) -> int:
    zip_path, scene_script, out_dir, out_json = argv
    sys.meta_path.insert(0, Refuse())
    import bpy

    spec = importlib.util.spec_from_file_location("render_check_scene", scene_script)
    scene_mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(scene_mod)
    scene, obj = scene_mod.build(markers=True)                 # starts from factory settings itself
    assert bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default",
                                                    enable_on_install=True) == {"FINISHED"}
    cam = obj.data
    cam.sensor_fit, cam.shift_x, cam.shift_y = "VERTICAL", 0.1, -0.07
    scene.render.pixel_aspect_x, scene.render.pixel_aspect_y = 2.0, 1.5
    bpy.context.view_layer.objects.active = obj
    with bpy.context.temp_override(object=obj):
        result = bpy.ops.warpcam.compare_render(directory=out_dir)
    report = json.loads((Path(out_dir) / "report.json").read_text()) if "FINISHED" in result else None
    doc = {"result": sorted(result), "version": bpy.app.version_string,
           "modules": sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED),
           "max_px": report and report["dense"]["reprojection_px"]["max"],
           "backend": report and report["dense"]["backend"], "passed": report and report["passed"],
           "files": sorted(p.name for p in Path(out_dir).iterdir()) if Path(out_dir).is_dir() else []}
    Path(out_json).write_text(json.dumps(doc) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
