"""Position from the limb of an ellipsoidal body: sub-pixel limb points from an image, and the non-iterative
Christian–Robinson solution with its covariance.

Pure float64 NumPy. References: J. A. Christian, "A Tutorial on Horizon-Based Optical Navigation and Attitude
Determination With Space Imaging Systems", IEEE Access 9, 2021 (§V–VI); J. A. Christian and S. B. Robinson,
"Noniterative Horizon-Based Optical Navigation by Cholesky Factorization", J. Guidance, Control, and Dynamics
39(12), 2016.

Solution (:func:`C_from_limb`). The body is ``|D R_b (X − c)| = 1`` with ``D = diag(1/a, 1/b, 1/c)``
(:class:`warpcam.geometry.Ellipsoid`). Each limb pixel's line of sight, taken to the body's scaled frame where
the body is the unit sphere, ``s'_i = D R_b Rᵀ K⁻¹ x̃_i`` (normalised to ``ŝ'_i``), is tangent to that sphere;
with ``r' = D R_b (C − c)`` the camera in the scaled frame, tangency means
``ŝ'_i · (−r') = √(|r'|² − 1)`` for every i, i.e. with ``n = −r' / √(|r'|² − 1)`` the linear system

.. math:: H \\mathbf n = \\mathbf 1, \\qquad H = [\\hat{\\mathbf s}'_1, \\dots, \\hat{\\mathbf s}'_N]^T

solved by (weighted) least squares, and then
:math:`\\mathbf r' = -(\\mathbf n^T\\mathbf n - 1)^{-1/2}\\,\\mathbf n`, ``C = c + R_bᵀ D⁻¹ r'``. No iteration and
no initial guess. Covariance: pixel noise σ moves ``ŝ'_i`` by ``J_i = σ (I − ŝ'ŝ'ᵀ)/|s'| · D R_b Rᵀ K⁻¹[:, :2]``;
each residual ``ŝ'_iᵀ n − 1`` then has variance ``nᵀ J_i J_iᵀ n``, giving weights ``w_i``,
``P_n = (Hᵀ W H)⁻¹`` and, through ``∂r'/∂n = −(nᵀn − 1)^{-1/2} (I − n nᵀ/(nᵀn − 1))``, the covariance of C.
"""

from __future__ import annotations

import math

import numpy as np

from ..geometry.bodies import Ellipsoid
from ..geometry.camera import as_K
from ..geometry.checks import as_float_array, as_rotation
from .landmarks import PositionSolution
from .rays import bearings_from_pixels


def _scaled_lines_of_sight(K, R, body: Ellipsoid, x: np.ndarray):
    A = (body.S @ R.T) @ np.linalg.inv(K)  # pixel (homogeneous) → scaled-frame line of sight
    s = np.column_stack([x, np.ones(len(x))]) @ A.T
    ns = np.linalg.norm(s, axis=1)
    return s / ns[:, None], ns, A


