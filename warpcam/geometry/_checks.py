"""Transitional alias of :mod:`warpcam.geometry.checks` for modules not yet moved to the public name."""

from .checks import as_float_array, as_P, as_points, as_rotation, as_size, readonly  # noqa: F401
