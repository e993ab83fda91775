"""Where the add-on finds the bpy-free ``warpcam`` package.

The installable zip vendors it as ``vendor/warpcam`` inside the add-on (only NumPy is needed, which
Blender bundles); from a development checkout or a venv with ``pip install -e .`` it is the installed one.
"""

import importlib

try:
    from .vendor import warpcam
except ImportError:
    import warpcam

blender = importlib.import_module(warpcam.__name__ + ".geometry.blender")
cameras_json = importlib.import_module(warpcam.__name__ + ".io.cameras_json")
camera = importlib.import_module(warpcam.__name__ + ".geometry.camera")
compare_run = importlib.import_module(warpcam.__name__ + ".compare.run")

__all__ = ["blender", "camera", "cameras_json", "compare_run", "warpcam"]