def C_from_limb(K, R, x_px, body: Ellipsoid, *, sigma_px: float | None = None) -> PositionSolution:
    """Camera center from N ≥ 3 limb points of an ellipsoid (Christian–Robinson; see the module docstring).

    Parameters
    ----------
    K : (3, 3) array_like
    R : (3, 3) array_like
        World → camera rotation (known attitude).
    x_px : (N, 2) array_like
        Limb pixels (warpcam's convention), spread along the limb (an arc, not a cluster).
    body : Ellipsoid
        Body shape and pose in world coordinates (e.g. :data:`warpcam.geometry.WGS84`).
    sigma_px : float, optional
        Limb-point noise σ (pixels, each coordinate): gives the covariance of C and weights the fit.

    Returns
    -------
    PositionSolution
        ``C`` in world units, ``covariance`` (3, 3) or None, ``rms_px`` the RMS distance of the limb points
        to the fitted limb, pixels (``(ŝ'ᵀn − 1) / |nᵀ ∂ŝ'/∂x|``).
    """
    K = as_K(K)
    R = as_rotation("R", R, atol=1e-6)
    if not isinstance(body, Ellipsoid):
        raise TypeError(f"body must be an Ellipsoid, got {type(body).__name__}")
    x = as_float_array("x_px", x_px, (None, 2))
    if len(x) < 3:
        raise ValueError(f"the limb needs at least 3 points, got {len(x)}")
    H, ns, A = _scaled_lines_of_sight(K, R, body, x)
    if np.linalg.matrix_rank(H, tol=1e-9) < 3:
        raise ValueError("the limb points are collinear in the image (or repeated): the limb is undetermined")
    n = np.linalg.lstsq(H, np.ones(len(H)), rcond=None)[0]
    P = np.eye(3)[None] - H[:, :, None] * H[:, None, :]
    J1 = (P / ns[:, None, None]) @ A[:, :2]  # (N, 3, 2): dŝ'/d(pixel)
    w = np.ones(len(H))
    if sigma_px is not None:
        sig = float(sigma_px)
        if not sig > 0:
            raise ValueError(f"sigma_px must be positive, got {sigma_px}")
        for _ in range(2):  # weights 1/var(ŝ'ᵀn − 1) from the current n, then re-solve
            gi = np.einsum("i,nij->nj", n, J1)
            w = 1.0 / (sig**2 * np.sum(gi * gi, axis=1))
            n = np.linalg.solve(H.T @ (w[:, None] * H), H.T @ w)
    nn = n @ n
    if not nn > 1.0:
        raise ValueError(f"the limb points are not tangent to the body from outside (|n|² = {nn:.6g} ≤ 1): "
                         "check the attitude, the body and the points")
    rp = -n / math.sqrt(nn - 1.0)
    C = body.center + body.R_body.T @ (rp * body.radii)
    gi = np.einsum("i,nij->nj", n, J1)
    res_px = (H @ n - 1.0) / np.linalg.norm(gi, axis=1)  # distance to the fitted limb, pixels
    cov = None
    if sigma_px is not None:
        Pn = np.linalg.inv(H.T @ (w[:, None] * H))
        Jr = -(np.eye(3) - np.outer(n, n) / (nn - 1.0)) / math.sqrt(nn - 1.0)
        G = body.R_body.T @ np.diag(body.radii) @ Jr
        cov = G @ Pn @ G.T
    return PositionSolution(C=C, covariance=cov, rms_px=float(np.sqrt(np.mean(res_px**2))))


#: Systematic offset of limb points found in an image (:func:`limb_points_from_image`) from the true limb, in
#: pixels: on Lambertian renders the half-level crossing sits 0.1–0.15 px inside (the brightness falls to 0 at
#: a limb lit from behind the camera). One shift of all points together, so it moves C along the range.
LIMB_EDGE_BIAS_PX = 0.15


def C_from_limb_robust(K, R, x_px, body: Ellipsoid, *, sigma_px: float, inlier_px: float | None = None,
                       trials: int = 200, min_inlier_fraction: float = 0.5, max_rms_sigma: float = 3.0,
                       bias_px: float = 0.0, seed: int = 0) -> tuple[PositionSolution, np.ndarray]:
    """:func:`C_from_limb` on the points that lie on one limb: other edges among image limb points (the
    terminator of a crescent, noise) are rejected by consensus.

    Triples of points drawn at random (``seed``: reproducible) each give a C; the C with the most points within
    ``inlier_px`` (default ``max(1, 5 σ)``) of its limb wins, and the fit is repeated on its inliers until they
    stop changing. ``bias_px``: the σ of an offset common to all points along the limb's normal
    (:data:`LIMB_EDGE_BIAS_PX` for points from an image), added to the covariance as a consider term
    ``s sᵀ bias_px²`` with ``s = ∂C/∂(offset)`` (random pixel noise averages out over the points, a common
    offset does not).

    Returns
    -------
    solution : PositionSolution
        Of the inliers (``sigma_px``-weighted, with its covariance).
    inliers : (N,) bool

    Raises
    ------
    ValueError
        Fewer than ``min_inlier_fraction`` of the points (or 10) on one limb, or their RMS distance to it above
        ``max_rms_sigma`` · σ: the points are not one limb (the terminator, a wrong attitude or body), and a
        position from them would be wrong with a confident covariance.
    """
    x = as_float_array("x_px", x_px, (None, 2))
    sig = float(sigma_px)
    if not sig > 0:
        raise ValueError(f"sigma_px must be positive, got {sigma_px}")
    tol = max(1.0, 5.0 * sig) if inlier_px is None else float(inlier_px)
    if len(x) < 10:
        raise ValueError(f"the limb needs at least 10 points for a robust fit, got {len(x)}")
    rng = np.random.default_rng(seed)
    best = np.zeros(len(x), bool)
    for _ in range(trials):
        tri = rng.choice(len(x), 3, replace=False)
        try:
            C = C_from_limb(K, R, x[tri], body).C
            d = limb_distance_px(K, R, C, body, x)
        except ValueError:  # collinear, not tangent from outside, inside the body: no model
            continue
        inl = np.abs(d) < tol
        if inl.sum() > best.sum():
            best = inl
    need = max(10, min_inlier_fraction * len(x))
    sol = None  # the fit of the inliers ``best``, once it has them
    for _ in range(10):
        if best.sum() < need:
            break
        sol = C_from_limb(K, R, x[best], body, sigma_px=sig)
        inl = np.abs(limb_distance_px(K, R, sol.C, body, x)) < tol
        if np.array_equal(inl, best):
            break
        best, sol = inl, None
    n_in = int(best.sum())
    if n_in < need:
        raise ValueError(f"only {n_in} of {len(x)} limb points lie on one limb (within {tol:g} px): the points are "
                         "not one sunlit limb (the terminator of a crescent, another edge, a wrong attitude or body)")
    if sol is None:
        sol = C_from_limb(K, R, x[best], body, sigma_px=sig)
    if sol.rms_px > max_rms_sigma * sig:
        raise ValueError(f"the limb points fit the limb with an RMS of {sol.rms_px:.3g} px against σ = {sig:g} px: "
                         "not one limb, or σ too small for this image")
    if bias_px > 0:
        xi, eps = x[best], 1e-3
        d0 = limb_distance_px(K, R, sol.C, body, xi)
        grad = np.column_stack([limb_distance_px(K, R, sol.C, body, xi + [eps, 0.0]) - d0,
                                limb_distance_px(K, R, sol.C, body, xi + [0.0, eps]) - d0]) / eps
        normal = grad / np.linalg.norm(grad, axis=1, keepdims=True)  # outwards, unit, in pixels
        shifted = C_from_limb(K, R, xi + eps * normal, body, sigma_px=sig).C
        sens = (shifted - sol.C) / eps
        sol = PositionSolution(C=sol.C, covariance=sol.covariance + np.outer(sens, sens) * bias_px**2,
                               rms_px=sol.rms_px)
    return sol, best


def limb_distance_px(K, R, C, body: Ellipsoid, x_px) -> np.ndarray:
    """(N,) signed distance (pixels, to first order; + outside) of pixels from the limb of ``body`` seen from C:
    ``(ŝ'ᵀ n − 1) / |nᵀ ∂ŝ'/∂x|`` with ``n = −r'/√(|r'|² − 1)`` (the quantities of :func:`C_from_limb`)."""
    K = as_K(K)
    R = as_rotation("R", R, atol=1e-6)
    x = as_float_array("x_px", x_px, (None, 2))
    rp = body.S @ (as_float_array("C", C, (3,)) - body.center)
    if not rp @ rp > 1:
        raise ValueError("the camera is inside the body")
    n = -rp / math.sqrt(rp @ rp - 1.0)
    H, ns, A = _scaled_lines_of_sight(K, R, body, x)
    J1 = ((np.eye(3)[None] - H[:, :, None] * H[:, None, :]) / ns[:, None, None]) @ A[:, :2]
    return (H @ n - 1.0) / np.linalg.norm(np.einsum("i,nij->nj", n, J1), axis=1)


