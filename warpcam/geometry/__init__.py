"""Float64 NumPy camera geometry: the reference every kernel is tested against.

Imports neither Warp nor bpy.
"""

from .anatomy import (
    axis_planes_from_P,
    depth_from_P,
    origin_image_from_P,
    principal_axis_from_P,
    principal_plane_from_P,
    principal_point_from_P,
    project_points,
    vanishing_points_from_P,
)
from .attitude import (
    R_from_radec_roll,
    radec_from_unit_vector,
    radec_roll_from_R,
    star_tracker_camera,
    tangent_frame_from_radec,
    unit_vector_from_radec,
)
from .blender import (
    BlenderCameraParams,
    blender_from_camera,
    blender_params_from_dict,
    camera_from_blender,
    dict_from_blender_params,
)
from .bodies import MOON, WGS84, Ellipsoid, ecef_from_geodetic, line_of_sight_blocked, radii_of_curvature
from .camera import (
    Camera,
    FieldOfView,
    K_from_focal_length,
    K_from_fov,
    K_from_K_pixel_convention,
    K_from_params,
    K_from_pixel_pitch,
    OrthographicCamera,
    as_K,
)
from .decompose import KRC_from_P, P_from_KRC, center_from_P, is_at_infinity, rq3
from .rotations import R_axis, R_from_euler, euler_from_R

__all__ = [
    "MOON",
    "WGS84",
    "BlenderCameraParams",
    "Camera",
    "Ellipsoid",
    "FieldOfView",
    "KRC_from_P",
    "K_from_K_pixel_convention",
    "K_from_focal_length",
    "K_from_fov",
    "K_from_params",
    "K_from_pixel_pitch",
    "OrthographicCamera",
    "P_from_KRC",
    "R_axis",
    "R_from_euler",
    "R_from_radec_roll",
    "as_K",
    "axis_planes_from_P",
    "blender_from_camera",
    "blender_params_from_dict",
    "camera_from_blender",
    "center_from_P",
    "depth_from_P",
    "dict_from_blender_params",
    "ecef_from_geodetic",
    "euler_from_R",
    "is_at_infinity",
    "line_of_sight_blocked",
    "origin_image_from_P",
    "principal_axis_from_P",
    "principal_plane_from_P",
    "principal_point_from_P",
    "project_points",
    "radec_from_unit_vector",
    "radec_roll_from_R",
    "radii_of_curvature",
    "rq3",
    "star_tracker_camera",
    "tangent_frame_from_radec",
    "unit_vector_from_radec",
    "vanishing_points_from_P",
]
