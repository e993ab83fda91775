"""Camera, intrinsics builders, look_at and the stated conventions."""

import cv2
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from strategies import centers, intrinsics, rotations

import warpcam as wc


@given(intrinsics(), rotations(), centers)
def test_camera_derived_quantities(K, R, C):
    cam = wc.Camera(K, R, C, 640, 480, name="c")
    np.testing.assert_allclose(cam.P, K @ R @ np.hstack([np.eye(3), -C[:, None]]), atol=1e-9 * np.abs(K).max())
    np.testing.assert_allclose(cam.M, K @ R, atol=1e-12 * np.abs(K).max())
    np.testing.assert_allclose(cam.t, -R @ C, atol=1e-12 * (1 + np.abs(C).max()))
    np.testing.assert_allclose(cam.p4, K @ cam.t, atol=1e-9 * np.abs(K).max() * (1 + np.abs(C).max()))
    np.testing.assert_allclose(cam.principal_point, K[:2, 2], atol=1e-9 * np.abs(K).max())
    np.testing.assert_allclose(cam.principal_axis, R[2], atol=1e-12)
    back = wc.Camera.from_P(cam.P * -2.5, 640, 480)
    np.testing.assert_allclose(back.K, cam.K, rtol=1e-9, atol=1e-9 * np.abs(K).max())


def test_camera_is_immutable():
    cam = wc.Camera(np.eye(3), np.eye(3), [0, 0, 0], 4, 4)
    with pytest.raises(AttributeError):
        cam.width = 5
    with pytest.raises(ValueError, match="read-only"):
        cam.K[0, 0] = 2.0
    with pytest.raises(ValueError, match="read-only"):
        cam.P[0, 0] = 2.0


