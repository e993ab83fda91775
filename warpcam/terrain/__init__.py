"""Terrain: height maps (procedural lunar, or images through :mod:`warpcam.io.heightmaps`), placed on a plane
or a body, rendered by the engine."""

from ..io.heightmaps import heightmap_from_image  # the reader lives in io/; re-exported here
from .heightmaps import lunar_heightmap
from .placement import TerrainPoints, terrain_on_body, terrain_on_plane, terrain_on_sphere
from .render import TerrainImages, render_terrain

__all__ = ["TerrainImages", "TerrainPoints", "heightmap_from_image", "lunar_heightmap", "render_terrain",
           "terrain_on_body", "terrain_on_plane", "terrain_on_sphere"]
