"""Rotation matrices from and to the forms other tools store: unit quaternions and rotation vectors.

- **Quaternion** ``q = (w, x, y, z)``, Hamilton convention, scalar first (COLMAP's ``QW QX QY QZ``,
  Eigen's ``Quaterniond(w, x, y, z)``). It stands for the same rotation as ``−q``;
  :func:`quaternion_from_R` returns the one with ``w ≥ 0``.
- **Rotation vector** ``r = θ a`` (unit axis a, angle θ in radians, right-handed), OpenCV's ``rvec``
  (``cv2.Rodrigues``).

Both describe whatever R you pass; warpcam's camera R is world → camera.
"""

from __future__ import annotations

import numpy as np

from .checks import as_float_array, as_rotation


def R_from_quaternion(q) -> np.ndarray:
    """Rotation matrix of a unit quaternion ``(w, x, y, z)`` (Hamilton, scalar first).

    .. math::

        R = \\begin{bmatrix}
        1 - 2(y^2 + z^2) & 2(xy - wz) & 2(xz + wy) \\\\
        2(xy + wz) & 1 - 2(x^2 + z^2) & 2(yz - wx) \\\\
        2(xz - wy) & 2(yz + wx) & 1 - 2(x^2 + y^2)
        \\end{bmatrix}

    Parameters
    ----------
    q : (4,) array_like
        ``(w, x, y, z)``; its norm must be 1 to 1e-6 (files store rounded quaternions; it is
        renormalised before use).

    Returns
    -------
    R : (3, 3) float64 ndarray

    Raises
    ------
    ValueError
        Wrong shape, non-finite entries, or a norm differing from 1 by more than 1e-6.
    """
    q = as_float_array("quaternion (w, x, y, z)", q, (4,))
    if np.abs(q).max() > 2.0:                  # far from unit norm; and |q|² could overflow
        raise ValueError(f"quaternion (w, x, y, z) must have unit norm, got {q.tolist()}")
    norm = np.linalg.norm(q)
    if abs(norm - 1.0) > 1e-6:
        raise ValueError(f"quaternion (w, x, y, z) must have unit norm, got norm {norm:.9g} for {q.tolist()}")
    w, x, y, z = q / norm
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def quaternion_from_R(R) -> np.ndarray:
    """Unit quaternion ``(w, x, y, z)`` with ``w ≥ 0`` of a rotation matrix (inverse of :func:`R_from_quaternion`).

    Shepperd's method: the largest of ``w², x², y², z²`` is taken from R's diagonal, the other
    components from the off-diagonal sums and differences divided by it, so no component is a
    difference of nearly equal numbers.

    Parameters
    ----------
    R : (3, 3) array_like
        Rotation matrix (orthonormal, det +1; checked to 1e-9).

    Returns
    -------
    q : (4,) float64 ndarray
    """
    R = as_rotation("R", R)
    t = np.trace(R)
    d = np.array([t, R[0, 0], R[1, 1], R[2, 2]])
    k = int(np.argmax(d))
    if k == 0:
        w = 0.5 * np.sqrt(1.0 + t)
        q = [w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w)]
    elif k == 1:
        x = 0.5 * np.sqrt(1.0 + 2 * R[0, 0] - t)
        q = [(R[2, 1] - R[1, 2]) / (4 * x), x, (R[0, 1] + R[1, 0]) / (4 * x), (R[0, 2] + R[2, 0]) / (4 * x)]
    elif k == 2:
        y = 0.5 * np.sqrt(1.0 + 2 * R[1, 1] - t)
        q = [(R[0, 2] - R[2, 0]) / (4 * y), (R[0, 1] + R[1, 0]) / (4 * y), y, (R[1, 2] + R[2, 1]) / (4 * y)]
    else:
        z = 0.5 * np.sqrt(1.0 + 2 * R[2, 2] - t)
        q = [(R[1, 0] - R[0, 1]) / (4 * z), (R[0, 2] + R[2, 0]) / (4 * z), (R[1, 2] + R[2, 1]) / (4 * z), z]
    unit = np.array(q) / np.linalg.norm(q)
    return -unit if unit[0] < 0 else unit


def R_from_rotvec(rvec) -> np.ndarray:
    """Rotation matrix of a rotation vector ``r = θ a`` (Rodrigues' formula, OpenCV's ``rvec``).

    .. math:: R = I + \\frac{\\sin θ}{θ} [r]_\\times + \\frac{1 - \\cos θ}{θ^2} [r]_\\times^2

    Parameters
    ----------
    rvec : (3,) array_like
        Radians; a (3, 1) column (as OpenCV stores it) is accepted too.

    Returns
    -------
    R : (3, 3) float64 ndarray
    """
    r = as_float_array("rvec", np.reshape(rvec, -1) if np.size(rvec) == 3 else rvec, (3,))
    theta = np.linalg.norm(r)
    S = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
    if theta < 1e-8:  # series of sin θ/θ and (1 − cos θ)/θ², exact to rounding here
        return np.eye(3) + S + 0.5 * S @ S
    return np.eye(3) + np.sin(theta) / theta * S + (1.0 - np.cos(theta)) / theta**2 * S @ S


def rotvec_from_R(R) -> np.ndarray:
    """Rotation vector ``θ a`` (θ in [0, π]) of a rotation matrix, the inverse of :func:`R_from_rotvec`.

    Computed from the quaternion (``θ = 2 atan2(|v|, w)``, ``a = v / |v|``), which stays accurate near
    θ = 0 and θ = π.
    """
    q = quaternion_from_R(R)
    w, v = q[0], q[1:]
    s = np.linalg.norm(v)
    if s < 1e-300:
        return np.zeros(3)
    return 2.0 * np.arctan2(s, w) * v / s


def C_from_Rt(R, t) -> np.ndarray:
    """Camera center ``C = −Rᵀ t`` of a world → camera pose ``x_cam = R X + t`` (so ``t = −R C``).

    Parameters
    ----------
    R : (3, 3) array_like
        Rotation world → camera.
    t : (3,) array_like
        Translation (a (3, 1) column is accepted).

    Returns
    -------
    C : (3,) float64 ndarray
    """
    R = as_rotation("R", R)
    t = as_float_array("t", np.reshape(t, -1) if np.size(t) == 3 else t, (3,))
    return -R.T @ t


def R_from_rounded(name: str, R, atol: float = 1e-6) -> np.ndarray:
    """The rotation nearest to a matrix stored with few digits (files written in float32 or ``%g``).

    ``R`` must already be a rotation to ``atol`` (``|R Rᵀ − I| ≤ atol``, det > 0); the result is its polar
    factor ``U Vᵀ`` (SVD ``R = U Σ Vᵀ``), orthonormal to rounding.

    Parameters
    ----------
    name : str
        What to call R in error messages (``"cam_R_w2c of image 3"``).
    R : (3, 3) array_like
    atol : float

    Raises
    ------
    ValueError
        Not (3, 3) finite, farther than ``atol`` from a rotation, or a reflection.
    """
    R = as_float_array(name, R, (3, 3))
    err = np.abs(R @ R.T - np.eye(3)).max()
    if err > atol:
        raise ValueError(f"{name} must be a rotation matrix: |R Rᵀ − I| = {err:.3g} > {atol:g}")
    if np.linalg.det(R) < 0:
        raise ValueError(f"{name} must be a rotation matrix with det = +1, got a reflection")
    U, _, Vt = np.linalg.svd(R)
    return as_rotation(name, U @ Vt)
