"""Resection: DLT → K, R, C exact without noise; P3P and Gauss–Newton pose against cv2.solvePnP under noise."""

import cv2
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from warpcam.geometry import K_from_K_pixel_convention, K_from_params, P_from_KRC
from warpcam.nav.resection import (
    KRC_from_correspondences,
    P_from_correspondences,
    pose_from_correspondences,
    poses_from_three_points,
    refine_pose,
)


def _scene(rng, n, K=None):
    """A random camera and n points 3–30 units in front of it, spread over the image."""
    if K is None:
        f = rng.uniform(300, 3000)
        K = K_from_params(f, f * rng.uniform(0.9, 1.1), rng.uniform(200, 800), rng.uniform(200, 600),
                          rng.uniform(-5, 5))
    R = Rotation.random(random_state=rng).as_matrix()
    C = rng.normal(scale=10.0, size=3)
    z = rng.uniform(3, 30, n)
    u = np.column_stack([rng.uniform(0, 1000, n), rng.uniform(0, 800, n), np.ones(n)])
    Y = np.linalg.solve(K, u.T).T * z[:, None]
    X = Y @ R + C
    return K, R, C, X


def _project(K, R, C, X):
    p = (X - C) @ R.T @ K.T
    return p[:, :2] / p[:, 2:3]


@given(seed=st.integers(0, 2**32 - 1), n=st.integers(6, 60))
def test_dlt_recovers_K_R_C_without_noise(seed, n):
    rng = np.random.default_rng(seed)
    K, R, C, X = _scene(rng, n)
    Kh, Rh, Ch = KRC_from_correspondences(_project(K, R, C, X), X)
    np.testing.assert_allclose(Kh, K, rtol=1e-9, atol=1e-9 * K[0, 0])
    np.testing.assert_allclose(Rh, R, atol=1e-9)
    np.testing.assert_allclose(Ch, C, atol=1e-9 * max(1.0, np.linalg.norm(C)))
    P = P_from_correspondences(_project(K, R, C, X), X)
    Pt = P_from_KRC(K, R, C)
    np.testing.assert_allclose(P * np.sign(P[2, 3] * Pt[2, 3]), Pt / np.linalg.norm(Pt), atol=1e-10)


@given(seed=st.integers(0, 2**32 - 1))
def test_p3p_contains_the_true_pose(seed):
    rng = np.random.default_rng(seed)
    K, R, C, X = _scene(rng, 3)
    b = np.linalg.solve(K, np.column_stack([_project(K, R, C, X), np.ones(3)]).T).T
    sols = poses_from_three_points(b, X)
    assert 1 <= len(sols) <= 4
    err = min(np.abs(Rh - R).max() + np.abs(Ch - C).max() / 10 for Rh, Ch in sols)
    assert err < 1e-6


@given(seed=st.integers(0, 2**32 - 1), n=st.integers(4, 40))
def test_pose_without_noise(seed, n):
    rng = np.random.default_rng(seed)
    K, R, C, X = _scene(rng, n)
    sol = pose_from_correspondences(K, _project(K, R, C, X), X)
    np.testing.assert_allclose(sol.R, R, atol=1e-9)
    np.testing.assert_allclose(sol.C, C, atol=1e-8 * max(1.0, np.linalg.norm(C)))


def test_pose_under_noise_matches_cv2_solvepnp():
    """1 px noise, 12 points, 200 cameras: our center error is as small as OpenCV's iterative PnP (same ML cost)."""
    rng = np.random.default_rng(7)
    ours, cv, covs = [], [], []
    for _ in range(200):
        K, R, C, X = _scene(rng, 12)
        x = _project(K, R, C, X) + rng.normal(scale=1.0, size=(12, 2))
        sol = pose_from_correspondences(K, x, X, sigma_px=1.0)
        Kcv = K_from_K_pixel_convention(K, "corner", "opencv")
        ok, rvec, tvec = cv2.solvePnP(X, x - 0.5, Kcv, None, flags=cv2.SOLVEPNP_ITERATIVE)
        assert ok
        Rcv = cv2.Rodrigues(rvec)[0]
        ours.append(np.linalg.norm(sol.C - C))
        cv.append(np.linalg.norm(-Rcv.T @ tvec.ravel() - C))
        covs.append((sol.C - C) @ np.linalg.solve(sol.covariance[3:, 3:], sol.C - C))
    ours, cv = np.array(ours), np.array(cv)
    assert np.median(ours) <= 1.02 * np.median(cv)
    assert np.mean(ours <= cv * 1.001) > 0.5
    # Center errors consistent with the covariance: mean Mahalanobis² ≈ 3 (χ²₃).
    assert 2.6 < np.mean(covs) < 3.6


