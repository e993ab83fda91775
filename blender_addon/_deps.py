"""Where the add-on finds the bpy-free ``warpcam`` package.

The installable zip vendors it as ``vendor/warpcam`` inside the add-on (only NumPy is needed, which
Blender bundles); from a development checkout or a venv with ``pip install -e .`` it is the installed one; run
from a wheel's ``warpcam/blender_addon/`` by a Blender whose Python lacks warpcam, the package around it.
"""

import importlib
import importlib.util
import sys
from pathlib import Path


def _warpcam_beside():
    """The package around this folder (a wheel's ``warpcam/blender_addon/``) or beside it (a checkout's
    ``blender_addon/`` next to ``warpcam/``), imported by path.

    Only that package goes onto the import system, not the folder it sits in, whose other packages (a
    site-packages' NumPy) may not suit this Blender's Python.
    """
    here = Path(__file__).resolve().parent
    found = [p for p in (here.parent, here.parent / "warpcam") if p.name == "warpcam" and (p / "geometry").is_dir()]
    if not found:
        raise ImportError("no warpcam package: neither vendored in this add-on nor importable in Blender's Python")
    package = found[0]
    spec = importlib.util.spec_from_file_location("warpcam", package / "__init__.py",
                                                  submodule_search_locations=[str(package)])
    module = importlib.util.module_from_spec(spec)
    sys.modules["warpcam"] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules["warpcam"]
        raise
    return module


try:
    from .vendor import warpcam
except ImportError:
    try:
        import warpcam
    except ImportError:
        warpcam = _warpcam_beside()

blender = importlib.import_module(warpcam.__name__ + ".geometry.blender")
cameras_json = importlib.import_module(warpcam.__name__ + ".io.cameras_json")
camera = importlib.import_module(warpcam.__name__ + ".geometry.camera")
compare_run = importlib.import_module(warpcam.__name__ + ".compare.run")

__all__ = ["blender", "camera", "cameras_json", "compare_run", "warpcam"]
