"""Attitude from matched directions (Wahba's problem): SVD, Davenport's q-method and QUEST, covariance, RANSAC.

Pure float64 NumPy. Directions are unit 3-vectors: ``b_i`` in the camera frame (measured), ``r_i`` in the world
frame (catalog, ICRS). The solvers return warpcam's camera rotation R (world → camera, ``x_cam = R X``) that
minimises Wahba's loss

.. math::
    L(R) = \\tfrac12 \\sum_i w_i \\, |\\mathbf b_i - R\\,\\mathbf r_i|^2 .

Attitude errors are small rotation vectors δθ **in the camera frame**, ``R_est = exp([δθ]ₓ) R_true``: δθ_x, δθ_y
are the cross-boresight components and δθ_z the roll about the boresight (+z).

References
----------
- G. Wahba, "A least squares estimate of satellite attitude", SIAM Review 7(3), 1965.
- F. L. Markley, "Attitude determination using vector observations and the singular value decomposition",
  J. Astronautical Sciences 36(3), 1988 (SVD method).
- M. D. Shuster and S. D. Oh, "Three-axis attitude determination from vector observations", J. Guidance and
  Control 4(1), 1981 (QUEST, Davenport's q-method, the covariance ``[Σ σ_i⁻² (I − b_i b_iᵀ)]⁻¹``).
- F. L. Markley and J. L. Crassidis, *Fundamentals of Spacecraft Attitude Determination and Control*,
  Springer 2014, §5.3–5.5.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry.checks import as_float_array, as_rotation
from ..geometry.rotation_formats import R_from_quaternion as R_from_hamilton_quaternion
from ..geometry.rotation_formats import rotvec_from_R

METHODS = ("svd", "q-method", "quest")


@dataclass(frozen=True)
class AttitudeSolution:
    """A solved attitude.

    Attributes
    ----------
    R : (3, 3) float64
        World → camera rotation.
    covariance_rad2 : (3, 3) float64 or None
        Covariance of the camera-frame error rotation vector δθ, rad² (None without measurement σ).
    loss : float
        Wahba's loss at R (with the weights used).
    residuals_rad : (N,) float64
        Angle between each ``b_i`` and ``R r_i``, radians.
    inliers : (N,) bool
        The pairs used (all of them, except after RANSAC).
    """

    R: np.ndarray
    covariance_rad2: np.ndarray | None
    loss: float
    residuals_rad: np.ndarray
    inliers: np.ndarray


def _unit_rows(name: str, v) -> np.ndarray:
    v = as_float_array(name, v, (None, 3))
    n = np.linalg.norm(v, axis=1)
    if np.any(n == 0.0):
        raise ValueError(f"{name} row {int(np.flatnonzero(n == 0.0)[0])} is the zero vector, not a direction")
    return v / n[:, None]


def _pairs(b_cam, r_world, weights) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    b = _unit_rows("b_cam", b_cam)
    r = _unit_rows("r_world", r_world)
    if b.shape != r.shape:
        raise ValueError(f"b_cam and r_world must have the same shape, got {b.shape} and {r.shape}")
    if weights is None:
        w = np.ones(len(b))
    else:
        w = np.broadcast_to(as_float_array("weights", weights), (len(b),)).astype(np.float64)
        if np.any(w <= 0):
            raise ValueError(f"weights must be positive, got min {w.min()}")
    return b, r, w


def _sigma(sigma_rad, n: int) -> np.ndarray | None:
    if sigma_rad is None:
        return None
    s = np.broadcast_to(as_float_array("sigma_rad", sigma_rad), (n,)).astype(np.float64)
    if np.any(s <= 0):
        raise ValueError(f"sigma_rad must be positive, got min {s.min()}")
    return s


def cross_matrix(v) -> np.ndarray:
    """(3, 3) ``[v]ₓ`` with ``[v]ₓ a = v × a``."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def R_from_quaternion(q) -> np.ndarray:
    """(3, 3) attitude matrix (world → camera) of a scalar-last unit quaternion ``(q1, q2, q3, q4)``, the
    convention of Davenport's K matrix and QUEST (normalised here).

    .. math:: A(q) = (q_4^2 - |\\mathbf q|^2) I + 2 \\mathbf q \\mathbf q^T - 2 q_4 [\\mathbf q]_\\times

    (Shuster's convention, Markley & Crassidis eq. 2.125): the transpose of the Hamilton matrix of
    ``(w, x, y, z) = (q4, q1, q2, q3)``, :func:`warpcam.geometry.rotation_formats.R_from_quaternion`.
    """
    q = as_float_array("q", q, (4,))
    n = np.linalg.norm(q)
    if n == 0.0:
        raise ValueError("q must be a non-zero quaternion, got (0, 0, 0, 0)")
    q = q / n
    return R_from_hamilton_quaternion([q[3], q[0], q[1], q[2]]).T


