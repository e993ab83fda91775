"""Camera resection: P from 2D–3D correspondences (normalised DLT), and pose with K known (P3P + Gauss–Newton).

Pure float64 NumPy. Pixels follow warpcam's convention (top-left corner origin, pixel centers at +0.5);
``x_cam = R (X − C)``.

References
----------
- R. Hartley and A. Zisserman, *Multiple View Geometry in Computer Vision*, 2nd ed., CUP 2004: §7.1 (DLT),
  Algorithm 4.2 (normalisation), §6.2 (K, R, C from P).
- R. M. Haralick, C.-N. Lee, K. Ottenberg and M. Nölle, "Review and analysis of solutions of the three
  point perspective pose estimation problem", IJCV 13(3), 1994 (Grunert's solution, §2.1).
- B. K. P. Horn, "Closed-form solution of absolute orientation using unit quaternions", JOSA A 4(4), 1987
  (here via the equivalent SVD form).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ..geometry.camera import as_K
from ..geometry.checks import as_float_array, as_rotation
from ..geometry.decompose import KRC_from_P
from ..geometry.rotation_formats import R_from_rotvec
from .rays import bearings_from_pixels
from .wahba import _R_svd, cross_matrix


def _correspondences(x_px, X, n_min: int) -> tuple[np.ndarray, np.ndarray]:
    x = as_float_array("x_px", x_px, (None, 2))
    X = as_float_array("X", X, (None, 3))
    if len(x) != len(X):
        raise ValueError(f"x_px and X must have the same number of rows, got {len(x)} and {len(X)}")
    if len(x) < n_min:
        raise ValueError(f"need at least {n_min} correspondences, got {len(x)}")
    return x, X


def _similarity(pts: np.ndarray) -> np.ndarray:
    """Hartley normalisation: centroid to 0, mean distance √d."""
    d = pts.shape[1]
    c = pts.mean(axis=0)
    s = np.sqrt(d) / max(np.mean(np.linalg.norm(pts - c, axis=1)), 1e-300)
    T = np.eye(d + 1)
    T[:d, :d] *= s
    T[:d, d] = -s * c
    return T


def P_from_correspondences(x_px, X) -> np.ndarray:
    """(3, 4) camera matrix from N ≥ 6 correspondences by the normalised DLT (H&Z Algorithm 7.1), |P| = 1.

    Each correspondence gives two rows of ``A p = 0``:
    ``[X̃ᵀ, 0ᵀ, −u X̃ᵀ]`` and ``[0ᵀ, X̃ᵀ, −v X̃ᵀ]``, solved in normalised coordinates (image points to
    centroid 0 and mean distance √2, world points to mean distance √3) and denormalised,
    ``P = T⁻¹ P̂ U``. Minimises the algebraic error; points must not be coplanar (ValueError).

    Parameters
    ----------
    x_px : (N, 2) array_like
        Pixels.
    X : (N, 3) array_like
        World points.
    """
    x, X = _correspondences(x_px, X, 6)
    T, U = _similarity(x), _similarity(X)
    xn = x @ T[:2, :2].T + T[:2, 2]
    Xh = np.hstack([X @ U[:3, :3].T + U[:3, 3], np.ones((len(X), 1))])
    if np.linalg.matrix_rank(Xh, tol=1e-9) < 4:
        raise ValueError("the world points are coplanar (or collinear): the DLT needs points spanning 3-D")
    n = len(x)
    A = np.zeros((2 * n, 12))
    A[0::2, 0:4] = Xh
    A[0::2, 8:12] = -xn[:, :1] * Xh
    A[1::2, 4:8] = Xh
    A[1::2, 8:12] = -xn[:, 1:] * Xh
    _, s, Vt = np.linalg.svd(A)
    if s[-2] <= 1e-12 * s[0]:
        raise ValueError("the correspondences do not determine P (a critical configuration)")
    P = np.linalg.solve(T, Vt[-1].reshape(3, 4) @ U)
    return P / np.linalg.norm(P)


def KRC_from_correspondences(x_px, X) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K, R, C of the camera seeing ``X`` at ``x_px``: :func:`P_from_correspondences` then :func:`KRC_from_P`."""
    return KRC_from_P(P_from_correspondences(x_px, X))


