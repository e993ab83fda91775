"""Lines of sight of pixels: the one place ``K⁻¹ x̃`` is formed for the navigation solvers."""

from __future__ import annotations

import numpy as np

from ..geometry.camera import as_K
from ..geometry.checks import as_float_array


def bearings_from_pixels(K, x_px) -> np.ndarray:
    """(N, 3) unit camera-frame directions of pixels, ``b = K⁻¹ x̃ / |K⁻¹ x̃|``, ``x̃ = (u, v, 1)``.

    K is upper triangular, so ``K⁻¹ x̃`` is a back-substitution: ``y = (v − c_y)/f_y``,
    ``x = (u − c_x − s y)/f_x``.

    Parameters
    ----------
    K : (3, 3) array_like
    x_px : (N, 2) array_like
        Pixels, warpcam's convention.

    Examples
    --------
    >>> from warpcam.geometry import K_from_params
    >>> bearings_from_pixels(K_from_params(100.0, cx_px=50.0, cy_px=50.0), [[50.0, 50.0]])
    array([[0., 0., 1.]])
    """
    K = as_K(K)
    x = as_float_array("x_px", x_px, (None, 2))
    y = (x[:, 1] - K[1, 2]) / K[1, 1]
    b = np.column_stack([(x[:, 0] - K[0, 2] - K[0, 1] * y) / K[0, 0], y, np.ones(len(x))])
    return b / np.linalg.norm(b, axis=1, keepdims=True)
