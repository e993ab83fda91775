"""Navigation from images: attitude from stars, position from landmarks and the limb, resection.

Float64 solvers live in their own modules (:mod:`.wahba`, :mod:`.resection`, :mod:`.landmarks`,
:mod:`.aberration`, :mod:`.limb`); per-pixel work runs in Warp kernels (:mod:`.centroid_kernels`).
"""

from .wahba import (
    AttitudeSolution,
    R_from_directions,
    R_from_directions_ransac,
    R_from_quaternion,
    attitude_covariance,
    attitude_error_rad,
)

__all__ = [
    "AttitudeSolution",
    "R_from_directions",
    "R_from_directions_ransac",
    "R_from_quaternion",
    "attitude_covariance",
    "attitude_error_rad",
]
