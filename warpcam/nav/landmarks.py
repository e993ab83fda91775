"""Position from landmarks with the attitude known: linear least squares, Gauss–Newton, covariance, one landmark.

Pure float64 NumPy. The camera is ``P = K R [I | −C]`` with K and R known and C unknown; landmark i at world
point ``X_i`` is seen at pixel ``x_i`` (warpcam's convention), ``x̃_i = (u_i, v_i, 1)``.

- **Two or more landmarks** (linear): ``x̃_i ≃ K R (X_i − C)`` means ``[x̃_i]ₓ K R (X_i − C) = 0``, three rows
  of rank two per landmark, linear in C:

  .. math:: [\\tilde{\\mathbf x}_i]_\\times K R \\, C = [\\tilde{\\mathbf x}_i]_\\times K R \\, X_i

  stacked and solved by least squares (in the unit-bearing form, see :func:`C_from_landmarks_linear`). Then
  Gauss–Newton on the reprojection error gives the
  maximum-likelihood C for Gaussian pixel noise and its covariance ``σ² (JᵀJ)⁻¹``.
- **One landmark** fixes only the ray ``C = X − λ d``, ``d = Rᵀ K⁻¹ x̃ / |K⁻¹ x̃|``, λ > 0 — the seed paper's
  eq. 29–30 drop this scale (README, "Where the seed paper is wrong", item 3). With a known range λ = ρ,
  or a known altitude h above a body (λ solving ``height(X − λ d) = h``), C follows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry.bodies import Ellipsoid, radii_of_curvature
from ..geometry.camera import as_K
from ..geometry.checks import as_float_array, as_rotation
from .rays import bearings_from_pixels
from .wahba import cross_matrix


@dataclass(frozen=True)
class PositionSolution:
    """A camera center and its covariance.

    Attributes
    ----------
    C : (3,) float64
        Camera center, world units.
    covariance : (3, 3) float64 or None
        Covariance of C (world units²), None without a pixel σ.
    rms_px : float
        RMS reprojection error (0 for one landmark).
    """

    C: np.ndarray
    covariance: np.ndarray | None
    rms_px: float


def _inputs(K, R, x_px, X, n_min: int):
    K = as_K(K)
    R = as_rotation("R", R, atol=1e-6)
    x = as_float_array("x_px", x_px, (None, 2))
    X = as_float_array("X", X, (None, 3))
    if len(x) != len(X):
        raise ValueError(f"x_px and X must have the same number of rows, got {len(x)} and {len(X)}")
    if len(x) < n_min:
        raise ValueError(f"need at least {n_min} landmarks, got {len(x)}")
    return K, R, x, X


def rays_from_pixels(K, R, x_px) -> np.ndarray:
    """(N, 3) unit world directions of the rays through pixels: ``d = Rᵀ K⁻¹ x̃ / |K⁻¹ x̃|``."""
    return bearings_from_pixels(K, x_px) @ as_rotation("R", R, atol=1e-6)


def C_from_landmarks_linear(K, R, x_px, X) -> np.ndarray:
    """(3,) camera center from N ≥ 2 landmarks by linear least squares on ``[x̃_i]ₓ K R (X_i − C) = 0``.

    Solved in the equivalent unit-bearing form ``[b_i]ₓ R (X_i − C) = 0``, ``b_i = K⁻¹ x̃_i / |K⁻¹ x̃_i|``
    (``[x̃]ₓ K = det K · K⁻ᵀ [K⁻¹ x̃]ₓ``, so the two differ by an invertible factor per landmark): each row is
    then an angle times the landmark's distance, independent of the pixel scale. ValueError if the rays are
    parallel (all landmarks on one ray).
    """
    K, R, x, X = _inputs(K, R, x_px, X, 2)
    b = bearings_from_pixels(K, x)
    A = np.concatenate([cross_matrix(bi) @ R for bi in b])
    y = np.concatenate([cross_matrix(bi) @ (R @ Xi) for bi, Xi in zip(b, X, strict=True)])
    s = np.linalg.svd(A, compute_uv=False)
    if s[-1] <= 1e-10 * s[0]:
        raise ValueError("the landmarks' rays are parallel (one ray): the position along it is undetermined; "
                         "pass a range or an altitude with one landmark")
    return np.linalg.lstsq(A, y, rcond=None)[0]


def _reprojection(K, R, C, x, X):
    Y = (X - C) @ R.T
    p = Y @ K.T
    uv = p[:, :2] / p[:, 2:3]
    dU = (K[None, :2, :] - uv[:, :, None] * K[None, 2:3, :]) / p[:, 2, None, None]
    J = -(dU @ R)  # d uv / dC, (n, 2, 3)
    return (uv - x).ravel(), J.reshape(-1, 3), p[:, 2]


def C_from_landmarks(K, R, x_px, X, *, sigma_px: float | None = None, max_iterations: int = 20) -> PositionSolution:
    """Maximum-likelihood camera center from N ≥ 2 landmarks: linear start, Gauss–Newton on reprojection.

    Parameters
    ----------
    K : (3, 3) array_like
    R : (3, 3) array_like
        World → camera rotation (known attitude).
    x_px : (N, 2) array_like
        Pixels of the landmarks.
    X : (N, 3) array_like
        World positions of the landmarks.
    sigma_px : float, optional
        Pixel noise σ (each coordinate): gives ``covariance = σ² (JᵀJ)⁻¹``.

    Examples
    --------
    >>> from warpcam.geometry import K_from_params
    >>> K, R = K_from_params(1000.0, cx_px=500.0, cy_px=500.0), np.eye(3)
    >>> X = np.array([[0.0, 0, 10], [1, 0, 10], [0, 2, 12]])
    >>> x = (X @ K.T)[:, :2] / X[:, 2:]
    >>> C_from_landmarks(K, R, x, X).C.round(12) + 0.0
    array([0., 0., 0.])
    """
    K, R, x, X = _inputs(K, R, x_px, X, 2)
    with np.errstate(over="ignore", invalid="ignore"):  # overflow is caught below, by name
        C = C_from_landmarks_linear(K, R, x, X)
        r, J, z = _reprojection(K, R, C, x, X)
        if np.all(np.isfinite(C)) and np.any(z <= 0):
            raise ValueError("the linear solution puts landmarks behind the camera: check the pixels and attitude")
        for _ in range(max_iterations):
            if not (np.all(np.isfinite(J)) and np.all(np.isfinite(r))):
                break
            step = -np.linalg.lstsq(J, r, rcond=None)[0]
            C = C + step
            r, J, z = _reprojection(K, R, C, x, X)
            if np.linalg.norm(step) <= 1e-13 * max(1.0, np.linalg.norm(C)):
                break
    if not (np.all(np.isfinite(C)) and np.all(np.isfinite(J)) and np.all(np.isfinite(r))):
        raise ValueError("the landmarks' coordinates overflow float64 in the fit: give them in a smaller unit")
    try:
        cov = None if sigma_px is None else float(sigma_px) ** 2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        raise ValueError("the landmarks do not fix the position (the fit's JᵀJ is singular: all on one ray, or "
                         "coordinates too large)") from None
    return PositionSolution(C=C, covariance=cov, rms_px=float(np.sqrt(r @ r / len(x))))


def _ray_jacobian(K, R, x: np.ndarray) -> np.ndarray:
    """(3, 2) d(unit world ray)/d(pixel)."""
    Ki = np.linalg.inv(K)
    v = Ki @ np.array([x[0], x[1], 1.0])
    n = np.linalg.norm(v)
    b = v / n
    return R.T @ ((np.eye(3) - np.outer(b, b)) / n) @ Ki[:, :2]


def C_from_landmark_range(K, R, x_px, X, range_m: float, *, sigma_px: float | None = None,
                          sigma_range_m: float = 0.0) -> PositionSolution:
    """Camera center from one landmark and its known range ρ: ``C = X − ρ d``.

    Parameters
    ----------
    x_px : (2,) array_like
    X : (3,) array_like
    range_m : float
        Distance camera → landmark (world units), positive.
    sigma_px, sigma_range_m : float, optional
        Noise for the first-order covariance ``ρ² J_d Σ_x J_dᵀ + σ_ρ² d dᵀ``.
    """
    K, R, x, X = _inputs(K, R, np.reshape(x_px, (1, -1)) if np.ndim(x_px) == 1 else x_px,
                         np.reshape(X, (1, -1)) if np.ndim(X) == 1 else X, 1)
    rho = float(range_m)
    if not rho > 0 or not math.isfinite(rho):
        raise ValueError(f"range_m must be a positive finite distance, got {range_m}")
    d = rays_from_pixels(K, R, x)[0]
    C = X[0] - rho * d
    cov = None
    if sigma_px is not None:
        Jd = _ray_jacobian(K, R, x[0])
        cov = rho**2 * float(sigma_px) ** 2 * Jd @ Jd.T + float(sigma_range_m) ** 2 * np.outer(d, d)
    return PositionSolution(C=C, covariance=cov, rms_px=0.0)


def geodetic_height(body: Ellipsoid, X) -> np.ndarray:
    """(N,) height of world points above a body along its normal: exact for a sphere; for an ellipsoid of
    revolution (radii a, a, b, as WGS-84) by fixed-point iteration on the geodetic latitude,
    ``φ ← atan2(z + e² N(φ) sin φ, p)``, then ``h = p cos φ + z sin φ − a²/N(φ)``, with the prime-vertical
    radius N of :func:`warpcam.geometry.bodies.radii_of_curvature` (the inverse of
    :func:`~warpcam.geometry.bodies.ecef_from_geodetic` for the height).

    Raises ValueError for a triaxial body.
    """
    Xb = (as_float_array("X", X, (None, 3)) - body.center) @ body.R_body.T
    a, c = float(body.radii[0]), float(body.radii[2])
    if np.all(body.radii == a):
        return np.linalg.norm(Xb, axis=1) - a
    e2 = 1.0 - (c / a) ** 2
    p = np.hypot(Xb[:, 0], Xb[:, 1])
    z = Xb[:, 2]
    lat = np.arctan2(z, p * (1 - e2))
    for _ in range(30):  # contracts by ~e² per step
        N = radii_of_curvature(lat, body)[1]  # ValueError for a triaxial body
        new = np.arctan2(z + e2 * N * np.sin(lat), p)
        done = np.max(np.abs(new - lat), initial=0.0) < 1e-15
        lat = new
        if done:
            break
    N = radii_of_curvature(lat, body)[1]
    return p * np.cos(lat) + z * np.sin(lat) - a * a / N


def C_from_landmark_altitude(K, R, x_px, X, altitude_m: float, body: Ellipsoid, *,
                             sigma_px: float | None = None, sigma_altitude_m: float = 0.0) -> PositionSolution:
    """Camera center from one landmark and the camera's known altitude above ``body``.

    Solves ``height(X − λ d) = h`` for the range λ > 0 by secant steps on :func:`geodetic_height`, started
    on a sphere through the landmark, then propagates pixel and altitude noise to first order:
    ``∂C/∂x = −λ J_d − d ∂λ/∂x`` with ``∂λ/∂x = −(n·∂C_λ)/(n·d)`` via the local normal ``n = ∇height``.
    """
    K, R, x, X = _inputs(K, R, np.reshape(x_px, (1, -1)) if np.ndim(x_px) == 1 else x_px,
                         np.reshape(X, (1, -1)) if np.ndim(X) == 1 else X, 1)
    h = float(altitude_m)
    d = rays_from_pixels(K, R, x)[0]
    X0 = X[0]

    def f(lam: float) -> float:
        return float(geodetic_height(body, (X0 - lam * d)[None])[0]) - h

    f0 = f(0.0)
    if f0 >= 0:
        raise ValueError(f"the landmark is at height {f0 + h:.3f} ≥ the camera's altitude {h}: no solution")
    # Start on a sphere through the landmark (radius |X − center| − f0 at the camera), then secant steps.
    Xc = X0 - body.center
    rho = np.linalg.norm(Xc) - f0
    bq = Xc @ d
    lam = bq + np.sqrt(bq * bq + rho * rho - Xc @ Xc)  # |Xc − λ d| = ρ, the positive root (ρ > |Xc|)
    lam_prev, f_prev = 0.0, f0
    for _ in range(60):
        fl = f(lam)
        if fl == f_prev:
            break
        step = fl * (lam - lam_prev) / (fl - f_prev)
        lam_prev, f_prev = lam, fl
        lam = lam - step
        if abs(step) <= 1e-12 * abs(lam):
            break
    if not lam > 0 or abs(f(lam)) > 1e-6 * max(1.0, abs(h)):
        raise ValueError("the ray from the landmark does not reach the altitude (it points into the body)")
    C = X0 - lam * d
    cov = None
    if sigma_px is not None:
        eps = 1e-3 * max(1.0, np.max(body.radii) * 1e-9)
        hh = geodetic_height(body, np.concatenate([C + eps * np.eye(3), C - eps * np.eye(3)]))
        grad = (hh[:3] - hh[3:]) / (2 * eps)  # the local normal ∇height, central differences
        Jd = _ray_jacobian(K, R, x[0])
        # height(C) = h, C = X − λ d: n·(−d dλ − λ dd) = 0 → dλ = −λ n·dd / (n·d)
        nd = grad @ d
        dlam_dx = -lam * (grad @ Jd) / nd
        dC_dx = -lam * Jd - np.outer(d, dlam_dx)
        dC_dh = -d / nd  # n·(−d dλ) = dh
        cov = float(sigma_px) ** 2 * dC_dx @ dC_dx.T + float(sigma_altitude_m) ** 2 * np.outer(dC_dh, dC_dh)
    return PositionSolution(C=C, covariance=cov, rms_px=0.0)