def _RC_from_aligned(Y: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R, C with ``Y_i = R (X_i − C)`` in the least-squares sense (absolute orientation, no scale)."""
    yc, xc = Y.mean(axis=0), X.mean(axis=0)
    R = _R_svd((Y - yc).T @ (X - xc))
    return R, xc - R.T @ yc


#: Largest imaginary part, relative, of a quartic root tried as real in P3P (a near-planar scene's double root
#: turns complex under noise), and the largest law-of-cosines residual, relative to a² + b² + c², of the
#: polished distances kept (a root that is no near-double root does not polish to a solution).
NEAR_REAL = 0.05
NEAR_SOLUTION = 1e-4
#: Points spread over the image whose triples P3P tries in :func:`pose_from_correspondences`.
P3P_SPREAD_POINTS = 6


def poses_from_three_points(bearings, X) -> list[tuple[np.ndarray, np.ndarray]]:
    """Grunert's P3P: up to four (R, C) placing three world points on three unit bearings (where noise has
    turned a double root complex, its real part polished: the points within about the noise of the bearings).

    With ``a = |X₂ − X₃|, b = |X₁ − X₃|, c = |X₁ − X₂|`` and the cosines of the angles between bearings
    (α between 2 and 3, β between 1 and 3, γ between 1 and 2), the distances along the rays
    ``s₂ = u s₁, s₃ = v s₁`` satisfy a quartic in v (Haralick et al. 1994, eq. 8–9), then
    ``s₁² = c² / (1 + u² − 2u cos γ)``; R, C follow by absolute orientation.

    Parameters
    ----------
    bearings : (3, 3) array_like
        Unit directions in the camera frame (normalised here), one per row.
    X : (3, 3) array_like
        World points, not collinear.
    """
    j = as_float_array("bearings", bearings, (3, 3))
    j = j / np.linalg.norm(j, axis=1, keepdims=True)
    X = as_float_array("X", X, (3, 3))
    a2 = np.sum((X[1] - X[2]) ** 2)
    b2 = np.sum((X[0] - X[2]) ** 2)
    c2 = np.sum((X[0] - X[1]) ** 2)
    if min(a2, b2, c2) == 0 or np.linalg.norm(np.cross(X[1] - X[0], X[2] - X[0])) <= 1e-12 * (a2 + b2 + c2):
        raise ValueError("the three world points must be distinct and not collinear")
    ca, cb, cg = j[1] @ j[2], j[0] @ j[2], j[0] @ j[1]
    p = (a2 - c2) / b2
    q = (a2 + c2) / b2
    A4 = (p - 1) ** 2 - 4 * c2 / b2 * ca**2
    A3 = 4 * (p * (1 - p) * cb - (1 - q) * ca * cg + 2 * c2 / b2 * ca**2 * cb)
    A2 = 2 * (p**2 - 1 + 2 * p**2 * cb**2 + 2 * (b2 - c2) / b2 * ca**2 - 4 * q * ca * cb * cg
              + 2 * (b2 - a2) / b2 * cg**2)
    A1 = 4 * (-p * (1 + p) * cb + 2 * a2 / b2 * cg**2 * cb - (1 - q) * ca * cg)
    A0 = (1 + p) ** 2 - 4 * a2 / b2 * cg**2
    out = []
    for v in np.roots([A4, A3, A2, A1, A0]):
        # a real double root (near-planar scenes) becomes a complex pair under pixel noise: keep it (polished
        # below, and every hypothesis is scored by its reprojection error on all points)
        if abs(v.imag) > NEAR_REAL * max(1.0, abs(v)) or v.real <= 0:
            continue
        v = v.real
        den = 2 * (cg - v * ca)
        if den == 0:
            continue
        u = ((-1 + p) * v**2 - 2 * p * cb * v + 1 + p) / den
        d = 1 + u * u - 2 * u * cg
        if u <= 0 or d <= 0:
            continue
        s = _polish_distances(np.sqrt(c2 / d) * np.array([1.0, u, v]), a2, b2, c2, ca, cb, cg)
        s1, s2, s3 = s
        res = np.abs([s2 * s2 + s3 * s3 - 2 * s2 * s3 * ca - a2, s1 * s1 + s3 * s3 - 2 * s1 * s3 * cb - b2,
                      s1 * s1 + s2 * s2 - 2 * s1 * s2 * cg - c2])
        if np.any(s <= 0) or not res.max() <= NEAR_SOLUTION * (a2 + b2 + c2):
            continue  # a complex root that is no (near) double root: no pose
        Y = j * s[:, None]
        out.append(_RC_from_aligned(Y, X))
    return out


def _polish_distances(s, a2, b2, c2, ca, cb, cg, iterations: int = 4) -> np.ndarray:
    """Newton steps on the three law-of-cosines equations for the ray distances (s₁, s₂, s₃): the quartic's
    roots from ``np.roots`` lose digits when roots crowd together."""
    for _ in range(iterations):
        s1, s2, s3 = s
        f = np.array([s2 * s2 + s3 * s3 - 2 * s2 * s3 * ca - a2,
                      s1 * s1 + s3 * s3 - 2 * s1 * s3 * cb - b2,
                      s1 * s1 + s2 * s2 - 2 * s1 * s2 * cg - c2])
        J = np.array([[0.0, 2 * s2 - 2 * s3 * ca, 2 * s3 - 2 * s2 * ca],
                      [2 * s1 - 2 * s3 * cb, 0.0, 2 * s3 - 2 * s1 * cb],
                      [2 * s1 - 2 * s2 * cg, 2 * s2 - 2 * s1 * cg, 0.0]])
        try:
            step = np.linalg.solve(J, f)
        except np.linalg.LinAlgError:
            break
        if not np.all(np.isfinite(step)):
            break
        s = s - step
    return s


@dataclass(frozen=True)
class PoseSolution:
    """A camera pose ``x_cam = R (X − C)`` with its reprojection statistics.

    Attributes
    ----------
    R : (3, 3) float64
    C : (3,) float64
    covariance : (6, 6) float64 or None
        Covariance of (δθ, δC) (camera-frame rotation vector, rad; center, world units), from
        ``σ² (JᵀJ)⁻¹`` with the given pixel σ.
    rms_px : float
        RMS reprojection error.
    iterations : int
    """

    R: np.ndarray
    C: np.ndarray
    covariance: np.ndarray | None
    rms_px: float
    iterations: int


def _residuals_and_jacobian(K, R, C, x, X) -> tuple[np.ndarray, np.ndarray]:
    Y = (X - C) @ R.T
    p = Y @ K.T
    uv = p[:, :2] / p[:, 2:3]
    r = (uv - x).ravel()
    n = len(x)
    # d uv / d Y = (1/p₂) [K₀ − u K₂; K₁ − v K₂]
    dU = (K[None, :2, :] - uv[:, :, None] * K[None, 2:3, :]) / p[:, 2, None, None]  # (n, 2, 3)
    J = np.empty((n, 2, 6))
    for i in range(n):  # dY/dδθ = −[Y]ₓ, dY/dC = −R
        J[i, :, :3] = dU[i] @ -cross_matrix(Y[i])
        J[i, :, 3:] = dU[i] @ -R
    return r, J.reshape(2 * n, 6)


def refine_pose(K, R, C, x_px, X, *, sigma_px: float | None = None, max_iterations: int = 30) -> PoseSolution:
    """Gauss–Newton (Levenberg–Marquardt damped) on the reprojection error over rotation and center.

    Parameters
    ----------
    K : (3, 3) array_like
    R : (3, 3) array_like
        Initial world → camera rotation.
    C : (3,) array_like
        Initial center.
    x_px : (N, 2) array_like
    X : (N, 3) array_like
        N ≥ 3 correspondences, all in front of the camera.
    sigma_px : float, optional
        Pixel noise σ for the covariance.
    """
    K = as_K(K)
    R = as_rotation("R", R, atol=1e-6)
    C = as_float_array("C", C, (3,))
    x, X = _correspondences(x_px, X, 3)
    r, J = _residuals_and_jacobian(K, R, C, x, X)
    cost = r @ r
    lam = 1e-6
    it = 0
    while it < max_iterations:
        it += 1
        H = J.T @ J
        g = J.T @ r
        step = -np.linalg.solve(H + lam * np.diag(np.diag(H)), g)
        dR = R_from_rotvec(step[:3])
        R_new, C_new = dR @ R, C + step[3:]
        r_new, J_new = _residuals_and_jacobian(K, R_new, C_new, x, X)
        c_new = r_new @ r_new
        if c_new <= cost:
            R, C, r, J = R_new, C_new, r_new, J_new
            done = cost - c_new <= 1e-14 * max(cost, 1e-300) or np.abs(step).max() < 1e-15
            cost, lam = c_new, max(lam / 10, 1e-12)
            if done:
                break
        else:
            lam *= 10
            if lam > 1e8:
                break
    cov = None
    if sigma_px is not None:
        cov = float(sigma_px) ** 2 * np.linalg.inv(J.T @ J)
    return PoseSolution(R=R, C=C, covariance=cov, rms_px=float(np.sqrt(cost / len(x))), iterations=it)


def pose_from_correspondences(K, x_px, X, *, sigma_px: float | None = None) -> PoseSolution:
    """Camera pose R, C with K known from N ≥ 4 correspondences: P3P on every triple of up to
    :data:`P3P_SPREAD_POINTS` points spread over the image (farthest-point order), the hypothesis with the
    smallest reprojection error on all points, then :func:`refine_pose`.

    Parameters
    ----------
    K : (3, 3) array_like
    x_px : (N, 2) array_like
    X : (N, 3) array_like
    sigma_px : float, optional
        Pixel σ for the covariance.
    """
    K = as_K(K)
    x, X = _correspondences(x_px, X, 4)
    j = bearings_from_pixels(K, x)
    # Well-spread points: the farthest pair in the image, the one farthest from their line, then farthest-point
    # order; P3P on each of their triples (one noisy or near-degenerate triple can miss the pose)
    i0 = int(np.argmax(np.linalg.norm(x - x.mean(axis=0), axis=1)))
    i1 = int(np.argmax(np.linalg.norm(x - x[i0], axis=1)))
    d = x[i1] - x[i0]
    spread = [i0, i1, int(np.argmax(np.abs(d[0] * (x[:, 1] - x[i0, 1]) - d[1] * (x[:, 0] - x[i0, 0]))))]
    gap = np.min(np.linalg.norm(x[:, None] - x[spread][None], axis=2), axis=1)
    while len(spread) < min(P3P_SPREAD_POINTS, len(x)) and gap.max() > 0:
        spread.append(int(np.argmax(gap)))
        gap = np.minimum(gap, np.linalg.norm(x - x[spread[-1]], axis=1))
    best = None
    for tri in itertools.combinations(spread, 3):
        try:
            poses = poses_from_three_points(j[list(tri)], X[list(tri)])
        except ValueError:  # collinear world points
            continue
        for R, C in poses:
            Y = (X - C) @ R.T
            if np.any(Y[:, 2] <= 0):
                continue
            p = Y @ K.T
            err = np.sum((p[:, :2] / p[:, 2:3] - x) ** 2)
            if best is None or err < best[0]:
                best = (err, R, C)
    if best is None:
        raise ValueError("P3P found no pose with all points in front of the camera")
    return refine_pose(K, best[1], best[2], x, X, sigma_px=sigma_px)


__all__ = [
    "KRC_from_correspondences",
    "P_from_correspondences",
    "PoseSolution",
    "pose_from_correspondences",
    "poses_from_three_points",
    "refine_pose",
]