def test_look_at_conventions():
    """+z forward, +x right, +y down: world up appears at smaller v."""
    K = wc.K_from_fov(60, 640, 480)
    cam = wc.Camera.look_at([0, -10, 0], [0, 0, 0], [0, 0, 1], K, 640, 480)
    np.testing.assert_allclose(cam.R, [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-15)
    uv = wc.project_points(cam.P, [[0, 0, 0], [1, 0, 0], [0, 0, 1]])
    np.testing.assert_allclose(uv[0], [320, 240])
    assert uv[1, 0] > 320 and uv[1, 1] == pytest.approx(240)  # world +x (right of the view) → +u
    assert uv[2, 1] < 240 and uv[2, 0] == pytest.approx(320)  # world up → −v
    with pytest.raises(ValueError, match="parallel"):
        wc.Camera.look_at([0, 0, 0], [0, 0, 1], [0, 0, 5], K, 640, 480)


def test_pixel_convention_corner_vs_opencv():
    """warpcam: pixel (0, 0) spans [0, 1)²; OpenCV: its center is (0, 0). cx differs by 0.5."""
    K = wc.K_from_fov(90, 4, 2)
    np.testing.assert_allclose(K[:2, 2], [2.0, 1.0])
    K_cv = wc.K_from_fov(90, 4, 2, pixel_convention="opencv")
    np.testing.assert_allclose(K_cv[:2, 2], [1.5, 0.5])
    np.testing.assert_allclose(wc.K_from_K_pixel_convention(K, "corner", "opencv"), K_cv)
    np.testing.assert_allclose(wc.K_from_K_pixel_convention(K_cv, "opencv", "corner"), K)
    # the ray through the center of pixel (0, 0) lands on (0.5, 0.5) in warpcam and (0, 0) in OpenCV
    ray = np.linalg.inv(K) @ [0.5, 0.5, 1.0]
    uv_cv = cv2.projectPoints(ray[None], np.zeros(3), np.zeros(3), K_cv, None)[0][0, 0]
    np.testing.assert_allclose(uv_cv, [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(wc.project_points(wc.P_from_KRC(K, np.eye(3), np.zeros(3)), [ray])[0], [0.5, 0.5])
    with pytest.raises(ValueError, match="pixel_convention"):
        wc.K_from_fov(90, 4, 2, pixel_convention="center")


def test_K_builders():
    np.testing.assert_allclose(wc.K_from_focal_length(4, 400, 300, cx_px=1, cy_px=2, skew_px=3),
                               [[1600, 3, 1], [0, 1200, 2], [0, 0, 1]])
    K = wc.K_from_pixel_pitch(50.0, 5.0, 4000, 3000)  # 50 mm lens, 5 µm pixels
    np.testing.assert_allclose(K, [[10000, 0, 2000], [0, 10000, 1500], [0, 0, 1]])
    K = wc.K_from_pixel_pitch(50.0, 5.0, 4000, 3000, pixel_pitch_y_um=4.0, pixel_convention="opencv")
    np.testing.assert_allclose(K, [[10000, 0, 1999.5], [0, 12500, 1499.5], [0, 0, 1]])
    np.testing.assert_allclose(wc.K_from_fov(90, 200, 100)[0, 0], 100.0)
    np.testing.assert_allclose(wc.K_from_fov(90, 200, 100, axis="vertical")[1, 1], 50.0)
    np.testing.assert_allclose(wc.K_from_fov(90, 300, 400, axis="diagonal")[0, 0], 250.0)
    np.testing.assert_allclose(wc.K_from_fov(90, 200, 100, pixel_aspect=2.0)[1, 1], 50.0)


@pytest.mark.parametrize(("fov", "aspect"), [(5e-324, 1.0), (1e-310, 1.0), (1e-6, 1e-320)])
def test_K_from_fov_refuses_a_focal_length_that_is_not_finite(fov, aspect):
    """A field of view so small (or a pixel aspect so extreme) that f = (W/2) / tan(fov/2) is not a finite positive
    number of pixels is refused with a message naming both, instead of an inf or a division warning."""
    with pytest.raises(ValueError, match=r"fov_deg=.* gives a focal length that is not a finite positive"):
        wc.K_from_fov(fov, 1024, 768, pixel_aspect=aspect)
    assert np.isfinite(wc.K_from_fov(1e-6, 1024, 768)).all()  # tiny but representable: the float64 value
    np.testing.assert_allclose(wc.K_from_fov(1e-6, 1024, 768)[0, 0], 512 / np.tan(np.radians(1e-6) / 2))


@given(st.floats(1.0, 170.0), st.integers(1, 5000), st.integers(1, 5000))
def test_fov_round_trip(fov, W, H):
    for axis, i in (("horizontal", 0), ("vertical", 1), ("diagonal", 2)):
        cam = wc.Camera(wc.K_from_fov(fov, W, H, axis=axis), np.eye(3), np.zeros(3), W, H)
        assert cam.fov_deg[i] == pytest.approx(fov, rel=1e-9)


def test_fov_off_center_principal_point():
    cam = wc.Camera(wc.K_from_params(100, 100, 20, 50), np.eye(3), np.zeros(3), 200, 100)
    expected = np.degrees(np.arctan(20 / 100) + np.arctan(180 / 100))
    assert cam.fov_deg.horizontal == pytest.approx(expected, rel=1e-12)
    assert cam.fov_deg.vertical == pytest.approx(2 * np.degrees(np.arctan(0.5)), rel=1e-12)


def test_import_is_light_and_lazy_names_are_kept():
    """``import warpcam`` loads neither Warp nor the engine; a lazy name (``wc.project``) loads on first use, is
    the engine's own object and is then a plain module attribute; an unknown name is an AttributeError."""
    import subprocess
    import sys

    code = """
import sys
import warpcam as wc
assert "warp" not in sys.modules and "warpcam.engine" not in sys.modules
assert "project" not in vars(wc)
f = wc.project
from warpcam.engine import project
assert f is project and vars(wc)["project"] is project and "warp" in sys.modules
try:
    wc.no_such_name
except AttributeError as e:
    assert "no_such_name" in str(e)
else:
    raise AssertionError("no AttributeError")
print("ok")
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr
