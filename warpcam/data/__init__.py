"""Star catalogs: Hipparcos-2, CSV, tetra3 databases and synthetic skies (NumPy only)."""

from .catalogs import (
    HIP2_EPOCH_JYEAR,
    HIP2_RECORDS,
    StarCatalog,
    catalog_from_csv,
    catalog_from_tetra3,
    load_hipparcos,
    synthetic_catalog,
)

__all__ = ["HIP2_EPOCH_JYEAR", "HIP2_RECORDS", "StarCatalog", "catalog_from_csv", "catalog_from_tetra3",
           "load_hipparcos", "synthetic_catalog"]
