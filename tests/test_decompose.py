"""RQ, KRC_from_P and center_from_P: property tests and OpenCV as an independent oracle."""

import cv2
import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from strategies import centers, intrinsics, rotations, scales

import warpcam as wc


def _rel(a, b):
    return np.abs(a - b).max() / max(np.abs(b).max(), 1.0)


@given(intrinsics(), rotations(), centers, scales)
def test_KRC_round_trip_at_any_scale(K, R, C, scale):
    P = wc.P_from_KRC(K, R, C) * scale
    K2, R2, C2 = wc.KRC_from_P(P)
    assert _rel(K2, K) < 1e-9
    assert _rel(R2, R) < 1e-9
    assert np.abs(C2 - C).max() < 1e-9 * max(np.abs(C).max(), 1.0) * np.linalg.cond(K)
    assert np.linalg.det(R2) > 0 and K2[2, 2] == 1.0 and np.all(np.diag(K2) > 0)


@given(rotations(), st.floats(0.2, 90.0), st.floats(1e6, 4e8), st.lists(st.floats(-1, 1), min_size=3, max_size=3),
       scales)
def test_cameras_far_from_the_origin_are_rank_3(R, fov_deg, distance_m, direction, scale):
    """ECEF or lunar-distance centres with telephoto lenses: P's own singular values span |C| · cond(M), yet P
    has rank 3 (M = K R is regular) — accepted everywhere P is taken, and decomposed."""
    d = np.asarray(direction)
    if np.linalg.norm(d) < 1e-3:
        d = np.array([1.0, 0.0, 0.0])
    C = d / np.linalg.norm(d) * distance_m
    K = wc.K_from_fov(fov_deg, 1024, 768)
    P = wc.P_from_KRC(K, R, C) * scale
    K2, R2, C2 = wc.KRC_from_P(P)
    assert _rel(K2, K) < 1e-9 and _rel(R2, R) < 1e-9
    assert np.abs(C2 - C).max() < 1e-12 * distance_m * np.linalg.cond(K)
    assert np.abs(wc.center_from_P(P)[:3] - C).max() < 1e-12 * distance_m * np.linalg.cond(K)
    X = C + R.T @ np.array([0.1, -0.05, 1.0]) * 1e3  # 1 km in front
    r = wc.project(X[None], P, image_size=(1024, 768), device="cpu")
    x = K @ R @ (X - C)
    np.testing.assert_allclose(np.asarray(r.uv)[0, 0], x[:2] / x[2], atol=1e-3 * fov_deg + 1e-2)


@given(rotations(), st.floats(1e3, 1e8), st.floats(1e-3, 1e4), st.floats(0.02, 50.0))
def test_orthographic_cameras_of_high_magnification_are_rank_3(R, px_per_unit, distance, aspect):
    """An affine P: rows of f px per unit beside the row (0, 0, 0, 1), and a centre |C| away: rank 3 (its own
    singular values span f · |C|; found by hypothesis in a Blender camera of ortho_scale 0.001)."""
    K = wc.K_from_params(px_per_unit, px_per_unit * aspect, 320.0, 240.0)
    C = R.T @ np.array([0.3, -0.2, -1.0]) * distance
    cam = wc.OrthographicCamera(K, R, C, 640, 480)
    x_cam = np.array([[1e-4, 2e-4, 1.0], [-3e-4, 1e-4, 2.0]])
    X = C + x_cam @ R  # world points: X = C + Rᵀ x_cam
    want = x_cam[:, :2] @ K[:2, :2].T + K[:2, 2]
    np.testing.assert_allclose(wc.project_points(cam.P, X), want, rtol=0, atol=1e-9 * px_per_unit * (1 + distance))


@given(intrinsics(), rotations(), centers, scales)
def test_center_is_right_null_space(K, R, C, scale):
    P = wc.P_from_KRC(K, R, C) * scale
    c = wc.center_from_P(P)
    assert c[3] == 1.0
    assert np.abs(P @ c).max() <= 1e-9 * np.abs(P).max() * max(np.abs(C).max(), 1.0)


