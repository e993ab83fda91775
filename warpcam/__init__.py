"""warpcam: fast, exact batch projection through camera matrices ``P = K R [I | −C]``.

The geometry core (float64 NumPy) is importable without Warp; the engine imports Warp lazily.
"""

from .geometry import *  # noqa: F403
from .geometry import __all__ as _geometry_all

__version__ = "0.1.0"
__all__ = [*_geometry_all]
