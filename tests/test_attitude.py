"""Inertial attitudes: (RA, Dec, roll) ↔ R round trips, the north-up / roll convention, star-tracker cameras."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import warpcam as wc
from warpcam.geometry.attitude import R_from_radec_roll, radec_roll_from_R, star_tracker_camera

ras = st.floats(0.0, 360.0, exclude_max=True)
decs = st.floats(-90.0, 90.0)
rolls = st.floats(-180.0, 180.0, exclude_min=True)


def _unit(ra_deg, dec_deg):
    a, d = math.radians(ra_deg), math.radians(dec_deg)
    return np.array([math.cos(d) * math.cos(a), math.cos(d) * math.sin(a), math.sin(d)])


def _image_of(cam, direction):
    return wc.project_points(cam.P, np.append(direction, 0.0)[None])[0]


def _angle_diff(a, b):
    return abs((a - b + 180.0) % 360.0 - 180.0)


@given(ras, decs, rolls)
def test_rotation_and_boresight(ra, dec, roll):
    R = R_from_radec_roll(ra, dec, roll)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
    assert abs(np.linalg.det(R) - 1) < 1e-14
    np.testing.assert_allclose(R[2], _unit(ra, dec), atol=1e-15)  # camera +z is the boresight


@given(ras, decs, rolls)
def test_round_trip_reproduces_R(ra, dec, roll):
    R = R_from_radec_roll(ra, dec, roll)
    ra2, dec2, roll2 = radec_roll_from_R(R)
    assert 0 <= ra2 < 360 and -90 <= dec2 <= 90 and -180 < roll2 <= 180
    np.testing.assert_allclose(R_from_radec_roll(ra2, dec2, roll2), R, atol=1e-12)
    assert abs(dec2 - dec) < 1e-9


@given(ras, st.floats(-89.0, 89.0), rolls)
def test_round_trip_angles_away_from_the_poles(ra, dec, roll):
    ra2, dec2, roll2 = radec_roll_from_R(R_from_radec_roll(ra, dec, roll))
    assert _angle_diff(ra2, ra) < 1e-9 and abs(dec2 - dec) < 1e-9 and _angle_diff(roll2, roll) < 1e-9


def test_roll_zero_is_look_at_with_north_up():
    for ra, dec in [(0, 0), (101.3, -16.7), (37.9, 89.0), (250, -75)]:
        r = _unit(ra, dec)
        north = np.array([-math.sin(math.radians(dec)) * math.cos(math.radians(ra)),
                          -math.sin(math.radians(dec)) * math.sin(math.radians(ra)), math.cos(math.radians(dec))])
        cam = wc.Camera.look_at([0, 0, 0], r, north, np.eye(3), 10, 10)
        np.testing.assert_allclose(R_from_radec_roll(ra, dec, 0.0), cam.R, atol=1e-15)


@pytest.mark.parametrize("ra, dec", [(0.0, 0.0), (83.8, -5.4), (300.0, 60.0), (10.0, -88.0)])
def test_north_up_east_left_at_roll_zero(ra, dec):
    cam = star_tracker_camera(10.0, 1000, 800, 5.0, ra, dec, 0.0)
    cx, cy = cam.principal_point
    u, v = _image_of(cam, _unit(ra, dec + 0.1))  # slightly north of the boresight
    assert v < cy - 9 and abs(u - cx) < 1e-6  # straight up (−v), 0.1° = 10 px
    u, v = _image_of(cam, _unit(ra + 0.1 / math.cos(math.radians(dec)), dec))  # slightly east
    assert u < cx - 9 and abs(v - cy) < 0.5  # left (−u); the small v offset is the parallel's curvature


def test_positive_roll_turns_north_counter_clockwise():
    cam = star_tracker_camera(10.0, 1000, 1000, 5.0, 120.0, 30.0, 90.0)
    u, v = _image_of(cam, _unit(120.0, 30.1))
    assert u < 500 - 9 and abs(v - 500) < 1e-6  # north now points left


@given(st.floats(0, 360, exclude_max=True), st.floats(-80, 80), rolls)
def test_north_direction_in_the_image(ra, dec, roll):
    """North projects along (−sin ρ, −cos ρ), east along (−cos ρ, sin ρ), through the Warp engine too."""
    cam = star_tracker_camera(10.0, 1000, 1000, 5.0, ra, dec, roll)
    east = _unit(ra + 0.01 / math.cos(math.radians(dec)), dec)
    d = np.array([np.append(_unit(ra, dec + 0.01), 0), np.append(east, 0)])
    res = wc.project(d, cam, device="cpu")
    uv = np.asarray(res.uv[0], dtype=np.float64) - cam.principal_point
    rho = math.radians(roll)
    north, east = uv / np.linalg.norm(uv, axis=1, keepdims=True)
    np.testing.assert_allclose(north, [-math.sin(rho), -math.cos(rho)], atol=1e-3)
    np.testing.assert_allclose(east, [-math.cos(rho), math.sin(rho)], atol=1e-3)


def test_star_tracker_camera():
    cam = star_tracker_camera(15.0, 2048, 1536, 3.45, 10.0, 20.0, 30.0, name="st")
    assert cam.width == 2048 and cam.height == 1536 and cam.name == "st"
    assert np.all(cam.C == 0)
    assert abs(cam.fov_deg.horizontal - 15.0) < 1e-9
    f_px = 1024 / math.tan(math.radians(7.5))
    np.testing.assert_allclose(cam.K, [[f_px, 0, 1024], [0, f_px, 768], [0, 0, 1]], rtol=1e-12)
    np.testing.assert_allclose(cam.R, R_from_radec_roll(10.0, 20.0, 30.0))
    diag = star_tracker_camera(15.0, 2048, 1536, 3.45, 10.0, 20.0, 30.0, axis="diagonal")
    assert abs(diag.fov_deg.diagonal - 15.0) < 1e-9


def test_errors():
    with pytest.raises(ValueError, match=r"dec_deg must lie in \[−90, 90\], got 91"):
        R_from_radec_roll(0, 91, 0)
    with pytest.raises(ValueError, match="must be finite"):
        R_from_radec_roll(np.nan, 0, 0)
    with pytest.raises(ValueError, match="pixel_pitch_um must be a positive number"):
        star_tracker_camera(10, 100, 100, 0.0, 0, 0, 0)
    with pytest.raises(ValueError, match="fov_deg must lie in"):
        star_tracker_camera(180, 100, 100, 5.0, 0, 0, 0)
    with pytest.raises(ValueError, match="rotation matrix"):
        radec_roll_from_R(np.diag([1.0, 1.0, -1.0]))