def limb_points_from_body(K, R, C, body: Ellipsoid, n: int, width: int, height: int) -> np.ndarray:
    """(M, 2) exact limb pixels of ``body`` seen from C (the tangent circle sampled at n angles; those on the
    image kept): the reference for :func:`C_from_limb` and its tests.

    In the scaled frame the limb is the circle ``{X' : |X'| = 1, X'·r' = 1}``: center ``r'/|r'|²``, radius
    ``√(1 − 1/|r'|²)``.
    """
    K = as_K(K)
    R = as_rotation("R", R, atol=1e-6)
    C = as_float_array("C", C, (3,))
    rp = body.S @ (C - body.center)
    r2 = rp @ rp
    if not r2 > 1:
        raise ValueError("the camera is inside the body")
    u = rp / math.sqrt(r2)
    a = np.cross(u, [1.0, 0, 0] if abs(u[0]) < 0.9 else [0, 1.0, 0])
    a /= np.linalg.norm(a)
    b = np.cross(u, a)
    t = np.linspace(0, 2 * np.pi, int(n), endpoint=False)
    rho = math.sqrt(1 - 1 / r2)
    Xp = rp / r2 + rho * (np.cos(t)[:, None] * a + np.sin(t)[:, None] * b)
    X = body.center + (Xp * body.radii) @ body.R_body
    p = (X - C) @ R.T @ K.T
    xy = p[:, :2] / p[:, 2:3]
    on = (p[:, 2] > 0) & (xy[:, 0] >= 0) & (xy[:, 0] < width) & (xy[:, 1] >= 0) & (xy[:, 1] < height)
    return xy[on]


