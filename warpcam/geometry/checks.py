"""Input validation for the whole package: shapes, dtypes, finiteness, rotations, rank, image sizes.

Each checker returns the validated float64 array, so callers use its result.
"""

from __future__ import annotations

import numpy as np


def as_float_array(name: str, value, shape: tuple[int | None, ...] | None = None) -> np.ndarray:
    """Return ``value`` as a finite float64 array of ``shape`` (``None`` is any length).

    Raises
    ------
    TypeError
        If ``value`` is not numeric (strings, objects, complex numbers, booleans).
    ValueError
        If the shape does not match or an element is NaN or infinite.
    """
    if isinstance(value, (str, bytes)):
        raise TypeError(f"{name} must be a numeric array, got {type(value).__name__}")
    if isinstance(value, (list, tuple)) and _holds_bool(value):  # [True, 2, 3] makes an int array
        raise TypeError(f"{name} must be numbers, got a boolean in {value!r:.80}")
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:  # ragged nested lists
        raise ValueError(f"{name} must be a rectangular numeric array: {exc}") from exc
    if arr.dtype == bool or not (np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)):
        raise TypeError(f"{name} must have a real numeric dtype, got {arr.dtype}")
    arr = arr.astype(np.float64, copy=False)
    if shape is not None:
        ok = arr.ndim == len(shape) and all(s is None or s == a for s, a in zip(shape, arr.shape, strict=False))
        if not ok:
            want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
            raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = "NaN" if np.isnan(arr).any() else "inf"
        raise ValueError(f"{name} must be finite, got {bad} in {name}")
    return arr


def _holds_bool(value, depth: int = 0) -> bool:
    """Whether a (nested) list or tuple holds a Python or NumPy boolean (a short walk: at most 4 levels)."""
    for item in value:
        if isinstance(item, (bool, np.bool_)):
            return True
        if isinstance(item, (list, tuple)) and depth < 4 and _holds_bool(item, depth + 1):
            return True
    return False


def as_points(name: str, X) -> np.ndarray:
    """Return ``X`` as a finite float64 (N, 4) homogeneous array.

    ``X`` is (N, 3) Euclidean points (w = 1 is appended) or (N, 4) homogeneous points. A single
    point of shape (3,) or (4,) is accepted and returned as (1, 4).
    """
    arr = as_float_array(name, X)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] not in (3, 4):
        raise ValueError(f"{name} must have shape (N, 3) or (N, 4), got {np.shape(X)}")
    if arr.shape[1] == 3:
        arr = np.hstack([arr, np.ones((arr.shape[0], 1))])
    elif arr.shape[0] and np.any(np.all(arr == 0.0, axis=1)):
        raise ValueError(f"{name} contains the all-zero homogeneous vector, which is no point")
    return arr


def as_rotation(name: str, R, atol: float = 1e-9) -> np.ndarray:
    """Return ``R`` as a (3, 3) float64 rotation matrix (orthonormal, det = +1)."""
    R = as_float_array(name, R, (3, 3))
    err = np.abs(R @ R.T - np.eye(3)).max()
    if err > atol:
        raise ValueError(f"{name} must be a rotation matrix: |R Rᵀ − I| = {err:.3g} > {atol:g}")
    det = np.linalg.det(R)
    if det < 0:
        raise ValueError(f"{name} must be a rotation matrix with det = +1, got det = {det:.6g} (a reflection)")
    return R


def as_P(name: str, P) -> np.ndarray:
    """Return ``P`` as a (3, 4) float64 camera matrix of rank 3.

    The rank is read off the singular values of P with its rows and columns scaled to unit length, twice over
    (zero rows and columns left as they are): scaling rows and columns keeps the rank, and takes out the size
    of the centre's column ``p4 = −M C`` and of an affine camera's row ``(0, 0, 0, 1)`` beside rows of f px, so a
    camera far from the world origin (ECEF metres, a telephoto lens) or an orthographic one of high
    magnification is not mistaken for a singular one (their P's own singular values span |C| · f times more)."""
    P = as_float_array(name, P, (3, 4))
    top = np.abs(P).max()
    E = P / top if top > 0 else P.copy()  # no overflow in the norms below, for P at any scale
    for _ in range(2):
        for axis in (1, 0):  # rows, then columns
            norms = np.linalg.norm(E, axis=axis, keepdims=True)
            E = E / np.where(norms > 0.0, norms, 1.0)
    s = np.linalg.svd(E, compute_uv=False)
    if s[0] == 0.0 or s[2] <= 1e-12 * s[0]:
        values = np.array2string(np.linalg.svd(P, compute_uv=False), precision=3)
        raise ValueError(
            f"{name} must have rank 3, got singular values {values}: "
            "a rank-deficient P maps space to a line or a point, not an image"
        )
    return P


#: Largest image side, pixels: the engine's pixel indices are int32 (and no sensor comes near).
MAX_IMAGE_SIDE_PX = 2**31 - 1


def as_size(name: str, value) -> int:
    """Return ``value`` as a positive int (an image width or height in pixels), at most
    :data:`MAX_IMAGE_SIDE_PX`."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be a positive integer number of pixels, got {value!r}")
    if value <= 0:
        raise ValueError(f"{name} must be a positive number of pixels, got {value}")
    if value > MAX_IMAGE_SIDE_PX:
        raise ValueError(f"{name} must be at most {MAX_IMAGE_SIDE_PX} pixels, got {value}")
    return int(value)


def readonly(a, dtype=np.float64) -> np.ndarray:
    """A read-only copy of ``a`` (as ``dtype``; None keeps the dtype)."""
    a = np.array(a, dtype=dtype)
    a.setflags(write=False)
    return a