def test_refine_pose_from_a_perturbed_start():
    rng = np.random.default_rng(2)
    K, R, C, X = _scene(rng, 20)
    R0 = Rotation.from_rotvec([0.05, -0.03, 0.02]).as_matrix() @ R
    sol = refine_pose(K, R0, C + 0.3, _project(K, R, C, X), X)
    np.testing.assert_allclose(sol.R, R, atol=1e-10)
    assert sol.rms_px < 1e-8


def test_bad_input():
    rng = np.random.default_rng(0)
    K, R, C, X = _scene(rng, 8)
    x = _project(K, R, C, X)
    with pytest.raises(ValueError, match="at least 6"):
        P_from_correspondences(x[:5], X[:5])
    with pytest.raises(ValueError, match="same number of rows"):
        P_from_correspondences(x, X[:7])
    with pytest.raises(ValueError, match="coplanar"):
        Xp = X.copy()
        Xp[:, 2] = 1.0
        P_from_correspondences(x, Xp)
    with pytest.raises(ValueError, match="collinear"):
        poses_from_three_points(np.eye(3), [[0, 0, 0], [1, 1, 1], [2, 2, 2]])
    with pytest.raises(ValueError, match="shape"):
        pose_from_correspondences(K, x[:, :1], X)


def _rms(K, R, C, X, x):
    return float(np.sqrt(np.mean(np.sum((_project(K, R, C, X) - x) ** 2, axis=1))))


def test_pose_of_near_planar_scenes_is_the_global_minimum():
    """Five or six points on a plane (or 500 km below an Earth-orbit camera, flat to 0.1 %), 0.3–1 px noise:
    P3P's double root turned complex under noise and was dropped, and one triple was tried, so ~2 % of such
    scenes landed in another minimum (rms 4–34 px; 343 km off at Earth scale) or raised. Now none: every
    solution's rms is within 1.5 × the true pose's, and no worse than cv2.solvePnP's on the same data."""
    rng = np.random.default_rng(7)
    K = K_from_params(1500.0, 1500.0, 640.0, 480.0)
    K_cv = K_from_K_pixel_convention(K, "corner", "opencv")
    for trial in range(300):
        earth = trial % 2 == 1
        n = 5 + trial % 3
        if earth:
            p = rng.normal(size=3)
            p /= np.linalg.norm(p)
            C, z = p * (6.378e6 + 5e5), -p
            xa = np.cross(z, [0, 0, 1.0])
            xa /= np.linalg.norm(xa)
            R, Zd, flat, noise = np.stack([xa, np.cross(z, xa), z]), 5e5, 0.001, 0.3
        else:
            R, C = Rotation.random(random_state=rng).as_matrix(), rng.normal(size=3) * 10
            Zd, flat, noise = 20.0, 0.0, 1.0
        xs = rng.uniform([50, 50], [1230, 910], (n, 2))
        dep = Zd * (1 + flat * rng.uniform(-0.3, 0.3, n))
        X = (np.column_stack([(xs - [640, 480]) / 1500, np.ones(n)]) * dep[:, None]) @ R + C
        x = xs + rng.normal(size=(n, 2)) * noise
        sol = pose_from_correspondences(K, x, X)

        assert sol.rms_px <= 1.5 * _rms(K, R, C, X, x) + 0.05
        Xc = X.mean(axis=0)
        _, rv, tv = cv2.solvePnP(X - Xc, x - 0.5, K_cv, None, flags=cv2.SOLVEPNP_ITERATIVE)
        R_cv = cv2.Rodrigues(rv)[0]
        assert sol.rms_px <= _rms(K, R_cv, Xc - R_cv.T @ tv.ravel(), X, x) + 1e-6


def test_every_p3p_pose_places_the_points_on_their_bearings():
    """Roots kept near the real axis (for near-planar scenes) must still be poses: every pose of 3,000 random
    triples with 1e-4 bearing noise puts each point within 0.01° of its bearing (with near-real roots kept and
    not checked, 13 % of poses missed a bearing, by up to 179°)."""
    rng = np.random.default_rng(11)
    worst, n = 0.0, 0
    for t in range(3000):
        R = Rotation.random(random_state=t).as_matrix()
        Xw = (rng.uniform(-1, 1, (3, 3)) + [0, 0, 6]) @ R  # the camera at the origin, rotation R
        j = Xw @ R.T
        j = j / np.linalg.norm(j, axis=1, keepdims=True) + rng.normal(0, 1e-4, (3, 3))
        j /= np.linalg.norm(j, axis=1, keepdims=True)
        for R2, C2 in poses_from_three_points(j, Xw):
            Y = (Xw - C2) @ R2.T
            cos = np.sum(Y / np.linalg.norm(Y, axis=1, keepdims=True) * j, axis=1)
            worst, n = max(worst, float(np.degrees(np.arccos(np.clip(cos, -1, 1))).max())), n + 1
    assert n >= 3000 and worst < 0.01
