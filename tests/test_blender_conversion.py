"""Blender camera parameters ↔ K, R, C (pure NumPy; the bpy oracle is in test_blender_bpy.py)."""

import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from strategies import centers, rotations

import warpcam as wc
from warpcam.geometry.blender import (
    BlenderCameraParams,
    K_from_blender,
    RC_from_matrix_world,
    blender_from_camera,
    blender_params_from_dict,
    camera_from_blender,
    crop_rect_from_blender,
    dict_from_blender_params,
    matrix_world_from_RC,
    render_size_from_blender,
    resolved_sensor_fit,
)


def assert_same_camera(a, b, rtol=1e-9):
    assert type(a) is type(b)
    assert (a.width, a.height) == (b.width, b.height)
    np.testing.assert_allclose(a.K, b.K, rtol=rtol, atol=rtol * np.abs(a.K).max())
    np.testing.assert_allclose(a.R, b.R, atol=rtol)
    np.testing.assert_allclose(a.C, b.C, atol=rtol * (1 + np.abs(a.C).max()))


@st.composite
def sizes(draw):
    return draw(st.integers(4, 8000)), draw(st.integers(4, 8000))


@st.composite
def cameras_without_skew(draw, orthographic=False):
    """Random finite (or orthographic) camera Blender can hold: fx/fy within [1/200, 200], lens ≥ 1 mm."""
    W, H = draw(sizes())
    fx = draw(st.floats(0.05, 20.0)) * W
    fy = fx / draw(st.floats(0.2, 5.0))
    cx = draw(st.floats(-1.0, 2.0)) * W
    cy = draw(st.floats(-1.0, 2.0)) * H
    K = [[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]]
    cls = wc.OrthographicCamera if orthographic else wc.Camera
    return cls(K, draw(rotations()), draw(centers), W, H, "cam")


@st.composite
def blender_params(draw):
    """Any valid Blender camera (all fits, percentages, pixel aspects, shifts, both types)."""
    rx, ry = draw(st.integers(4, 6000)), draw(st.integers(4, 6000))
    pct = draw(st.integers(max(1, math.ceil(100 * 4 / min(rx, ry))), 400))
    mw = matrix_world_from_RC(draw(rotations()), draw(centers))
    mw[:3, :3] *= draw(st.floats(0.01, 100.0))
    crop = None
    if draw(st.booleans()):  # a render region cropped to, at least a pixel each way
        W, H = rx * pct // 100, ry * pct // 100
        x0, y0 = draw(st.floats(0.0, 1.0 - 1.5 / W)), draw(st.floats(0.0, 1.0 - 1.5 / H))
        crop = (x0, draw(st.floats(x0 + 1.5 / W, 1.0)), y0, draw(st.floats(y0 + 1.5 / H, 1.0)))
    return BlenderCameraParams(
        crop_border=crop,
        lens_mm=draw(st.floats(1.0, 5000.0)),
        sensor_width_mm=draw(st.floats(1.0, 100.0)),
        sensor_height_mm=draw(st.floats(1.0, 100.0)),
        sensor_fit=draw(st.sampled_from(["AUTO", "HORIZONTAL", "VERTICAL"])),
        shift_x=draw(st.floats(-2.0, 2.0)),
        shift_y=draw(st.floats(-2.0, 2.0)),
        resolution_x=rx,
        resolution_y=ry,
        resolution_percentage=pct,
        pixel_aspect_x=draw(st.floats(1.0, 200.0)),
        pixel_aspect_y=draw(st.floats(1.0, 200.0)),
        type=draw(st.sampled_from(["PERSP", "ORTHO"])),
        ortho_scale=draw(st.floats(1e-3, 1e4)),
        matrix_world=mw,
    )


# -- forward: the reference doc's formulas on hand-computed cases ----------------------------------

def test_default_camera():
    """Blender's default camera: 50 mm on a 36 mm sensor, 1920×1080, AUTO → horizontal."""
    cam = camera_from_blender(BlenderCameraParams(), name="Camera")
    fx = 50 / 36 * 1920
    np.testing.assert_allclose(cam.K, [[fx, 0, 960], [0, fx, 540], [0, 0, 1]], rtol=1e-15)
    np.testing.assert_allclose(cam.R, np.diag([1.0, -1.0, -1.0]), atol=0)
    assert (cam.width, cam.height, cam.name) == (1920, 1080, "Camera")


