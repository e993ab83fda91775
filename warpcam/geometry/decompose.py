"""Building and decomposing camera matrices: ``P = K R [I | −C]``.

Hartley–Zisserman letters throughout: ``M = P[:, :3]``, ``p4 = P[:, 3]``, ``t = −R C``.
"""

from __future__ import annotations

import numpy as np

from .checks import as_float_array, as_P, as_rotation

#: Relative size of M's smallest singular value below which a camera counts as "at infinity".
AT_INFINITY_RTOL = 1e-12


def is_at_infinity(P) -> bool:
    """Whether P is a camera at infinity (an orthographic camera's, or any affine P): ``M = P[:, :3]`` singular.

    The one test the package uses: ``|det M| ≤ AT_INFINITY_RTOL · ‖M‖₂³`` (scale-free, so P at any scale).

    Parameters
    ----------
    P : (3, 4) array_like

    Examples
    --------
    >>> is_at_infinity([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 0, 1]]), is_at_infinity(np.eye(3, 4))
    (True, False)
    """
    M = unit_scale_P(P)[:, :3]  # no overflow or underflow in det M for P at any scale
    return bool(abs(np.linalg.det(M)) <= AT_INFINITY_RTOL * np.linalg.norm(M, 2) ** 3)


def P_from_KRC(K, R, C) -> np.ndarray:
    """Camera matrix from intrinsics, rotation and center.

    .. math:: P = K R [I \\mid -C]

    Parameters
    ----------
    K : (3, 3) array_like
        Upper-triangular calibration matrix (pixels).
    R : (3, 3) array_like
        Rotation world → camera, ``x_cam = R (X − C)``.
    C : (3,) array_like
        Camera center in world coordinates.

    Returns
    -------
    P : (3, 4) float64 ndarray

    Raises
    ------
    ValueError
        A non-finite input, R not a rotation, or a P whose entries overflow float64.
    """
    K = as_float_array("K", K, (3, 3))
    R = as_rotation("R", R)
    C = as_float_array("C", C, (3,))
    with np.errstate(over="ignore", invalid="ignore"):
        M = K @ R
        P = np.hstack([M, (-M @ C)[:, None]])
    if not np.all(np.isfinite(P)):
        raise ValueError(f"P = K R [I | -C] overflows float64 (max |K| {np.abs(K).max():.3g}, max |C| "
                         f"{np.abs(C).max():.3g}): express K or the world in smaller units")
    return P


def _givens_zero(a_keep: float, a_zero: float) -> tuple[float, float]:
    """(c, s) with ``c·a_zero + s·a_keep = 0`` as in the seed's Appendix C / HZ A4.1.1."""
    scale = max(abs(a_keep), abs(a_zero))
    if scale == 0.0:
        return 1.0, 0.0
    a_keep, a_zero = a_keep / scale, a_zero / scale  # exact unit rotations for subnormal entries too
    r = np.hypot(a_keep, a_zero)
    return -a_keep / r, a_zero / r