@given(st.lists(st.floats(-10, 10), min_size=12, max_size=12))
def test_random_rank3_P_round_trips_up_to_scale(vals):
    P = np.array(vals).reshape(3, 4)
    s = np.linalg.svd(P, compute_uv=False)
    sm = np.linalg.svd(P[:, :3], compute_uv=False)
    if s[2] <= 1e-3 * s[0] or sm[2] <= 1e-3 * sm[0]:
        return  # not a well-conditioned finite camera: covered by the hostile-input tests
    K, R, C = wc.KRC_from_P(P)
    P2 = wc.P_from_KRC(K, R, C)
    lam = (P2.ravel() @ P.ravel()) / (P2.ravel() @ P2.ravel())
    np.testing.assert_allclose(lam * P2, P, atol=1e-9 * np.abs(P).max())


@given(intrinsics(), rotations())
def test_givens_and_qr_routes_agree(K, R):
    M = K @ R
    Kg, Rg = wc.rq3(M, method="givens")
    Kq, Rq = wc.rq3(M, method="qr")
    assert _rel(Kg, Kq) < 1e-9 and _rel(Rg, Rq) < 1e-9
    np.testing.assert_allclose(Kg @ Rg, M, atol=1e-9 * np.abs(M).max())


@given(intrinsics(), rotations(), st.floats(-1e3, -1e-3))
def test_rq3_of_negative_determinant_matrix(K, R, scale):
    M = K @ R * scale  # det < 0: rq3 keeps M = K R exactly, with det R = −1
    Kr, Rr = wc.rq3(M)
    np.testing.assert_allclose(Kr @ Rr, M, atol=1e-9 * np.abs(M).max())
    assert np.all(np.diag(Kr) > 0)
    np.testing.assert_allclose(np.linalg.det(Rr), -1.0, atol=1e-9)
    np.testing.assert_allclose(Rr @ Rr.T, np.eye(3), atol=1e-9)


@given(intrinsics(), rotations(), centers, scales)
def test_opencv_decompose_projection_matrix_agrees(K, R, C, scale):
    P = wc.P_from_KRC(K, R, C) * scale
    # OpenCV asserts |residual| < FLT_EPSILON in absolute terms: hand it P at unit-norm last row
    K_cv, R_cv, c_cv = cv2.decomposeProjectionMatrix(P / np.linalg.norm(P[2, :3]))[:3]
    # OpenCV returns K up to scale and sign conventions of its own; normalise like warpcam
    D = np.diag(np.sign(np.diag(K_cv)))
    K_cv, R_cv = K_cv @ D, D @ R_cv
    if np.linalg.det(R_cv) < 0:
        K_cv, R_cv = -K_cv, -R_cv
    K_cv = K_cv / K_cv[2, 2]
    K2, R2, C2 = wc.KRC_from_P(P)
    assert _rel(K2, K_cv) < 1e-7
    assert _rel(R2, R_cv) < 1e-7
    c_cv = c_cv[:3, 0] / c_cv[3, 0]
    assert np.abs(C2 - c_cv).max() < 1e-6 * max(np.abs(C).max(), 1.0)


@given(intrinsics(), rotations())
def test_opencv_rq_decomp_agrees(K, R):
    M = K @ R
    _, K_cv, R_cv = cv2.RQDecomp3x3(M)[:3]
    D = np.diag(np.sign(np.diag(K_cv)))
    K_cv, R_cv = K_cv @ D, D @ R_cv
    K2, R2 = wc.rq3(M)
    assert _rel(K2, K_cv) < 1e-9 and _rel(R2, R_cv) < 1e-9


def test_center_of_affine_camera_is_at_infinity():
    # orthographic camera looking down world −z: P = [[1,0,0,0],[0,1,0,0],[0,0,0,1]]
    P = np.array([[2.0, 0, 0, 5], [0, 2, 0, 7], [0, 0, 0, 1]])
    c = wc.center_from_P(P)
    assert c[3] == 0.0
    np.testing.assert_allclose(np.abs(c[:3]), [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(P @ c, 0, atol=1e-15)
    # a general affine camera: a random M of rank 2
    rng = np.random.default_rng(3)
    A = rng.normal(size=(2, 4))
    P = np.vstack([A, [0, 0, 0, 1.0]])
    c = wc.center_from_P(P)
    assert c[3] == 0.0 and np.abs(P @ c).max() < 1e-12
    np.testing.assert_allclose(np.linalg.norm(c[:3]), 1.0)


def test_rq3_with_subnormal_entries_found_by_hypothesis():
    M = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 5e-324, 5e-324]])
    for method in ("givens", "qr"):
        K, R = wc.rq3(M, method=method)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-15)
        np.testing.assert_allclose(K @ R, M, atol=1e-15)
