"""Navigation from images: attitude from stars, position from landmarks and the limb, resection.

Float64 solvers live in their own modules (:mod:`.wahba`, :mod:`.resection`, :mod:`.landmarks`,
:mod:`.aberration`, :mod:`.starid`, :mod:`.limb`); the per-pixel work of star detection runs in Warp kernels
(:mod:`.centroid_kernels`, wrapped by :mod:`.centroid`); :mod:`.cli` holds ``warpcam solve-attitude`` and
``warpcam solve-position``. Formulas and references: docs/nav.md.
"""

from .aberration import apparent_directions, earth_state_approx, observed_from_barycentric, proper_from_natural
from .centroid import Stars, cramer_rao_xy, detect_stars, estimate_background
from .landmarks import (
    C_from_landmark_altitude,
    C_from_landmark_range,
    C_from_landmarks,
    C_from_landmarks_linear,
    PositionSolution,
)
from .limb import C_from_limb, C_from_limb_robust, limb_distance_px, limb_points_from_body, limb_points_from_image
from .resection import (
    KRC_from_correspondences,
    P_from_correspondences,
    PoseSolution,
    pose_from_correspondences,
    poses_from_three_points,
    refine_pose,
)
from .starid import PatternDatabase, StarSolution, build_pattern_database, solve_lost_in_space, track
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
    "C_from_landmark_altitude",
    "C_from_landmark_range",
    "C_from_landmarks",
    "C_from_landmarks_linear",
    "C_from_limb",
    "C_from_limb_robust",
    "KRC_from_correspondences",
    "P_from_correspondences",
    "PatternDatabase",
    "PoseSolution",
    "PositionSolution",
    "R_from_directions",
    "R_from_directions_ransac",
    "R_from_quaternion",
    "StarSolution",
    "Stars",
    "apparent_directions",
    "attitude_covariance",
    "attitude_error_rad",
    "build_pattern_database",
    "cramer_rao_xy",
    "detect_stars",
    "earth_state_approx",
    "estimate_background",
    "limb_distance_px",
    "limb_points_from_body",
    "limb_points_from_image",
    "observed_from_barycentric",
    "pose_from_correspondences",
    "poses_from_three_points",
    "proper_from_natural",
    "refine_pose",
    "solve_lost_in_space",
    "track",
]