def _rq3_givens(M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unnormalised RQ by three Givens rotations: ``M Qx Qy Qz = K``, ``R = Qzᵀ Qyᵀ Qxᵀ``."""
    A = M.copy()
    c, s = _givens_zero(A[2, 2], A[2, 1])  # zero a32
    Qx = np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])
    A = A @ Qx
    c, s = _givens_zero(A[2, 2], -A[2, 0])  # zero a31 (Qy has +s in the top-right corner)
    Qy = np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])
    A = A @ Qy
    c, s = _givens_zero(A[1, 1], A[1, 0])  # zero a21
    Qz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    A = A @ Qz
    A[2, 0] = A[2, 1] = A[1, 0] = 0.0
    return A, Qz.T @ Qy.T @ Qx.T


def _rq3_qr(M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unnormalised RQ through NumPy's QR of the row-reversed transpose."""
    J = np.eye(3)[::-1]
    Q, U = np.linalg.qr((J @ M).T)
    return J @ U.T @ J, J @ Q.T


def rq3(M, *, method: str = "givens") -> tuple[np.ndarray, np.ndarray]:
    """RQ decomposition of a 3×3 matrix, ``M = K R``.

    Parameters
    ----------
    M : (3, 3) array_like
        Non-singular matrix (the left 3×3 block of a finite camera's P).
    method : {"givens", "qr"}
        ``"givens"``: three Givens rotations zeroing m32, m31, m21 (the seed's Appendix C, with the
        product taken in the right order, ``R = Qzᵀ Qyᵀ Qxᵀ``). ``"qr"``: NumPy's Householder QR of
        the row-reversed transpose, an independent route.

    Returns
    -------
    K : (3, 3) float64 ndarray
        Upper triangular with a positive diagonal.
    R : (3, 3) float64 ndarray
        Orthogonal, ``det R = sign(det M)``; ``K @ R`` equals ``M`` to rounding.
    """
    M = as_float_array("M", M, (3, 3))
    s = np.linalg.svd(M, compute_uv=False)
    if s[0] == 0.0 or s[2] <= AT_INFINITY_RTOL * s[0]:
        raise ValueError(f"M must be non-singular for an RQ decomposition into K R, got singular values {s}")
    if method == "givens":
        K, R = _rq3_givens(M)
    elif method == "qr":
        K, R = _rq3_qr(M)
    else:
        raise ValueError(f"method must be 'givens' or 'qr', got {method!r}")
    D = np.diag(np.where(np.diag(K) < 0, -1.0, 1.0))
    return K @ D, D @ R


def unit_scale_P(P) -> np.ndarray:
    """P divided by a power of two so that its largest entry lies in [0.5, 1): an exact rescaling.

    P is homogeneous, so this changes no camera; it keeps determinants and singular values of a P given at
    any finite non-zero scale (1e-300 to 1e300) away from overflow and underflow.

    Parameters
    ----------
    P : (3, 4) array_like
        Finite entries, not all zero.

    Returns
    -------
    P : (3, 4) float64 ndarray
    """
    P = as_float_array("P", P, (3, 4))
    top = float(np.abs(P).max())
    if top == 0.0:
        raise ValueError("P must have rank 3, got all zeros")
    return np.ldexp(P, -np.frexp(top)[1])


def KRC_from_P(P) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Decompose a finite camera matrix given at any scale into K, R, C.

    ``P ≃ K R [I | −C]``: P may be multiplied by any non-zero scalar, negative included; the result is
    normalised so that K is upper triangular with a positive diagonal and ``K[2, 2] = 1``, and R is a
    rotation (``det R = +1``).

    Parameters
    ----------
    P : (3, 4) array_like
        Finite camera (M = P[:, :3] non-singular).

    Returns
    -------
    K : (3, 3) ndarray, R : (3, 3) ndarray, C : (3,) ndarray

    Examples
    --------
    The seed's Wilibus camera (eq. 24); its printed center is wrong (see README, errata):

    >>> P = [[3, 2, 4, -2], [3, 4, -1, 3], [-1/3, 2/3, 2/3, 1]]
    >>> K, R, C = KRC_from_P(P)
    >>> np.round(K, 12).tolist()
    [[4.0, 2.0, 3.0], [0.0, 5.0, 1.0], [0.0, 0.0, 1.0]]
    >>> np.round(C * 60, 9).tolist()
    [62.0, -85.0, 26.0]
    """
    P = as_P("P", unit_scale_P(P))
    if is_at_infinity(P):
        raise ValueError(
            "P is not a finite camera: M = P[:, :3] is singular (a camera at infinity, e.g. an "
            "OrthographicCamera's P); use center_from_P(P) for its center (d, 0)"
        )
    P = P * np.sign(np.linalg.det(P[:, :3]))
    M = P[:, :3]
    K, R = rq3(M)
    C = -np.linalg.solve(M, P[:, 3])
    return K / K[2, 2], R, C


def center_from_P(P, *, rtol: float = AT_INFINITY_RTOL) -> np.ndarray:
    """Camera center as the right null space of P, homogeneous.

    Parameters
    ----------
    P : (3, 4) array_like
        Camera matrix of rank 3.
    rtol : float
        M counts as singular (a camera at infinity) when its smallest singular value is below
        ``rtol`` times its largest.

    Returns
    -------
    (4,) float64 ndarray
        ``(C, 1)`` for a finite camera, with ``C = −M⁻¹ p4``; ``(d, 0)`` with ``M d = 0`` and
        ``|d| = 1`` for a camera at infinity (the sign of d is that of SVD's null vector).

    Raises
    ------
    ValueError
        If P is not (3, 4), not finite, or of rank < 3.
    """
    P = as_P("P", unit_scale_P(P))
    M = P[:, :3]
    _, s, Vt = np.linalg.svd(M)
    if s[2] > rtol * s[0]:
        return np.append(-np.linalg.solve(M, P[:, 3]), 1.0)
    d = Vt[2] / np.linalg.norm(Vt[2])
    return np.append(d, 0.0)
