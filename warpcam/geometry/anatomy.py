"""What a camera matrix P = [M | p4] says about the camera (Hartley–Zisserman §6.2).

All functions take P at any scale, negative included: results that have a direction (principal axis,
depth) are made scale-independent with ``sign(det M)``.
"""

from __future__ import annotations

import numpy as np

from .checks import as_P, as_points
from .decompose import is_at_infinity, unit_scale_P


def _sign_det_M(P: np.ndarray) -> float:
    if is_at_infinity(P):
        raise ValueError(
            "P is a camera at infinity (M = P[:, :3] singular): it has no principal axis or front "
            "side; use center_from_P(P) for its direction of projection"
        )
    return float(np.sign(np.linalg.det(unit_scale_P(P)[:, :3])))


def _normalise_homogeneous_2d(x) -> np.ndarray:
    """Scale homogeneous image points (..., 3) to w = 1 where w ≠ 0, else to a unit (x, y) with w = 0."""
    x = np.atleast_2d(np.asarray(x, dtype=np.float64))
    finite = np.abs(x[:, 2]) > 1e-15 * np.linalg.norm(x, axis=1)
    out = np.empty_like(x)
    out[finite] = x[finite] / x[finite, 2:3]
    out[~finite, :2] = x[~finite, :2] / np.linalg.norm(x[~finite, :2], axis=1, keepdims=True)
    out[~finite, 2] = 0.0
    return out


def principal_point_from_P(P) -> np.ndarray:
    """Principal point ``x0 = M m³`` in pixels, (2,) (HZ eq. 6.6; the seed's eq. 23)."""
    P = as_P("P", unit_scale_P(P))  # any non-zero scale: no overflow in the products
    _sign_det_M(P)  # a camera at infinity (affine P: m³ = 0) has no principal point
    M = P[:, :3]
    x0 = M @ M[2]
    return x0[:2] / x0[2]


def principal_axis_from_P(P) -> np.ndarray:
    """Unit principal-axis direction ``det(M) m³ / |m³|``, pointing to the front of the camera, (3,)."""
    P = as_P("P", unit_scale_P(P))  # any non-zero scale: no overflow in the products
    m3 = P[2, :3]
    return _sign_det_M(P) * m3 / np.linalg.norm(m3)


def principal_plane_from_P(P) -> np.ndarray:
    """Principal plane ``P³`` (P's last row), (4,), scaled so its normal is the unit principal axis.

    A point X (homogeneous, w = 1) has ``plane · X`` equal to its signed depth.
    """
    P = as_P("P", unit_scale_P(P))  # any non-zero scale: no overflow in the products
    return _sign_det_M(P) * P[2] / np.linalg.norm(P[2, :3])


def axis_planes_from_P(P) -> np.ndarray:
    """Axis planes ``P¹, P²`` (P's first two rows), (2, 4): points imaged on the lines x = 0 and y = 0.

    Each is scaled to a unit normal; both pass through the camera center.
    """
    P = as_P("P", unit_scale_P(P))  # any non-zero scale: no overflow in the products
    return P[:2] / np.linalg.norm(P[:2, :3], axis=1, keepdims=True)


def vanishing_points_from_P(P) -> np.ndarray:
    """Images of the world X, Y, Z axes' points at infinity: P's first three columns, (3, 3).

    Row i is the homogeneous image point of world axis i, scaled to ``w = 1`` where it is finite; where
    the axis is parallel to the image plane ``w = 0`` and (x, y) is the unit image direction.
    """
    P = as_P("P", unit_scale_P(P))  # any non-zero scale: no overflow in the products
    for axis, column in zip("XYZ", P[:, :3].T, strict=True):
        if not np.any(column):
            raise ValueError(f"world axis {axis} is the direction of projection of this camera at infinity (P's "
                             f"column {'XYZ'.index(axis)} is 0): its point at infinity has no image")
    return _normalise_homogeneous_2d(P[:, :3].T)


def origin_image_from_P(P) -> np.ndarray:
    """Image of the world origin: P's fourth column, (3,), homogeneous, scaled as in vanishing points.

    Raises
    ------
    ValueError
        P's fourth column is 0: the world origin is the camera centre, which has no image.
    """
    P = as_P("P", unit_scale_P(P))  # any non-zero scale: no overflow in the products
    if not np.any(P[:, 3]):
        raise ValueError("the world origin is the camera centre (P's fourth column is 0): it has no image")
    return _normalise_homogeneous_2d(P[:, 3])[0]


def depth_from_P(P, X) -> np.ndarray:
    """Signed depth of points in front of (> 0) or behind (< 0) a finite camera (HZ §6.2.3).

    .. math:: \\operatorname{depth}(X; P) = \\frac{\\operatorname{sign}(\\det M)\\, w}{T\\, \\lVert m^3 \\rVert},
              \\qquad P X = w (x, y, 1)^T,\\; X = (X, Y, Z, T)^T

    independent of the scale and sign of P. For a Euclidean point it is the distance along the principal
    axis in world units (``x_cam[2]`` of ``R (X − C)``). For a direction at infinity (T = 0, e.g. a star)
    it is ``a · d``, the component of d along the unit principal axis a: its sign says front or back,
    and for a unit d it is the cosine of the angle off the axis.

    Parameters
    ----------
    P : (3, 4) array_like
        Finite camera (M non-singular), any non-zero scale.
    X : (N, 3) or (N, 4) array_like
        Euclidean or homogeneous points.

    Returns
    -------
    depth : (N,) float64 ndarray
    """
    P = as_P("P", unit_scale_P(P))  # any non-zero scale: no overflow in the products
    sign = _sign_det_M(P)
    Xh = as_points("X", X)
    w = Xh @ P[2]
    T = Xh[:, 3]
    scale = np.where(T != 0.0, T, 1.0) * np.linalg.norm(P[2, :3])
    return sign * w / scale


def project_points(P, X) -> np.ndarray:
    """Float64 reference projection ``x = P X`` of points, (N, 2) pixels.

    Parameters
    ----------
    P : (3, 4) array_like
        Camera matrix of rank 3, finite or at infinity (orthographic).
    X : (N, 3) or (N, 4) array_like
        Euclidean points (w = 1) or homogeneous points; w = 0 rows are directions at infinity (stars,
        vanishing points) and project to their vanishing point.

    Returns
    -------
    uv : (N, 2) float64 ndarray
        Pixel coordinates. A point whose image is at infinity (on the principal plane, ``(P X)[2] = 0``)
        gets NaN in both columns — the only NaN this function produces; :func:`depth_from_P` is 0 there.
        Behind-the-camera points are projected too (their image is where the ray's line meets the
        image): cull them with :func:`depth_from_P`.
    """
    P = as_P("P", unit_scale_P(P))  # any non-zero scale: no overflow in the products
    Xh = as_points("X", X)
    x = Xh @ P.T
    w = x[:, 2:3]
    uv = np.full((x.shape[0], 2), np.nan)
    ok = w[:, 0] != 0.0
    uv[ok] = x[ok, :2] / w[ok]
    return uv