def test_vertical_fit_percentage_pixel_aspect_shift_by_hand():
    """W=960, H=540, par=0.75, view_fac=par·H=405: fx=50/24·405, fy=fx/par, cx=480−0.1·405, cy=270−0.07·405/par."""
    p = BlenderCameraParams(lens_mm=50, sensor_height_mm=24, sensor_fit="VERTICAL", shift_x=0.1, shift_y=-0.07,
                            resolution_x=1920, resolution_y=1080, resolution_percentage=50,
                            pixel_aspect_x=2, pixel_aspect_y=1.5)
    np.testing.assert_allclose(K_from_blender(p), [[843.75, 0, 439.5], [0, 1125.0, 232.2], [0, 0, 1]], rtol=1e-14)
    ortho = K_from_blender(dataclasses.replace(p, type="ORTHO", ortho_scale=5.0))
    np.testing.assert_allclose(ortho, [[81.0, 0, 439.5], [0, 108.0, 232.2], [0, 0, 1]], rtol=1e-14)


@pytest.mark.parametrize(("res", "aspect", "fit"), [
    ((1920, 1080), (1, 1), "HORIZONTAL"),
    ((1080, 1920), (1, 1), "VERTICAL"),
    ((1000, 1000), (1, 1), "HORIZONTAL"),       # ties go horizontal (≥)
    ((1000, 900), (1, 2), "VERTICAL"),          # 1·1000 < 2·900
    ((1000, 1900), (2, 1), "HORIZONTAL"),       # 2·1000 ≥ 1·1900
])
def test_auto_fit_resolution(res, aspect, fit):
    p = BlenderCameraParams(resolution_x=res[0], resolution_y=res[1], pixel_aspect_x=aspect[0],
                            pixel_aspect_y=aspect[1])
    assert resolved_sensor_fit(p) == fit


def test_auto_portrait_uses_sensor_width_against_height():
    """AUTO resolved vertical still divides by sensor_width (the declared fit), against par·H."""
    p = BlenderCameraParams(resolution_x=1080, resolution_y=1920, sensor_width_mm=36, sensor_height_mm=24)
    assert camera_from_blender(p).K[0, 0] == pytest.approx(50 / 36 * 1920, rel=1e-15)
    v = dataclasses.replace(p, sensor_fit="VERTICAL")
    assert camera_from_blender(v).K[0, 0] == pytest.approx(50 / 24 * 1920, rel=1e-15)
    h = dataclasses.replace(p, sensor_fit="HORIZONTAL")
    assert camera_from_blender(h).K[0, 0] == pytest.approx(50 / 36 * 1080, rel=1e-15)


def test_resolution_percentage_truncates_like_blender():
    p = BlenderCameraParams(resolution_x=1001, resolution_y=999, resolution_percentage=50)
    assert render_size_from_blender(p) == (500, 499)


def test_extrinsics_match_look_at():
    """A Blender camera at (0, −10, 0) rotated 90° about X looks along +Y with +Z up: look_at's camera."""
    a = np.radians(90)
    rot = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    mw = np.eye(4)
    mw[:3, :3], mw[:3, 3] = rot * 3.0, [0, -10, 0]       # object scale 3 is ignored
    R, C = RC_from_matrix_world(mw)
    ref = wc.Camera.look_at([0, -10, 0], [0, 0, 0], [0, 0, 1], np.eye(3), 4, 4)
    np.testing.assert_allclose(R, ref.R, atol=1e-15)
    np.testing.assert_allclose(C, [0, -10, 0], atol=0)


def test_float32_matrix_world_is_orthonormalised():
    R = wc.R_from_euler([0.3, -0.2, 1.1], "ZYX")
    mw = matrix_world_from_RC(R, [1.0, 2.0, 3.0]).astype(np.float32).astype(np.float64)
    R2, _ = RC_from_matrix_world(mw)
    np.testing.assert_allclose(R2 @ R2.T, np.eye(3), atol=1e-14)
    np.testing.assert_allclose(R2, R, atol=1e-6)


# -- round trips -----------------------------------------------------------------------------------

@given(cameras_without_skew(), st.floats(1.0, 100.0))
def test_camera_round_trip(cam, sensor_width_mm):
    sensor_width_mm = max(sensor_width_mm, 1.001 * cam.width / cam.K[0, 0])        # keep lens ≥ 1 mm
    params, residual = blender_from_camera(cam, sensor_width_mm)
    assert residual == 0.0
    assert params.sensor_fit == "HORIZONTAL" and params.resolution_percentage == 100
    assert min(params.pixel_aspect_x, params.pixel_aspect_y) == 1.0
    back = camera_from_blender(params, cam.name)
    assert_same_camera(cam, back)
    assert back.name == "cam"
    np.testing.assert_allclose(back.P, cam.P, rtol=1e-9, atol=1e-9 * np.abs(cam.P).max())


