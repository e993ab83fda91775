"""Package list for setuptools (everything else is in pyproject.toml).

The wheel holds ``warpcam`` and, as ``warpcam/blender_addon/``, the add-on's scripts from ``blender_addon/``:
``warpcam compare`` runs its ``headless.py`` in Blender. That folder is data for Blender; the package never
imports it outside Blender (its modules import ``bpy``).
"""

from setuptools import find_packages, setup

setup(packages=[*find_packages(include=["warpcam", "warpcam.*"]), "warpcam.blender_addon"],
      package_dir={"warpcam.blender_addon": "blender_addon"})
