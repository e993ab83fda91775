"""Terrain: height maps (images or procedural lunar), placed on a plane or a body, rendered by the engine."""

from .heightmaps import heightmap_from_image, lunar_heightmap
from .placement import TerrainPoints, terrain_on_body, terrain_on_plane, terrain_on_sphere
from .render import TerrainImages, render_terrain

__all__ = ["TerrainImages", "TerrainPoints", "heightmap_from_image", "lunar_heightmap", "render_terrain",
           "terrain_on_body", "terrain_on_plane", "terrain_on_sphere"]
