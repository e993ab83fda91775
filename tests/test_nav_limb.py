"""Position from the limb: Christian–Robinson exact without noise (sphere, rotated triaxial ellipsoid), WGS-84
from 7,000 km with 0.2 px limb noise (range error < 0.1 %, χ²-consistent covariance), and from a rendered image."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from limb_scene import render_ellipsoid
from scipy.spatial.transform import Rotation

from warpcam.geometry import WGS84, Camera, Ellipsoid, K_from_fov
from warpcam.nav.limb import C_from_limb, limb_distance_px, limb_points_from_body, limb_points_from_image


def _limb_view(C, fov_deg, body=WGS84, aim_deg=None, size=1024):
    """Camera at C looking at the body's centre, or ``aim_deg`` from nadir towards +z (a limb arc)."""
    K = K_from_fov(fov_deg, size, size)
    nadir = (body.center - C) / np.linalg.norm(body.center - C)
    look = nadir
    if aim_deg is not None:
        ax = np.cross(nadir, [0, 0, 1.0])
        look = Rotation.from_rotvec(ax / np.linalg.norm(ax) * np.radians(aim_deg)).apply(nadir)
    up = [0, 0, 1.0] if abs(look[2]) < 0.9 else [1.0, 0, 0]
    return K, Camera.look_at(C, C + look, up, K, size, size).R


@given(seed=st.integers(0, 2**32 - 1), dist=st.floats(1.5, 20.0))
def test_noiseless_triaxial_ellipsoid_exact(seed, dist):
    rng = np.random.default_rng(seed)
    body = Ellipsoid(rng.normal(size=3) * 1e3, rng.uniform(0.6, 1.0, 3) * 1e4,
                     Rotation.random(random_state=rng).as_matrix())
    v = rng.normal(size=3)
    C = body.center + v / np.linalg.norm(v) * dist * body.radii.max()
    half = np.degrees(np.arcsin(1 / dist)) * 1.25  # sees the whole limb
    K, R = _limb_view(C, min(2 * half + 5, 170), body)
    x = limb_points_from_body(K, R, C, body, 50, 1024, 1024)
    assert len(x) == 50
    np.testing.assert_allclose(limb_distance_px(K, R, C, body, x), 0.0, atol=1e-6)
    sol = C_from_limb(K, R, x, body)
    np.testing.assert_allclose(sol.C, C, atol=1e-7 * np.linalg.norm(C - body.center))
    assert sol.rms_px < 1e-6


@pytest.mark.parametrize(("range_m", "fov_deg", "aim_deg"), [
    (7.0e6, 60.0, np.degrees(np.arcsin(WGS84.radii[0] / 7.0e6)) - 15.0),  # 7,000 km from the centre: a limb arc
    (WGS84.radii[0] + 7.0e6, 70.0, None),  # 7,000 km altitude: the whole disc
])
def test_wgs84_from_7000_km_with_0p2_px_noise(range_m, fov_deg, aim_deg):
    rng = np.random.default_rng(7)
    C = np.array([np.cos(0.4), 0.3, np.sin(0.4)])
    C *= range_m / np.linalg.norm(C)
    K, R = _limb_view(C, fov_deg, aim_deg=aim_deg)
    x = limb_points_from_body(K, R, C, WGS84, 3000, 1024, 1024)
    assert len(x) > 500
    rel, m2 = [], []
    for _ in range(300):
        sol = C_from_limb(K, R, x + rng.normal(scale=0.2, size=x.shape), WGS84, sigma_px=0.2)
        e = sol.C - C
        rel.append(abs(np.linalg.norm(sol.C) - range_m) / range_m)
        m2.append(e @ np.linalg.solve(sol.covariance, e))
    assert max(rel) < 1e-3
    assert 2.6 < np.mean(m2) < 3.8  # χ²(3) mean 3