@given(cameras_without_skew(orthographic=True))
def test_orthographic_round_trip(cam):
    params, residual = blender_from_camera(cam)
    assert params.type == "ORTHO" and residual == 0.0
    assert params.ortho_scale == pytest.approx(cam.width / cam.K[0, 0], rel=1e-12)
    assert_same_camera(cam, camera_from_blender(params, cam.name))


@given(blender_params())
def test_params_round_trip_through_camera(params):
    """Any Blender camera → K, R, C → (HORIZONTAL, 100 %) params → the same K, R, C."""
    cam = camera_from_blender(params)
    assert isinstance(cam, wc.OrthographicCamera if params.type == "ORTHO" else wc.Camera)
    assume(min(cam.width, cam.height) >= 4)  # a crop can render fewer pixels than a resolution can say
    W, _ = render_size_from_blender(params)
    par = params.pixel_aspect_y / params.pixel_aspect_x
    assert cam.K[0, 0] / cam.K[1, 1] == pytest.approx(par, rel=1e-12)
    sensor = max(36.0, 1.001 * W / cam.K[0, 0])
    again, residual = blender_from_camera(cam, sensor)
    assert residual == 0.0
    assert_same_camera(cam, camera_from_blender(again))


@given(blender_params())
def test_params_dict_round_trip(params):
    d = dict_from_blender_params(params)
    back = blender_params_from_dict(d)
    for f in dataclasses.fields(BlenderCameraParams):
        np.testing.assert_array_equal(getattr(back, f.name), getattr(params, f.name))
    assert all(isinstance(v, (int, float, str, list)) for v in d.values())
    # the whole frame writes no crop_border: the files of before the field, which earlier readers take
    assert ("crop_border" in d) == (params.crop_border is not None)
    assert "crop_border" not in d or [type(v) for v in d["crop_border"]] == [float] * 4
    assert json.loads(json.dumps(d)) == d


@given(blender_params())
def test_crop_is_the_frames_image_less_its_corner(params):
    """A cropped render's camera sees every point where the whole frame's camera does, less the crop's corner
    (in the frame's pixels, from its top-left corner); the corner and size are Blender's truncations."""
    whole = camera_from_blender(dataclasses.replace(params, crop_border=None))
    cam = camera_from_blender(params)
    x0, y0, w, h = crop_rect_from_blender(params)
    assert (cam.width, cam.height) == (w, h)
    if params.crop_border is None:
        assert (x0, y0, w, h) == (0, 0, whole.width, whole.height)
    else:
        bx0, bx1, by0, by1 = (np.float32(b) for b in params.crop_border)
        W, H = np.float32(whole.width), np.float32(whole.height)
        assert (x0, x0 + w) == (math.floor(bx0 * W), math.floor(bx1 * W))
        assert (H - y0, H - y0 - h) == (math.floor(by1 * H), math.floor(by0 * H))
    X = np.random.default_rng(0).normal(size=(20, 3)) + whole.C + 5 * whole.R[2]
    np.testing.assert_allclose(wc.project_points(cam.P, X), wc.project_points(whole.P, X) - [x0, y0],
                               rtol=1e-9, atol=1e-9 * max(whole.width, whole.height))


# -- what Blender cannot hold -----------------------------------------------------------------------

def test_skew_residual_is_the_largest_pixel_error():
    K = wc.K_from_params(1200.0, 1100.0, 700.0, 300.0, skew_px=4.0)
    cam = wc.Camera(K, wc.R_from_euler([0.1, 0.2, 0.3], "ZYX"), [1, 2, 3], 1280, 720)
    params, residual = blender_from_camera(cam)
    assert residual == pytest.approx(4.0 * (720 - 300) / 1100.0, rel=1e-12)
    back = camera_from_blender(params)
    u, v = np.meshgrid(np.linspace(0, 1280, 33), np.linspace(0, 720, 33))
    rays = np.linalg.solve(K, np.stack([u.ravel(), v.ravel(), np.ones(u.size)]))
    X = (rays.T * 5.0) @ cam.R + cam.C
    err = np.abs(wc.project_points(back.P, X) - wc.project_points(cam.P, X)).max()
    assert err == pytest.approx(residual, rel=1e-9)
    with pytest.raises(ValueError, match=r"no skew.*max_residual_px"):
        blender_from_camera(cam, max_residual_px=1.0)


