"""warpcam Blender add-on: export and import camera matrices K, R, C, P; a live camera-matrix panel; a check
of the camera model against a Cycles render (``warpcam.compare_render``).

Loads as an extension (Blender ≥ 4.2, ``blender_manifest.toml``) and as a legacy add-on (``bl_info``,
Blender 3.4–4.1). The camera math lives in the bpy-free ``warpcam`` package (vendored in the zip).
"""

bl_info = {
    "name": "warpcam camera matrices",
    "author": "warpcam developers",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "File > Export/Import > Camera matrices (.json); Properties > Camera > warpcam",
    "description": "Export/import exact camera matrices K, R, C, P (pixel centers at +0.5)",
    "category": "Import-Export",
}

from . import camera_formats_ops, operators, panel  # noqa: E402  (bl_info must come first for legacy add-on scanning)

_MODULES = (operators, camera_formats_ops, panel)


def register():
    """Register operators, menu entries and the panel."""
    for module in _MODULES:
        module.register()


def unregister():
    """Undo :func:`register` in reverse order."""
    for module in reversed(_MODULES):
        module.unregister()
