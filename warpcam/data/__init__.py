"""Star catalogs: the :class:`StarCatalog` table and synthetic skies (NumPy only).

The file readers (Hipparcos-2, CSV, tetra3 databases) live in :mod:`warpcam.io.catalogs`; they are also
reachable here (``warpcam.data.load_hipparcos``), loaded on first use.
"""

from .catalogs import HIP2_EPOCH_JYEAR, MAS_RAD, StarCatalog, synthetic_catalog

_READERS = ("HIP2_RECORDS", "catalog_from_csv", "catalog_from_tetra3", "load_hipparcos")
__all__ = ["HIP2_EPOCH_JYEAR", "MAS_RAD", "StarCatalog", "synthetic_catalog", *_READERS]  # readers: __getattr__


def __getattr__(name: str):
    """The readers of :mod:`warpcam.io.catalogs`, imported when first asked for."""
    if name in _READERS:
        from ..io import catalogs

        return getattr(catalogs, name)
    raise AttributeError(f"module 'warpcam.data' has no attribute {name!r}")
