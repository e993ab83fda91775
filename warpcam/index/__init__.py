"""Spatial indexes that make projection work grow with what is visible: :class:`SkyIndex` for directions
(w = 0), :class:`PointTiles` for points (w = 1), and the rule :func:`index_kind` by which :func:`warpcam.project`
uses them on its own. See docs/scale.md."""

from .auto import auto_project, index_kind
from .batch import plain_engine
from .sky import SkyIndex
from .tiles import PointTiles

__all__ = ["PointTiles", "SkyIndex", "auto_project", "index_kind", "plain_engine"]
