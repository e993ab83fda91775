"""Body occlusion and Earth/Moon-scale precision: ECEF cameras, star trackers, lunar distances."""

import numpy as np
import pytest
from engine_reference import BITS, reference

import warpcam as wc


def blocked_by_closest_approach(body, C, Xh, band=1e-9):
    """Independent test: the segment (or ray) is blocked when its closest approach to the body center, in the
    body's unit-sphere frame, lies inside the unit sphere before the end point. Returns (blocked, ambiguous)."""
    S = body.R_body / body.radii[:, None]
    c = S @ (C - body.center)
    T = Xh[:, 3]
    e = (Xh[:, :3] - np.outer(T, C)) @ S.T
    point = T != 0
    e[point] /= T[point, None]
    length = np.linalg.norm(e, axis=1)
    s_max = np.where(point, 1.0, np.inf)
    s_star = np.clip(-(e @ c) / np.einsum("ij,ij->i", e, e), 0.0, s_max)
    closest = c + s_star[:, None] * e
    r2 = np.einsum("ij,ij->i", closest, closest)
    # a point on the surface facing the camera has its closest approach at s = 1 with r² = |X|² ≈ 1
    blocked = (r2 < 1.0) & ~(point & (s_star >= 1.0))
    ambiguous = np.abs(r2 - 1.0) < band * np.maximum(1.0, length)
    return blocked, ambiguous


def _nadir_camera(lat, lon, alt, fov, size):
    C = wc.ecef_from_geodetic(lat, lon, alt)[0]
    target = wc.ecef_from_geodetic(lat + 3.0, lon + 2.0, 0.0)[0]
    up = np.array([0.0, 0.0, 1.0])
    return wc.Camera.look_at(C, target, up, wc.K_from_fov(fov, size, size), size, size)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_ecef_camera_500km_above_wgs84(device, dtype):
    rng = np.random.default_rng(10)
    cam = _nadir_camera(47.6, -122.3, 500e3, 60.0, 2048)
    n = 200_000
    lat = 47.6 + rng.uniform(-25, 25, n)
    lon = -122.3 + rng.uniform(-35, 35, n)
    h = rng.uniform(0, 8000, n)
    X = wc.ecef_from_geodetic(lat, lon, h).astype(dtype)
    Xd = X.astype(np.float64)
    r = wc.project(X, cam, device=device)
    uv, _depth, bits, edge = reference(Xd, cam)
    vis = (bits == 0) & (np.asarray(r.culled)[0] == 0)
    assert vis.sum() > 10_000
    assert np.abs(np.asarray(r.uv)[0][vis] - uv[vis]).max() < 1e-3
    away = edge > 1e-4
    np.testing.assert_array_equal(np.asarray(r.culled)[0][away], bits[away])


def test_ecef_limb_hides_the_far_side(device):
    rng = np.random.default_rng(11)
    cam = _nadir_camera(10.0, 20.0, 500e3, 150.0, 1024)
    lat = rng.uniform(-90, 90, 100_000)
    lon = rng.uniform(-180, 180, 100_000)
    X = wc.ecef_from_geodetic(lat, lon, rng.uniform(0, 9000, 100_000))
    Xh = np.hstack([X, np.ones((len(X), 1))])
    r = wc.project(X, cam, device=device, body=wc.WGS84)
    plain = wc.project(X, cam, device=device)
    blocked, ambiguous = blocked_by_closest_approach(wc.WGS84, cam.C, Xh)
    considered = (np.asarray(plain.culled)[0] == 0) & ~ambiguous
    got = (np.asarray(r.culled)[0] & BITS["body"]) != 0
    np.testing.assert_array_equal(got[considered], blocked[considered])
    assert blocked[considered].sum() > 100 and (~blocked[considered]).sum() > 100
    assert np.array_equal(wc.line_of_sight_blocked(wc.WGS84, cam.C, X)[considered], blocked[considered])


def test_star_tracker_in_orbit_sees_stars_not_behind_earth(device):
    rng = np.random.default_rng(12)
    C = wc.ecef_from_geodetic(0.0, 0.0, 500e3)[0]
    # boresight 65° from zenith: the Earth's limb (68° from nadir) crosses the 20° field
    zenith = C / np.linalg.norm(C)
    east = np.array([0.0, 1.0, 0.0])
    look = np.cos(np.radians(65 + 90 - 68)) * zenith + np.sin(np.radians(65 + 90 - 68)) * east
    look = np.cos(np.radians(90 + 22)) * zenith + np.sin(np.radians(90 + 22)) * east
    K = wc.K_from_pixel_pitch(35.0, 3.0, 4096, 4096)
    cam = wc.Camera.look_at(C, C + look, zenith, K, 4096, 4096)
    d = rng.normal(size=(400_000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    stars = np.hstack([d, np.zeros((len(d), 1))])
    r = wc.project(stars.astype(np.float32), cam, device=device, body=wc.WGS84)
    uv, _depth, bits, edge = reference(stars, cam)
    blocked, ambiguous = blocked_by_closest_approach(wc.WGS84, C, stars)
    expected = bits.copy()
    expected[(bits == 0) & blocked] |= BITS["body"]
    sure = (edge > 1e-4) & ~ambiguous
    np.testing.assert_array_equal(np.asarray(r.culled)[0][sure], expected[sure])
    vis = (expected == 0) & (np.asarray(r.culled)[0] == 0)
    in_fov = bits == 0
    assert vis.sum() > 100 and (in_fov & blocked).sum() > 100  # both sides of the limb are in the field
    assert np.abs(np.asarray(r.uv)[0][vis] - uv[vis]).max() < 1e-3


def test_lunar_distance_precision(device):
    """A camera 100 km above the Moon, in Earth-centered coordinates (|X| ≈ 3.8e8 m)."""
    rng = np.random.default_rng(13)
    moon_c = np.array([3.844e8, 1.2e7, -3.1e7])
    moon = wc.Ellipsoid.sphere(moon_c, 1737.4e3)
    up = np.array([0.0, 0.0, 1.0])
    radial = np.array([-1.0, 0.2, 0.1]) / np.linalg.norm([-1.0, 0.2, 0.1])
    C = moon_c + radial * (1737.4e3 + 100e3)
    cam = wc.Camera.look_at(C, moon_c, up, wc.K_from_fov(30.0, 4096, 3072), 4096, 3072)
    dirs = radial + rng.normal(size=(100_000, 3)) * 0.012
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    X = moon_c + dirs * (1737.4e3 + rng.uniform(-5e3, 5e3, (len(dirs), 1)))
    r = wc.project(X, cam, device=device, body=wc.Ellipsoid.sphere(moon_c, 1737.4e3 - 6e3))
    uv, depth, bits, _edge = reference(X, cam)
    vis = (bits == 0) & (np.asarray(r.culled)[0] == 0)
    assert vis.sum() > 10_000
    assert np.abs(np.asarray(r.uv)[0][vis] - uv[vis]).max() < 1e-3
    np.testing.assert_allclose(np.asarray(r.depth)[0][vis], depth[vis], rtol=1e-6)
    assert moon.radii[0] == 1737.4e3


def test_camera_inside_body_sees_nothing():
    cam = wc.Camera(wc.K_from_params(100, 100, 50, 50), np.eye(3), [0, 0, 0], 100, 100)
    r = wc.project([[0, 0, 5.0, 1.0], [0, 0, 1.0, 0.0]], cam, device="cpu", body=wc.Ellipsoid.sphere([0, 0, 0], 1.0))
    assert np.all(r.culled[0] == BITS["body"])