def attitude_error_rad(R_est, R_true) -> np.ndarray:
    """(3,) camera-frame error rotation vector δθ with ``R_est = exp([δθ]ₓ) R_true``, radians.

    ``hypot(δθ_x, δθ_y)`` is the cross-boresight (pointing) error, ``δθ_z`` the roll error.
    """
    R_est = as_rotation("R_est", R_est, atol=1e-6)
    R_true = as_rotation("R_true", R_true, atol=1e-6)
    return rotvec_from_R(_R_svd(R_est @ R_true.T))  # nearest rotation: inputs are checked to 1e-6 only


def attitude_covariance(b_cam, sigma_rad) -> np.ndarray:
    """(3, 3) covariance of δθ (camera frame, rad²) for isotropic direction noise σ_i (QUEST measurement model).

    .. math:: P_{\\theta\\theta} = \\Big[\\sum_i \\sigma_i^{-2} (I - \\mathbf b_i \\mathbf b_i^T)\\Big]^{-1}

    Raises ValueError when the directions do not fix the attitude (fewer than two non-parallel ones).
    """
    b = _unit_rows("b_cam", b_cam)
    s = _sigma(sigma_rad, len(b))
    F = np.eye(3) * np.sum(s**-2) - np.einsum("i,ij,ik->jk", s**-2, b, b)
    # closed-form 3 × 3 inverse (adjugate / det): LAPACK's per-call overhead dominates in tracking loops
    adj = np.stack([np.cross(F[1], F[2]), np.cross(F[2], F[0]), np.cross(F[0], F[1])], axis=1)
    det = float(F[0] @ adj[:, 0])
    if det <= 1e-12 * np.trace(F) ** 3:
        raise ValueError("the directions do not determine the attitude: fewer than two non-parallel vectors")
    return adj / det


def _profile_matrix(b, r, w) -> np.ndarray:
    return np.einsum("i,ij,ik->jk", w, b, r)  # B = Σ w b rᵀ


def _R_svd(B: np.ndarray) -> np.ndarray:
    U, _, Vt = np.linalg.svd(B)
    d = np.linalg.det(U) * np.linalg.det(Vt)
    return U @ np.diag([1.0, 1.0, d]) @ Vt


