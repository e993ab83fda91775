"""Rotation matrices from and to Tait–Bryan (Euler) angles, all six orders.

Convention (the same as ``scipy.spatial.transform.Rotation``):

- ``order`` names three distinct axes. **Upper case** (``"ZYX"``) is the *intrinsic* reading: rotate
  about the body's own axes, first about the first letter, each next rotation about the axis as
  already moved. **Lower case** (``"xyz"``) is the *extrinsic* reading: rotate about the fixed world
  axes, first about the first letter.
- Intrinsic ``"ABC"`` with angles ``(a, b, c)`` is ``R = R_A(a) R_B(b) R_C(c)``; extrinsic ``"abc"``
  is ``R = R_C(c) R_B(b) R_A(a)``. So extrinsic ``"xyz"`` equals intrinsic ``"ZYX"`` with the angle
  list reversed.
- ``R_x(θ) = [[1, 0, 0], [0, cos θ, −sin θ], [0, sin θ, cos θ]]`` (active, right-handed), and so on.
- Angles are radians unless ``degrees=True``. The middle angle lies in [−90°, 90°], the others in
  (−180°, 180°]. At gimbal lock (middle angle ±90°) the last rotation is set to 0 and the first
  absorbs it.

The angles describe whatever R you pass; warpcam's camera R is world → camera.
"""

from __future__ import annotations

import numpy as np

from .checks import as_float_array, as_rotation

_AXES = {"x": 0, "y": 1, "z": 2}
#: |cos(middle angle)| below which the decomposition treats the rotation as gimbal-locked.
GIMBAL_TOL = 1e-12


def _parse_order(order: str) -> tuple[tuple[int, ...], bool]:
    if not isinstance(order, str) or len(order) != 3 or not (order.isupper() or order.islower()):
        raise ValueError("order must be three axis letters, all upper case (intrinsic) or all lower case "
                         f"(extrinsic), got {order!r}")
    try:
        axes = tuple(_AXES[ch] for ch in order.lower())
    except KeyError:
        raise ValueError(f"order must use the letters x, y, z, got {order!r}") from None
    if len(set(axes)) != 3:
        raise ValueError(f"order must name three distinct axes (Tait–Bryan), got {order!r}")
    return axes, order.isupper()


def R_axis(axis: int, angle: float) -> np.ndarray:
    """Active right-handed rotation by ``angle`` (radians) about coordinate axis 0, 1 or 2."""
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R = np.eye(3)
    R[i, i] = R[j, j] = c
    R[i, j], R[j, i] = -s, s
    return R


def R_from_euler(angles, order: str, *, degrees: bool = False) -> np.ndarray:
    """Rotation matrix from three Tait–Bryan angles.

    Parameters
    ----------
    angles : (3,) array_like
        Angles for the axes of ``order``, in that order (radians, or degrees with ``degrees=True``).
    order : str
        ``"XYZ" "XZY" "YXZ" "YZX" "ZXY" "ZYX"`` (intrinsic) or the same in lower case (extrinsic).

    Returns
    -------
    R : (3, 3) float64 ndarray

    Examples
    --------
    >>> R = R_from_euler([45, np.degrees(np.arcsin(1 / 3)), 45], "xyz", degrees=True)
    >>> np.round(R * 3, 12).tolist()  # the seed's Wilibus rotation, eq. 26
    [[2.0, -1.0, 2.0], [2.0, 2.0, -1.0], [-1.0, 2.0, 2.0]]
    """
    axes, intrinsic = _parse_order(order)
    a = as_float_array("angles", angles, (3,))
    if degrees:
        a = np.radians(a)
    mats = [R_axis(ax, ang) for ax, ang in zip(axes, a, strict=True)]
    if not intrinsic:
        mats = mats[::-1]
    return mats[0] @ mats[1] @ mats[2]


def euler_from_R(R, order: str, *, degrees: bool = False) -> np.ndarray:
    """Tait–Bryan angles of a rotation matrix, the inverse of :func:`R_from_euler`.

    Parameters
    ----------
    R : (3, 3) array_like
        Rotation matrix (orthonormal, det = +1; checked to 1e-9).
    order : str
        As in :func:`R_from_euler`.

    Returns
    -------
    angles : (3,) float64 ndarray
        Radians (degrees with ``degrees=True``), in the order of ``order``.
    """
    axes, intrinsic = _parse_order(order)
    R = as_rotation("R", R)
    if not intrinsic:  # extrinsic abc == intrinsic CBA with reversed angles
        axes = axes[::-1]
    i, j, k = axes
    e = 1.0 if (j - i) % 3 == 1 else -1.0  # +1 for cyclic orders XYZ, YZX, ZXY
    # R = R_i(a) R_j(b) R_k(c). Take a from R's column k, then b and c from A = R_i(a)ᵀ R = R_j(b) R_k(c):
    # every angle comes from entries of size ~1, so R is rebuilt to rounding even near gimbal lock.
    if np.hypot(R[j, k], R[k, k]) > GIMBAL_TOL:
        a = np.arctan2(-e * R[j, k], R[k, k])
        A = R_axis(i, a).T @ R
        c = np.arctan2(e * A[j, i], A[j, j])
    else:  # gimbal lock, middle angle ±90°: R = R_i(a) R_j(b) with c := 0
        a = np.arctan2(e * R[k, j], R[j, j])
        A = R_axis(i, a).T @ R
        c = 0.0
    b = np.arctan2(e * A[i, k], A[k, k])
    out = np.array([a, b, c])
    if not intrinsic:
        out = out[::-1]
    return np.degrees(out) if degrees else out
