"""The one home of the sky and geodesy formulas: (RA, Dec) ↔ unit vector and the tangent frame
(geometry.attitude), geodetic → ECEF and the radii of curvature (geometry.bodies), and the
camera-at-infinity test (geometry.decompose), against pyerfa, finite differences and NumPy's rank."""

import erfa
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from strategies import intrinsics, rotations

import warpcam as wc

ra_rad = st.floats(-10.0, 10.0)
dec_rad = st.floats(-np.pi / 2, np.pi / 2)


@given(ra=ra_rad, dec=dec_rad)
def test_unit_vector_from_radec_is_erfa_s2c(ra, dec):
    np.testing.assert_allclose(wc.unit_vector_from_radec(ra, dec), erfa.s2c(ra, dec), rtol=0, atol=1e-15)


@given(ra=ra_rad, dec=dec_rad)
def test_tangent_frame_is_the_derivative_of_the_unit_vector(ra, dec):
    r, e, n = wc.tangent_frame_from_radec(ra, dec)
    h = 1e-6
    dr_ddec = (erfa.s2c(ra, dec + h) - erfa.s2c(ra, dec - h)) / (2 * h)
    dr_dra = (erfa.s2c(ra + h, dec) - erfa.s2c(ra - h, dec)) / (2 * h)
    np.testing.assert_allclose(n, dr_ddec, atol=1e-8)  # north = ∂r/∂δ
    np.testing.assert_allclose(e * np.cos(dec), dr_dra, atol=1e-8)  # east = ∂r/∂α / cos δ
    np.testing.assert_allclose(np.cross(e, n), r, atol=1e-15)  # right-handed, e × n = r


def test_vectorised_shapes_broadcast():
    ra = np.linspace(0, 6, 5)[:, None]
    dec = np.linspace(-1.5, 1.5, 4)[None, :]
    r, e, n = wc.tangent_frame_from_radec(ra, dec)
    assert r.shape == e.shape == n.shape == (5, 4, 3)
    np.testing.assert_allclose(r.reshape(-1, 3), erfa.s2c(*np.broadcast_arrays(ra, dec)).reshape(-1, 3), atol=1e-15)


@given(v=st.lists(st.floats(-1e3, 1e3), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) > 1e-3))
def test_radec_from_unit_vector_is_erfa_c2s(v):
    ra, dec = wc.radec_from_unit_vector(v)
    ra_ref, dec_ref = erfa.c2s(np.asarray(v, float))
    assert 0.0 <= ra < 2 * np.pi
    np.testing.assert_allclose(dec, dec_ref, atol=1e-14)
    if np.hypot(v[0], v[1]) > 1e-9 * np.linalg.norm(v):  # RA is free at the poles
        assert abs((ra - ra_ref + np.pi) % (2 * np.pi) - np.pi) < 1e-13


def test_radec_from_unit_vector_refuses_wrong_shapes():
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\)"):
        wc.radec_from_unit_vector([1.0, 0.0])


@given(lat=st.floats(-90.0, 90.0), lon=st.floats(-180.0, 180.0), h=st.floats(-1e4, 1e6))
def test_ecef_from_geodetic_is_erfa_gd2gc(lat, lon, h):
    X = wc.ecef_from_geodetic(lat, lon, h)
    np.testing.assert_allclose(X[0], erfa.gd2gc(1, np.radians(lon), np.radians(lat), h), rtol=0, atol=2e-8)


def test_radii_of_curvature_are_the_lengths_of_the_geodetic_tangents():
    lat = np.linspace(-89.0, 89.0, 37)
    M, N = wc.radii_of_curvature(np.radians(lat))
    d = 1e-4  # degrees
    dlat = wc.ecef_from_geodetic(lat + d, 10.0, 0.0) - wc.ecef_from_geodetic(lat - d, 10.0, 0.0)
    dlon = wc.ecef_from_geodetic(lat, 10.0 + d, 0.0) - wc.ecef_from_geodetic(lat, 10.0 - d, 0.0)
    step = np.radians(2 * d)
    np.testing.assert_allclose(np.linalg.norm(dlat, axis=1) / step, M, rtol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(dlon, axis=1) / step, N * np.cos(np.radians(lat)), rtol=1e-9)


def test_ecef_from_geodetic_on_a_moved_rotated_body_lies_on_it():
    R_body = wc.R_from_euler([10, 20, 30], "xyz", degrees=True)
    body = wc.Ellipsoid([1e8, 2e7, -3e6], [3.0e6, 3.0e6, 2.5e6], R_body)
    X = wc.ecef_from_geodetic(np.linspace(-80, 80, 9), np.linspace(-170, 170, 9), 0.0, body)
    np.testing.assert_allclose(np.linalg.norm(body.unit_frame(X), axis=1), 1.0, atol=1e-14)
    with pytest.raises(ValueError, match="revolution"):
        wc.ecef_from_geodetic(0.0, 0.0, 0.0, wc.Ellipsoid([0, 0, 0], [1, 2, 3]))


@given(K=intrinsics(), R=rotations(), rank=st.sampled_from([2, 3]))
def test_is_at_infinity_is_a_singular_M(K, R, rank):
    M = K @ R
    if rank == 2:
        u, s, vt = np.linalg.svd(M)
        M = u @ np.diag([s[0], s[1], 0.0]) @ vt
    P = np.hstack([M, [[1.0], [2.0], [3.0]]])
    assert wc.is_at_infinity(P) == (np.linalg.matrix_rank(M) < 3)
    assert wc.is_at_infinity(-1e-7 * P) == wc.is_at_infinity(P)  # any scale and sign


def test_orthographic_camera_P_is_at_infinity():
    cam = wc.OrthographicCamera(wc.K_from_params(100.0, 100.0, 320.0, 240.0), np.eye(3), [0, 0, 0], 640, 480)
    assert wc.is_at_infinity(cam.P) and not wc.is_at_infinity(wc.Camera(cam.K, cam.R, cam.C, 640, 480).P)