def _davenport_K(B: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    S = B + B.T
    sigma = float(np.trace(B))
    z = np.array([B[1, 2] - B[2, 1], B[2, 0] - B[0, 2], B[0, 1] - B[1, 0]])
    K = np.empty((4, 4))
    K[:3, :3] = S - sigma * np.eye(3)
    K[:3, 3] = K[3, :3] = z
    K[3, 3] = sigma
    return K, S, sigma, z


def _R_q_method(B: np.ndarray) -> np.ndarray:
    K = _davenport_K(B)[0]
    _, V = np.linalg.eigh(K)
    return R_from_quaternion(V[:, -1])


def _quest_once(B: np.ndarray, lam0: float) -> tuple[np.ndarray, float]:
    """QUEST quaternion and the unnormalised |γ| (→ 0 as the rotation nears 180°, where x → 0 too)."""
    _, S, sigma, z = _davenport_K(B)
    kappa = float(S[1, 1] * S[2, 2] - S[1, 2] * S[2, 1] + S[0, 0] * S[2, 2] - S[0, 2] * S[2, 0]
                  + S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0])  # tr adj S
    delta = float(np.linalg.det(S))
    a = sigma**2 - kappa
    b = sigma**2 + z @ z
    c = delta + z @ S @ z
    d = z @ S @ S @ z
    lam = lam0
    for _ in range(50):  # Newton–Raphson on the characteristic polynomial from λ₀ = Σ w
        f = lam**4 - (a + b) * lam**2 - c * lam + (a * b + c * sigma - d)
        fp = 4 * lam**3 - 2 * (a + b) * lam - c
        step = f / fp if fp != 0 else 0.0
        lam -= step
        if abs(step) <= 1e-15 * max(1.0, abs(lam)):
            break
    alpha = lam**2 - sigma**2 + kappa
    beta = lam - sigma
    gamma = (lam + sigma) * alpha - delta
    x = (alpha * np.eye(3) + beta * S + S @ S) @ z
    q = np.append(x, gamma)
    return q / np.linalg.norm(q), abs(gamma)


def _R_quest(B: np.ndarray, lam0: float) -> np.ndarray:
    q, g = _quest_once(B, lam0)
    if g > 0.1:  # B is normalised (Σ w = 1): γ = O(1) unless the rotation is within ~35° of 180°
        return R_from_quaternion(q)
    # Near 180°: solve for the attitude relative to the reference frame turned 180° about axis k
    # (Shuster & Oh's method of sequential rotations), then undo the turn.
    best = (R_from_quaternion(q), g)
    for k in range(3):
        T = np.diag([-1.0, -1.0, -1.0])
        T[k, k] = 1.0  # 180° about axis k
        qk, gk = _quest_once(B @ T, lam0)  # B' = Σ w b (T r)ᵀ
        if gk > best[1]:
            best = (R_from_quaternion(qk) @ T, gk)
    return best[0]


