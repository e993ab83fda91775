"""The seed paper's worked examples, with the corrections listed in docs/seed-paper.md."""

import numpy as np
import pytest

import warpcam as wc

WILIBUS_P = np.array([[3, 2, 4, -2], [3, 4, -1, 3], [-1 / 3, 2 / 3, 2 / 3, 1]])
WILIBUS_K = np.array([[4.0, 2, 3], [0, 5, 1], [0, 0, 1]])
WILIBUS_R = np.array([[2, -1, 2], [2, 2, -1], [-1, 2, 2]]) / 3
WILIBUS_C = np.array([31 / 30, -17 / 12, 13 / 30])


def test_wilibus_decomposition_matches_eq_26_and_corrected_center():
    K, R, C = wc.KRC_from_P(WILIBUS_P)
    np.testing.assert_allclose(K, WILIBUS_K, atol=1e-12)
    np.testing.assert_allclose(R, WILIBUS_R, atol=1e-12)
    np.testing.assert_allclose(C, WILIBUS_C, atol=1e-12)
    # the printed center (−1/3, −10/3, 5/3) is not in P's null space; the corrected one is
    assert np.abs(WILIBUS_P @ np.append(WILIBUS_C, 1)).max() < 1e-12
    assert np.abs(WILIBUS_P @ np.array([-1 / 3, -10 / 3, 5 / 3, 1])).max() > 1
    np.testing.assert_allclose(np.linalg.det(WILIBUS_P[:, :3]), 20.0, rtol=1e-12)


def test_wilibus_center_is_null_space():
    np.testing.assert_allclose(wc.center_from_P(WILIBUS_P), [*WILIBUS_C, 1.0], atol=1e-12)


def test_wilibus_euler_angles_are_45_asin_third_45():
    # R = Rz(45°) Ry(asin(1/3)) Rx(45°): extrinsic xyz, or intrinsic ZYX with reversed angles
    expected = np.array([45.0, np.degrees(np.arcsin(1 / 3)), 45.0])
    np.testing.assert_allclose(wc.euler_from_R(WILIBUS_R, "xyz", degrees=True), expected, atol=1e-12)
    np.testing.assert_allclose(wc.euler_from_R(WILIBUS_R, "ZYX", degrees=True), expected[::-1], atol=1e-12)
    Rz = wc.R_axis(2, np.pi / 4)
    Ry = wc.R_axis(1, np.arcsin(1 / 3))
    Rx = wc.R_axis(0, np.pi / 4)
    np.testing.assert_allclose(Rz @ Ry @ Rx, WILIBUS_R, atol=1e-15)
    # the paper's Ry(π/9) = 20° is a rounding: off by 0.0087
    err = np.abs(Rz @ wc.R_axis(1, np.pi / 9) @ Rx - WILIBUS_R).max()
    assert 0.008 < err < 0.0095


def test_wilibus_columns_are_vanishing_points_and_origin_image():
    cam = wc.Camera.from_P(WILIBUS_P, 10, 10)
    # x: (−9, −9), y: (3, 6) as printed; z: (4, −1, 2/3) is (6, −3/2), not the printed (6, −2/3)
    np.testing.assert_allclose(cam.vanishing_points, [[-9, -9, 1], [3, 6, 1], [6, -1.5, 1]], atol=1e-12)
    np.testing.assert_allclose(cam.origin_image, [-2, 3, 1], atol=1e-12)
    np.testing.assert_allclose(wc.project_points(WILIBUS_P, np.eye(4)[:3]), [[-9, -9], [3, 6], [6, -1.5]])


def test_wilibus_principal_point_and_axis():
    cam = wc.Camera.from_P(WILIBUS_P, 10, 10)
    np.testing.assert_allclose(cam.principal_point, [3, 1], atol=1e-12)  # K's (cx, cy)
    np.testing.assert_allclose(wc.principal_point_from_P(-7 * WILIBUS_P), [3, 1], atol=1e-12)
    np.testing.assert_allclose(cam.principal_axis, WILIBUS_R[2], atol=1e-12)
    np.testing.assert_allclose(wc.principal_axis_from_P(-7 * WILIBUS_P), WILIBUS_R[2], atol=1e-12)


def test_appendix_c_product_order_is_qz_qy_qx():
    """Appendix C prints R = Qxᵀ Qyᵀ Qzᵀ; with M Qx Qy Qz = K the rotation is Qzᵀ Qyᵀ Qxᵀ."""
    M = WILIBUS_P[:, :3]
    K, R = wc.rq3(M, method="givens")
    np.testing.assert_allclose(K @ R, M, atol=1e-12)
    np.testing.assert_allclose(R, WILIBUS_R, atol=1e-12)


@pytest.mark.parametrize(
    ("f", "expected"),
    [(4.0, [[200, 200], [-200, 200], [0, 500]]), (2.0, [[100, 100], [-100, 100], [0, 250]])],
)
def test_focal_length_example_eq_13_to_18(f, expected):
    K = wc.K_from_focal_length(f, 400.0)  # centered pixel coordinates, as the paper uses
    P = wc.P_from_KRC(K, np.eye(3), [0, 0, -3])
    np.testing.assert_allclose(P, [[400 * f, 0, 0, 0], [0, 400 * f, 0, 0], [0, 0, 1, 3]])
    W = np.array([[1, 1, 5], [-1, 1, 5], [0, 2.5, 5]])
    np.testing.assert_allclose(wc.project_points(P, W), expected, atol=1e-12)
    # homogeneous input gives the same, and P W1 = (1600, 1600, 8) for f = 4 (eq. 14)
    np.testing.assert_allclose(wc.project_points(P, np.hstack([W, np.ones((3, 1))]) * 3), expected)
    if f == 4.0:
        np.testing.assert_allclose(P @ [1, 1, 5, 1], [1600, 1600, 8])


@pytest.mark.parametrize(("f", "inside"), [(4.0, [True, True, False]), (2.0, [True, True, True])])
def test_focal_length_example_in_corner_pixel_convention(f, inside):
    """The paper's sensor spans −400…400; in warpcam's top-left convention cx = cy = 400."""
    K = wc.K_from_focal_length(f, 400.0, cx_px=400.0, cy_px=400.0)
    cam = wc.Camera(K, np.eye(3), [0, 0, -3], 800, 800)
    uv = wc.project_points(cam.P, [[1, 1, 5], [-1, 1, 5], [0, 2.5, 5]])
    np.testing.assert_allclose(uv[0], [400 + 50 * f, 400 + 50 * f])
    in_sensor = np.all((uv >= 0) & (uv < 800), axis=1)
    assert in_sensor.tolist() == inside
    np.testing.assert_allclose(wc.depth_from_P(cam.P, [[1, 1, 5]]), [8.0])


def test_homogeneous_translation_eq_33_to_37():
    T = np.array([[1.0, 0, -5], [0, 1, 0], [0, 0, 1]])
    np.testing.assert_allclose(T @ [1, 1, 1], [-4, 1, 1])
    T_inv = np.linalg.inv(T)
    np.testing.assert_allclose(T_inv, [[1, 0, 5], [0, 1, 0], [0, 0, 1]], atol=1e-15)
    np.testing.assert_allclose(T_inv @ [-4, 1, 1], [1, 1, 1])
    # the same map as a camera-frame shift: x_cam = R (X − C) with R = I, C = (5, 0, 0)
    cam = wc.Camera(np.eye(3), np.eye(3), [5, 0, 0], 1, 1)
    np.testing.assert_allclose(cam.world_to_camera([[1, 1, 1]]), [[-4, 1, 1]])