@pytest.mark.parametrize(("K", "size", "match"), [
    ([[10.0, 0, 50], [0, 10, 50], [0, 0, 1]], (100, 100),
     r"below Blender's minimum lens of 1 mm.*sensor_width_mm ≥ 10"),
    ([[1000.0, 0, 50], [0, 4, 50], [0, 0, 1]], (100, 100), "beyond Blender's limit of 200"),
    ([[4.0, 0, 50], [0, 1000, 50], [0, 0, 1]], (100, 100), "beyond Blender's limit of 200"),
    ([[1000.0, 0, 1], [0, 1000, 1], [0, 0, 1]], (3, 100), r"width 3 px is outside Blender's resolution range"),
    ([[1000.0, 0, 1], [0, 1000, 1], [0, 0, 1]], (100, 70000), r"height 70000 px is outside"),
])
def test_unrepresentable_cameras(K, size, match):
    cam = wc.Camera(K, np.eye(3), [0, 0, 0], *size)
    with pytest.raises(ValueError, match=match):
        blender_from_camera(cam, 1.0 if "lens" in match else 36.0)


def test_blender_from_camera_rejects_non_cameras():
    with pytest.raises(TypeError, match="Camera or OrthographicCamera"):
        blender_from_camera(np.eye(3, 4))


# -- hostile parameters ------------------------------------------------------------------------------

@pytest.mark.parametrize(("kwargs", "exc", "match"), [
    ({"lens_mm": 0.5}, ValueError, r"lens_mm must be ≥ 1 \(Blender's minimum\)"),
    ({"lens_mm": float("nan")}, ValueError, "lens_mm must be finite"),
    ({"lens_mm": "50"}, TypeError, "lens_mm must be a real number"),
    ({"lens_mm": True}, TypeError, "lens_mm must be a real number"),
    ({"sensor_width_mm": 0.0}, ValueError, "sensor_width_mm must be ≥ 1"),
    ({"sensor_height_mm": -24.0}, ValueError, "sensor_height_mm must be ≥ 1"),
    ({"shift_x": float("inf")}, ValueError, "shift_x must be finite"),
    ({"pixel_aspect_x": 0.5}, ValueError, r"pixel_aspect_x must lie in Blender's range \[1.0, 200.0\]"),
    ({"pixel_aspect_y": 201.0}, ValueError, "pixel_aspect_y must lie in Blender's range"),
    ({"resolution_x": 1920.0}, TypeError, "resolution_x must be an integer"),
    ({"resolution_y": 2}, ValueError, r"resolution_y must lie in Blender's range \[4, 65536\]"),
    ({"resolution_percentage": 0}, ValueError, "resolution_percentage must lie in Blender's range"),
    ({"resolution_x": 4, "resolution_percentage": 10}, ValueError, "rounds to an empty image"),
    ({"sensor_fit": "DIAGONAL"}, ValueError, "sensor_fit must be one of"),
    ({"type": "PANO"}, ValueError, "panoramic camera has no K"),
    ({"type": "persp"}, ValueError, "type must be one of"),
    ({"ortho_scale": 0.0}, ValueError, "ortho_scale must be positive"),
    ({"clip_start": 0.0}, ValueError, "clip_start must be ≥ 1e-06"),
    ({"matrix_world": np.eye(3)}, ValueError, r"matrix_world must have shape \(4, 4\)"),
    ({"matrix_world": np.full((4, 4), np.nan)}, ValueError, "matrix_world must be finite"),
    ({"matrix_world": np.ones((4, 4))}, ValueError, r"last row \(0, 0, 0, 1\)"),
])
def test_bad_params(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        BlenderCameraParams(**kwargs)


@pytest.mark.parametrize(("axes", "match"), [
    (np.diag([1.0, 1.0, 0.0]), "zero-length axis"),
    (np.array([[1.0, 0.5, 0], [0, 1, 0], [0, 0, 1]]), "sheared"),
    (np.diag([1.0, 1.0, -1.0]), "mirrors"),
])
def test_bad_matrix_world(axes, match):
    mw = np.eye(4)
    mw[:3, :3] = axes
    with pytest.raises(ValueError, match=match):
        camera_from_blender(BlenderCameraParams(matrix_world=mw))


def test_params_are_frozen_and_read_only():
    p = BlenderCameraParams()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.lens_mm = 35.0
    with pytest.raises(ValueError, match="read-only"):
        p.matrix_world[0, 0] = 2.0


def test_params_dict_hostile():
    d = dict_from_blender_params(BlenderCameraParams())
    with pytest.raises(ValueError, match=r"missing keys \['lens_mm'\]"):
        blender_params_from_dict({k: v for k, v in d.items() if k != "lens_mm"})
    with pytest.raises(ValueError, match=r"unknown keys \['focal'\]"):
        blender_params_from_dict({**d, "focal": 50})
    with pytest.raises(TypeError, match="must be a dict"):
        blender_params_from_dict([1, 2])
    with pytest.raises(ValueError, match="sensor_fit must be one of"):
        blender_params_from_dict({**d, "sensor_fit": None})