def R_from_directions(b_cam, r_world, *, weights=None, sigma_rad=None, method: str = "svd") -> AttitudeSolution:
    """Solve Wahba's problem: the rotation R (world → camera) with ``b_i ≈ R r_i``.

    Parameters
    ----------
    b_cam : (N, 3) array_like
        Measured directions in the camera frame (normalised here), N ≥ 2 not all parallel.
    r_world : (N, 3) array_like
        The matching reference directions in the world frame.
    weights : float or (N,) array_like, optional
        Positive weights w_i; default ``σ_i⁻²`` with ``sigma_rad``, else 1.
    sigma_rad : float or (N,) array_like, optional
        1σ angular noise of each measured direction; gives the covariance.
    method : {"svd", "q-method", "quest"}
        Markley's SVD, Davenport's q-method (eigenvector of K), or Shuster's QUEST.

    Returns
    -------
    AttitudeSolution
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    b, r, _ = _pairs(b_cam, r_world, None)
    s = _sigma(sigma_rad, len(b))
    if weights is None and s is not None:
        weights = s**-2
    b, r, w = _pairs(b, r, weights)
    if len(b) < 2:
        raise ValueError(f"Wahba's problem needs at least 2 direction pairs, got {len(b)}")
    if np.linalg.matrix_rank(np.vstack([b, -b]), tol=1e-10) < 2:
        raise ValueError("the measured directions are all parallel: the rotation about them is undetermined")
    wn = w / w.sum()
    B = _profile_matrix(b, r, wn)
    if method == "svd":
        R = _R_svd(B)
    elif method == "q-method":
        R = _R_q_method(B)
    else:
        R = _R_quest(B, 1.0)
    return _solution(R, b, r, w, s, np.ones(len(b), bool))


def _solution(R, b, r, w, s, inliers) -> AttitudeSolution:
    pred = r @ R.T
    res = np.arctan2(np.linalg.norm(np.cross(b, pred), axis=1), np.sum(b * pred, axis=1))
    loss = 0.5 * float(np.sum(w * np.sum((b - pred) ** 2, axis=1)))
    cov = attitude_covariance(b[inliers], s[inliers]) if s is not None else None
    return AttitudeSolution(R=R, covariance_rad2=cov, loss=loss, residuals_rad=res, inliers=inliers)


def R_from_directions_ransac(b_cam, r_world, threshold_rad: float, *, sigma_rad=None, confidence: float = 0.999,
                             max_iterations: int = 1000, min_separation_rad: float = 1e-3,
                             seed: int = 0) -> AttitudeSolution:
    """Wahba's problem with outliers: RANSAC over pairs of correspondences, then an SVD fit to the inliers.

    Each hypothesis is the attitude of two pairs whose measured directions are at least ``min_separation_rad``
    apart and whose separation agrees with the reference pair's to within ``2 · threshold_rad`` (a free test
    that rejects most wrong pairs before solving). A pair ``i`` is an inlier when ``∠(b_i, R r_i) <
    threshold_rad``. The iteration count adapts to the inlier ratio found (Fischler & Bolles 1981).

    Parameters
    ----------
    b_cam, r_world : (N, 3) array_like
        Candidate correspondences, some of them wrong.
    threshold_rad : float
        Inlier angle, radians (a few σ).
    sigma_rad, confidence, max_iterations, min_separation_rad, seed
        Measurement σ for the covariance, RANSAC stop confidence, cap on hypotheses, degenerate-pair guard,
        random seed (deterministic).

    Returns
    -------
    AttitudeSolution
        ``inliers`` marks the pairs kept; residuals are for all pairs. ValueError if no hypothesis has ≥ 2
        inliers.
    """
    b, r, _ = _pairs(b_cam, r_world, None)
    s = _sigma(sigma_rad, len(b))
    thr = float(threshold_rad)
    if not thr > 0:
        raise ValueError(f"threshold_rad must be positive, got {threshold_rad}")
    n = len(b)
    if n < 2:
        raise ValueError(f"RANSAC needs at least 2 direction pairs, got {n}")
    rng = np.random.default_rng(seed)
    cos_thr = math.cos(thr)
    best = np.zeros(n, bool)
    need = max_iterations
    it = 0
    while it < min(need, max_iterations):
        it += 1
        i, j = rng.choice(n, 2, replace=False)
        cb = b[i] @ b[j]
        if math.acos(min(1.0, abs(cb))) < min_separation_rad:
            continue
        if abs(math.acos(np.clip(cb, -1, 1)) - math.acos(np.clip(r[i] @ r[j], -1, 1))) > 2 * thr:
            continue
        R = _R_svd(np.outer(b[i], r[i]) + np.outer(b[j], r[j]))
        inl = np.sum(b * (r @ R.T), axis=1) > cos_thr
        if inl.sum() > best.sum():
            best = inl
            eps = 1.0 - inl.mean()
            p_good = (1.0 - eps) ** 2
            need = 1 if p_good >= 1.0 else math.ceil(math.log(1 - confidence) / math.log(1 - p_good))
    if best.sum() < 2:
        raise ValueError("RANSAC found no attitude with at least 2 consistent pairs")
    w = np.ones(n) if s is None else s**-2
    for _ in range(3):  # refit on the inliers, re-select
        R = _R_svd(_profile_matrix(b[best], r[best], w[best]))
        inl = np.sum(b * (r @ R.T), axis=1) > cos_thr
        if inl.sum() < 2 or np.array_equal(inl, best):
            break
        best = inl
    return _solution(R, b, r, w, s, best)
