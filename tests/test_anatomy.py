"""Principal point/axis/planes, vanishing points, depth and the reference projection."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from strategies import centers, intrinsics, rotations, scales

import warpcam as wc

points = st.lists(st.floats(-1e3, 1e3), min_size=30, max_size=30).map(lambda v: np.array(v).reshape(10, 3))


@given(intrinsics(), rotations(), centers, scales, points)
def test_depth_is_camera_z_at_any_scale(K, R, C, scale, X):
    P = wc.P_from_KRC(K, R, C) * scale
    z_cam = ((X - C) @ R.T)[:, 2]
    np.testing.assert_allclose(wc.depth_from_P(P, X), z_cam, atol=1e-9 * (1 + np.abs(C).max()))
    # homogeneous input at a negative point scale gives the same depth
    Xh = np.hstack([X, np.ones((10, 1))]) * -3.0
    np.testing.assert_allclose(wc.depth_from_P(P, Xh), z_cam, atol=1e-9 * (1 + np.abs(C).max()))


@given(intrinsics(), rotations(), centers, scales)
def test_points_in_front_have_positive_depth(K, R, C, scale):
    P = wc.P_from_KRC(K, R, C) * scale
    rng = np.random.default_rng(0)
    x_cam = rng.uniform(-5, 5, (20, 3))
    x_cam[:, 2] = rng.uniform(1e-3, 100, 20)
    X = x_cam @ R + C  # camera → world
    assert np.all(wc.depth_from_P(P, X) > 0)
    assert np.all(wc.depth_from_P(P, 2 * C - X) < 0)  # mirrored through the center: behind


@given(intrinsics(), rotations(), scales)
def test_direction_depth_is_cosine_to_axis(K, R, scale):
    P = wc.P_from_KRC(K, R, [1.0, 2.0, 3.0]) * scale
    d = np.random.default_rng(1).normal(size=(8, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    Xh = np.hstack([d, np.zeros((8, 1))])
    np.testing.assert_allclose(wc.depth_from_P(P, Xh), d @ R[2], atol=1e-12)


@given(intrinsics(), rotations(), centers, scales)
def test_principal_point_and_axis(K, R, C, scale):
    P = wc.P_from_KRC(K, R, C) * scale
    np.testing.assert_allclose(wc.principal_point_from_P(P), K[:2, 2], atol=1e-9 * np.abs(K).max())
    np.testing.assert_allclose(wc.principal_axis_from_P(P), R[2], atol=1e-9)
    # a point on the principal axis images to the principal point
    X = C + 7.0 * R[2]
    np.testing.assert_allclose(wc.project_points(P, [X])[0], K[:2, 2], atol=1e-6 * np.abs(K).max())


@given(intrinsics(), rotations(), centers, scales, points)
def test_principal_plane_gives_depth_and_axis_planes_image_lines(K, R, C, scale, X):
    P = wc.P_from_KRC(K, R, C) * scale
    Xh = np.hstack([X, np.ones((10, 1))])
    tol = 1e-8 * (1 + np.abs(C).max() + np.abs(X).max())
    np.testing.assert_allclose(Xh @ wc.principal_plane_from_P(P), ((X - C) @ R.T)[:, 2], atol=tol)
    planes = wc.axis_planes_from_P(P)
    np.testing.assert_allclose(planes @ np.append(C, 1.0), 0.0, atol=tol)
    # move each point onto the plane u = 0 along the plane's normal; it then images to u = 0
    n, dist = planes[0, :3], Xh @ planes[0]
    on = X - dist[:, None] * n
    front = wc.depth_from_P(P, on) > 1e-3
    np.testing.assert_allclose(wc.project_points(P, on[front])[:, 0], 0.0, atol=1e-4 * np.abs(K).max())


@given(intrinsics(), rotations(), centers)
def test_vanishing_points_are_limits_of_far_points(K, R, C):
    cam = wc.Camera(K, R, C, 100, 100)
    vp = cam.vanishing_points
    for axis in range(3):
        if vp[axis, 2] == 0 or abs(cam.P[2, axis]) < 1e-3:
            continue
        far = np.zeros(3)
        far[axis] = 1e12
        np.testing.assert_allclose(wc.project_points(cam.P, [far])[0], vp[axis, :2],
                                   rtol=1e-5, atol=1e-3 * np.abs(K).max())


def test_vanishing_point_at_infinity_for_axis_parallel_to_image():
    cam = wc.Camera(wc.K_from_params(100, 100, 50, 50), np.eye(3), [0, 0, -10], 100, 100)
    vp = cam.vanishing_points
    np.testing.assert_allclose(vp[0], [1, 0, 0])  # world X parallel to the image: direction (1, 0)
    np.testing.assert_allclose(vp[1], [0, 1, 0])
    np.testing.assert_allclose(vp[2], [50, 50, 1])  # world Z is the optical axis
    np.testing.assert_allclose(cam.origin_image, [50, 50, 1])


def test_project_points_directions_and_principal_plane():
    cam = wc.Camera(wc.K_from_params(100, 120, 50, 40), np.eye(3), [0, 0, 0], 100, 80)
    uv = wc.project_points(cam.P, [[0.1, 0.2, 1.0, 0.0], [1.0, 0.0, 0.0, 1.0]])
    np.testing.assert_allclose(uv[0], [50 + 10, 40 + 24])
    assert np.isnan(uv[1]).all()  # on the principal plane: image at infinity
    np.testing.assert_allclose(wc.depth_from_P(cam.P, [[1.0, 0.0, 0.0]]), [0.0])


def test_project_points_matches_opencv():
    import cv2

    rng = np.random.default_rng(7)
    K = wc.K_from_params(800, 810, 330, 250)  # projectPoints ignores skew
    R = wc.R_from_euler([10, -20, 30], "xyz", degrees=True)
    C = np.array([0.5, -0.3, -4.0])
    X = rng.uniform(-1, 1, (50, 3))
    cam = wc.Camera(K, R, C, 640, 480)
    rvec = cv2.Rodrigues(R)[0]
    uv_cv = cv2.projectPoints(X, rvec, cam.t, K, None)[0][:, 0, :]
    np.testing.assert_allclose(wc.project_points(cam.P, X), uv_cv, atol=1e-9)
