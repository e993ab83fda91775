"""warpcam: fast, exact batch projection through camera matrices ``P = K R [I | −C]``.

The geometry core (float64 NumPy) is importable without Warp; the engine imports Warp lazily.
"""

from .data import StarCatalog, synthetic_catalog  # noqa: F401
from .geometry import *  # noqa: F403
from .geometry import __all__ as _geometry_all

__version__ = "0.1.0"
_ENGINE = ("CULL_BITS", "CompactProjection", "Projection", "Projector", "project")
_RENDER = ("Sensor", "StarField", "apply_sensor", "render_starfield", "splat_gaussians")
_CATALOG_READERS = ("catalog_from_csv", "catalog_from_tetra3", "load_hipparcos")  # warpcam.io.catalogs
_DATA = ("StarCatalog", *_CATALOG_READERS, "synthetic_catalog")
_INDEX = ("PointTiles", "SkyIndex")  # warpcam.index: spatial culling for many projections of one catalog
__all__ = [*_geometry_all, *_DATA, *_ENGINE, *_INDEX, *_RENDER, "write_image"]  # noqa: F405 (lazy names: __getattr__)


def _lazy(name: str):
    """The engine and renderers (and Warp, OpenImageIO) load on first use: the geometry core stays light."""
    if name in _ENGINE:
        from . import engine

        return getattr(engine, name)
    if name in _INDEX:
        from . import index

        return getattr(index, name)
    if name in _RENDER:
        from . import render

        return getattr(render, name)
    if name in _CATALOG_READERS:
        from .io import catalogs

        return getattr(catalogs, name)
    if name == "write_image":
        from .io.images import write_image

        return write_image
    raise AttributeError(f"module 'warpcam' has no attribute {name!r}")


def __getattr__(name: str):
    """A lazy name, loaded on first use and then kept as a module attribute (``wc.project`` in a loop costs a
    dictionary lookup, not this call)."""
    value = _lazy(name)
    globals()[name] = value
    return value