def test_wgs84_from_a_rendered_image():
    """A 512² Lambertian image of WGS-84 from 7,000 km altitude (sun 60° off the line of sight, noise 0.5 %):
    limb points from the image, then the range to < 0.1 %."""
    C = np.array([0.6, -0.5, 0.4])
    C *= (WGS84.radii[0] + 7.0e6) / np.linalg.norm(C)
    K, R = _limb_view(C, 70.0, size=512)
    view = -C / np.linalg.norm(C)
    sun = Rotation.from_rotvec(np.cross(view, [0, 0, 1.0]) / np.linalg.norm(np.cross(view, [0, 0, 1.0]))
                               * np.radians(60)).apply(-view)
    img = render_ellipsoid(K, R, C, WGS84, sun, 512, 512, supersample=3)
    img += np.random.default_rng(0).normal(scale=5.0, size=img.shape)
    x = limb_points_from_image(img, R @ sun, K)
    assert len(x) > 100
    sol = C_from_limb(K, R, x, WGS84, sigma_px=0.2)
    assert abs(np.linalg.norm(sol.C) - np.linalg.norm(C)) / np.linalg.norm(C) < 1e-3
    assert np.linalg.norm(sol.C - C) / np.linalg.norm(C) < 1e-3
    # the extracted points lie on the true limb within a fraction of a pixel
    d = limb_distance_px(K, R, C, WGS84, x)
    assert np.median(np.abs(d)) < 0.15 and abs(np.median(d)) < 0.1


def test_bad_input():
    K, R = _limb_view(np.array([2e7, 0, 0]), 60.0)
    with pytest.raises(ValueError, match="at least 3"):
        C_from_limb(K, R, [[1.0, 2.0], [3.0, 4.0]], WGS84)
    with pytest.raises(ValueError, match="collinear"):
        C_from_limb(K, R, [[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]], WGS84)
    with pytest.raises(ValueError, match="inside the body"):
        limb_points_from_body(K, R, [1.0, 0, 0], WGS84, 10, 1024, 1024)
    with pytest.raises(ValueError, match="no bright body"):
        limb_points_from_image(np.zeros((32, 32)), [0, 0, -1.0], K)
    with pytest.raises(TypeError, match="Ellipsoid"):
        C_from_limb(K, R, np.zeros((3, 2)), "earth")


@pytest.mark.parametrize("phase_deg", [0.0, 60.0, 120.0, 130.0])
def test_position_from_rendered_images_at_any_phase_is_consistent(phase_deg):
    """A 384² Lambertian WGS-84 from 7,000 km at phase angles 0° (full disc: refused before, "the sun is along
    the line of sight"), 60°, 120° and 130° (crescents: the terminator was taken for limb, 196,000 km for
    13,378 km, exit 0). The robust fit keeps the limb, and its covariance — with the common 0.15 px edge
    offset — holds the error (Mahalanobis² below χ²₃'s 99.9 % point)."""
    from warpcam.nav.limb import LIMB_EDGE_BIAS_PX, C_from_limb_robust

    C = np.array([0.6, -0.5, 0.4])
    C *= (WGS84.radii[0] + 7.0e6) / np.linalg.norm(C)
    K, R = _limb_view(C, 70.0, size=384)
    view = -C / np.linalg.norm(C)
    ax = np.cross(view, [0, 0, 1.0])
    sun = Rotation.from_rotvec(ax / np.linalg.norm(ax) * np.radians(phase_deg)).apply(-view)
    img = render_ellipsoid(K, R, C, WGS84, sun, 384, 384, supersample=3)
    img += np.random.default_rng(1).normal(scale=2.0, size=img.shape)
    x = limb_points_from_image(img, R @ sun, K)
    sol, inliers = C_from_limb_robust(K, R, x, WGS84, sigma_px=0.2, bias_px=LIMB_EDGE_BIAS_PX)
    e = sol.C - C
    assert inliers.sum() >= 20 and e @ np.linalg.solve(sol.covariance, e) < 16.3
    assert np.linalg.norm(e) < 0.05 * np.linalg.norm(C)


def test_robust_limb_fit_rejects_other_edges_and_refuses_no_limb():
    """Exact limb points with a third as many points of another edge among them (a terminator-like arc):
    rejected, C exact; points of no single limb: refused, not a confident wrong C."""
    from warpcam.nav.limb import C_from_limb_robust

    C = np.array([0.6, -0.5, 0.4])
    C *= (WGS84.radii[0] + 7.0e6) / np.linalg.norm(C)
    K, R = _limb_view(C, 70.0)
    x = limb_points_from_body(K, R, C, WGS84, 90, 1024, 1024)
    centre = x.mean(axis=0)
    other = centre + 0.6 * (x[:30] - centre)  # an arc inside the disc
    sol, inliers = C_from_limb_robust(K, R, np.vstack([x, other]), WGS84, sigma_px=0.2)
    assert inliers[:len(x)].all() and not inliers[len(x):].any()
    np.testing.assert_allclose(sol.C, C, rtol=1e-6)
    scatter = np.random.default_rng(2).uniform(0, 1024, (60, 2))
    with pytest.raises(ValueError, match=r"of 60 limb points lie on one limb"):
        C_from_limb_robust(K, R, scatter, WGS84, sigma_px=0.2)
