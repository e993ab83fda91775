"""warpcam: fast, exact batch projection through camera matrices ``P = K R [I | −C]``.

The geometry core (float64 NumPy) is importable without Warp; the engine imports Warp lazily.
"""

from .geometry import *  # noqa: F403
from .geometry import __all__ as _geometry_all

__version__ = "0.1.0"
_ENGINE = ("CULL_BITS", "CompactProjection", "Projection", "project")
__all__ = [*_geometry_all, *_ENGINE]


def __getattr__(name: str):
    """The engine (and Warp) load on first use, so the geometry core stays import-light."""
    if name in _ENGINE:
        from . import engine

        return getattr(engine, name)
    raise AttributeError(f"module 'warpcam' has no attribute {name!r}")