def _bilinear(img: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Bilinear samples at continuous pixel coordinates (centers at +0.5), clamped at the border."""
    H, W = img.shape
    fx = np.clip(x - 0.5, 0, W - 1.000001)
    fy = np.clip(y - 0.5, 0, H - 1.000001)
    i0, j0 = np.floor(fx).astype(np.int64), np.floor(fy).astype(np.int64)
    tx, ty = fx - i0, fy - j0
    return ((img[j0, i0] * (1 - tx) + img[j0, i0 + 1] * tx) * (1 - ty)
            + (img[j0 + 1, i0] * (1 - tx) + img[j0 + 1, i0 + 1] * tx) * ty)


def limb_points_from_image(image, sun_direction_cam, K, *, threshold: float | None = None,
                           half_width_px: float = 4.0, step_px: float = 0.25, min_lit_cos: float = 0.3) -> np.ndarray:
    """(N, 2) sub-pixel points on the sun-lit limb of a bright body on a dark sky.

    1. Threshold (default: half the 99th percentile of the pixels above 5 % of the maximum); the boundary
       pixels of the bright region are the coarse edge.
    2. Keep the **lit limb**: boundary pixels on the sun's side of the bright region's centroid,
       ``(p − c)·û > min_lit_cos |p − c|`` with û the image direction towards the sun (this drops the
       terminator below 90° of phase, where it lies on the far side), and where the brightness falls off
       towards the sun, ``ĝ·û > min_lit_cos`` with ĝ the unit bright → dark direction (minus the intensity
       gradient: the terminator's falls off away from the sun, which drops it from crescents too). With the
       sun behind the camera (a full disc) every boundary pixel is limb. What is left of other edges
       (noise, a crescent's horns) is for :func:`C_from_limb_robust` to reject.
    3. Sub-pixel: along the intensity gradient through each pixel, the profile is sampled every ``step_px``
       over ± ``half_width_px`` (bilinear); the edge is where it crosses halfway between the mean inside level
       (the inner 40 % of the profile) and the mean outside level (the outer 40 %), by linear interpolation.

    Parameters
    ----------
    image : (H, W) array_like
    sun_direction_cam : (3,) array_like
        Direction towards the sun in the camera frame.
    K : (3, 3) array_like
    """
    img = np.asarray(image, dtype=np.float64)
    if img.ndim != 2 or min(img.shape) < 8:
        raise ValueError(f"image must be a (H, W) array of at least 8 × 8 pixels, got shape {img.shape}")
    if not np.all(np.isfinite(img)):
        raise ValueError("image must be finite")
    s = as_float_array("sun_direction_cam", sun_direction_cam, (3,))
    K = as_K(K)
    if threshold is None:
        top = img.max()
        lit = img[img > 0.05 * top]
        if top <= 0 or lit.size == 0:
            raise ValueError("the image has no bright body (all pixels ≤ 0)")
        threshold = 0.5 * np.percentile(lit, 99)
    m = img > threshold
    inner = m.copy()
    inner[1:, :] &= m[:-1, :]
    inner[:-1, :] &= m[1:, :]
    inner[:, 1:] &= m[:, :-1]
    inner[:, :-1] &= m[:, 1:]
    edge = m & ~inner
    edge[[0, -1], :] = False
    edge[:, [0, -1]] = False
    jj, ii = np.nonzero(edge)
    if len(jj) < 3:
        raise ValueError("found no limb in the image (no boundary of a bright region)")
    yy, xx = np.nonzero(m)
    c = np.array([xx.mean(), yy.mean()]) + 0.5
    # image direction towards the sun at c: d/dε of the projection of (ray(c) + ε s)
    ray = bearings_from_pixels(K, c[None])[0]
    p0, p1 = K @ ray, K @ (ray + 1e-3 * s / np.linalg.norm(s) * np.linalg.norm(ray))
    u = p1[:2] / p1[2] - p0[:2] / p0[2]
    along = np.linalg.norm(u) <= 1e-9 * np.linalg.norm(p0[:2] / p0[2])  # the sun on the line of sight
    s_hat = s / np.linalg.norm(s)
    if along and s_hat @ ray > 0:
        raise ValueError("the sun is behind the body, along the line of sight: no lit limb in view")
    p = np.column_stack([ii, jj]) + 0.5
    gy, gx = np.gradient(img)
    g = -np.column_stack([gx[jj, ii], gy[jj, ii]])  # bright → dark: outwards at the limb
    gn = np.linalg.norm(g, axis=1)
    ok = gn > 0
    p, g = p[ok], g[ok] / gn[ok, None]
    if not along:  # else a full disc: the sun behind the camera lights the whole limb
        u /= np.linalg.norm(u)
        d = p - c
        lit = (d @ u > min_lit_cos * np.linalg.norm(d, axis=1)) & (g @ u > min_lit_cos)
        p, g = p[lit], g[lit]
    t = np.arange(-half_width_px, half_width_px + step_px / 2, step_px)
    X = p[:, None, 0] + t[None, :] * g[:, None, 0]
    Y = p[:, None, 1] + t[None, :] * g[:, None, 1]
    prof = _bilinear(img, X.ravel(), Y.ravel()).reshape(X.shape)
    k = max(1, int(0.4 * len(t)))
    half = 0.5 * (prof[:, :k].mean(axis=1) + prof[:, -k:].mean(axis=1))
    above = prof >= half[:, None]
    # first sample after which the profile stays below half: crossing between idx−1 and idx
    cross = np.where(above[:, :-1] & ~above[:, 1:])
    first = np.full(len(p), -1)
    for r, cidx in zip(*cross, strict=True):
        if first[r] < 0:
            first[r] = cidx
    valid = first >= 0
    r = np.flatnonzero(valid)
    i0 = first[r]
    v0, v1 = prof[r, i0], prof[r, i0 + 1]
    frac = (v0 - half[r]) / np.where(v0 != v1, v0 - v1, 1.0)
    tt = t[i0] + frac * step_px
    return p[r] + tt[:, None] * g[r]
