"""Position from landmarks: exact without noise, χ²-consistent covariance over 1,000 trials, the seed's Seattle case."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import stats
from scipy.spatial.transform import Rotation

from warpcam.geometry import WGS84, Camera, K_from_params
from warpcam.geometry.bodies import ecef_from_geodetic
from warpcam.nav.landmarks import (
    C_from_landmark_altitude,
    C_from_landmark_range,
    C_from_landmarks,
    C_from_landmarks_linear,
    geodetic_height,
)

K = K_from_params(2000.0, cx_px=512.0, cy_px=512.0)
SEATTLE = np.array([-2300489.0, -3460794.0, 4881760.0])  # the seed paper's ECEF landmark (eq. 29)


def _orbit_camera(rng, altitude_m=7.0e6 - 6.378e6):
    """A camera above a random point of the Earth, looking down within 3° of nadir, and K."""
    lat, lon = rng.uniform(-60, 60), rng.uniform(-180, 180)
    C = ecef_from_geodetic(lat, lon, altitude_m)[0]
    nadir = -C / np.linalg.norm(C)
    tilt = Rotation.from_rotvec(rng.normal(scale=np.radians(1.5), size=3)).as_matrix()
    cam = Camera.look_at(C, C + tilt @ nadir * 1e6, [0, 0, 1], K, 1024, 1024)
    return cam


def _landmarks(rng, cam, n):
    """n surface points (WGS-84, h = 0..3 km) seen by cam, with their exact pixels."""
    out = []
    while len(out) < n:
        u = rng.uniform(50, 974, 2)
        d = np.linalg.solve(K, [u[0], u[1], 1.0]) @ cam.R
        # intersect with the ellipsoid, then lift by a random height along the ray (still on the ray)
        S = np.diag(1 / WGS84.radii)
        a, b, c = (S @ d) @ (S @ d), 2 * (S @ d) @ (S @ cam.C), (S @ cam.C) @ (S @ cam.C) - 1
        disc = b * b - 4 * a * c
        if disc < 0:
            continue
        lam = (-b - np.sqrt(disc)) / (2 * a) - rng.uniform(0, 3e3)
        out.append(cam.C + lam * d)
    X = np.array(out)
    p = (X - cam.C) @ cam.R.T @ K.T
    return X, p[:, :2] / p[:, 2:3]


@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 20))
def test_noiseless_landmarks_recover_C(seed, n):
    rng = np.random.default_rng(seed)
    cam = _orbit_camera(rng)
    X, x = _landmarks(rng, cam, n)
    np.testing.assert_allclose(C_from_landmarks_linear(K, cam.R, x, X), cam.C, atol=1e-6 * np.linalg.norm(cam.C))
    np.testing.assert_allclose(C_from_landmarks(K, cam.R, x, X).C, cam.C, rtol=0, atol=1e-3)


def test_covariance_chi2_over_1000_trials():
    """5 landmarks, 0.5 px noise, 1,000 seeded trials: Mahalanobis² of the GN error follows χ²(3)."""
    rng = np.random.default_rng(2026)
    m2, lin_err, gn_err = [], [], []
    for _ in range(1000):
        cam = _orbit_camera(rng)
        X, x = _landmarks(rng, cam, 5)
        xn = x + rng.normal(scale=0.5, size=x.shape)
        sol = C_from_landmarks(K, cam.R, xn, X, sigma_px=0.5)
        e = sol.C - cam.C
        m2.append(e @ np.linalg.solve(sol.covariance, e))
        gn_err.append(np.linalg.norm(e))
        lin_err.append(np.linalg.norm(C_from_landmarks_linear(K, cam.R, xn, X) - cam.C))
    m2 = np.array(m2)
    assert stats.kstest(m2, stats.chi2(3).cdf).pvalue > 0.01
    assert 2.8 < m2.mean() < 3.2
    assert np.mean(m2 < stats.chi2(3).ppf(0.95)) == pytest.approx(0.95, abs=0.02)
    assert np.median(gn_err) <= np.median(lin_err) * 1.001  # ML is at least as good as the algebraic solution


def test_seed_seattle_one_landmark_with_range_and_altitude():
    """The seed's eq. 29–30 example: one landmark gives a ray; with the range or the altitude, C exactly."""
    C_true = ecef_from_geodetic(45.0, -120.0, 622e3)[0]
    cam = Camera.look_at(C_true, SEATTLE, [0, 0, 1], K, 1024, 1024)
    p = K @ cam.R @ (SEATTLE - C_true)
    x = p[:2] / p[2]
    rng_m = np.linalg.norm(SEATTLE - C_true)
    np.testing.assert_allclose(C_from_landmark_range(K, cam.R, x, SEATTLE, rng_m).C, C_true, atol=1e-6)
    sol = C_from_landmark_altitude(K, cam.R, x, SEATTLE, 622e3, WGS84)
    np.testing.assert_allclose(sol.C, C_true, atol=1e-3)
    assert geodetic_height(WGS84, sol.C[None])[0] == pytest.approx(622e3, abs=1e-6)
    # The paper's eq. 30, C = K R X − x̃, is nowhere near (not even a length in metres along the ray).
    seed_C = K @ cam.R @ SEATTLE - np.array([x[0], x[1], 1.0])
    assert np.linalg.norm(seed_C - C_true) > 1e9


@pytest.mark.parametrize("mode", ["range", "altitude"])
def test_one_landmark_covariance_matches_monte_carlo(mode):
    rng = np.random.default_rng(4)
    C_true = ecef_from_geodetic(30.0, 10.0, 500e3)[0]
    X = ecef_from_geodetic(31.0, 11.0, 0.0)[0]
    cam = Camera.look_at(C_true, X, [0, 0, 1], K, 1024, 1024)
    p = K @ cam.R @ (X - C_true)
    x = p[:2] / p[2]
    rho = np.linalg.norm(X - C_true)
    errs, cov = [], None
    for _ in range(1000):
        xn = x + rng.normal(scale=0.3, size=2)
        if mode == "range":
            sol = C_from_landmark_range(K, cam.R, xn, X, rho + rng.normal(scale=20.0), sigma_px=0.3,
                                        sigma_range_m=20.0)
        else:
            sol = C_from_landmark_altitude(K, cam.R, xn, X, 500e3 + rng.normal(scale=20.0), WGS84, sigma_px=0.3,
                                           sigma_altitude_m=20.0)
        errs.append(sol.C - C_true)
        cov = sol.covariance
    errs = np.array(errs)
    w, V = np.linalg.eigh(cov)
    proj = errs @ V  # compare variance along the covariance's principal axes
    np.testing.assert_allclose(proj.var(axis=0)[1:], w[1:], rtol=0.15)  # 3σ of a 1,000-sample variance


def test_bad_input():
    rng = np.random.default_rng(0)
    cam = _orbit_camera(rng)
    X, x = _landmarks(rng, cam, 3)
    with pytest.raises(ValueError, match="at least 2 landmarks"):
        C_from_landmarks(K, cam.R, x[:1], X[:1])
    with pytest.raises(ValueError, match="parallel"):
        C_from_landmarks_linear(K, cam.R, np.vstack([x[0], x[0]]), np.vstack([X[0], 2 * X[0] - cam.C]))
    with pytest.raises(ValueError, match="range_m"):
        C_from_landmark_range(K, cam.R, x[0], X[0], -5.0)
    with pytest.raises(ValueError, match="altitude"):
        C_from_landmark_altitude(K, cam.R, x[0], X[0], -1e5, WGS84)
    with pytest.raises(ValueError, match="same number"):
        C_from_landmarks(K, cam.R, x, X[:2])


@given(lat=st.floats(-90, 90), lon=st.floats(-180, 180), h=st.floats(-1e4, 4e7))
def test_geodetic_height_inverts_ecef_from_geodetic(lat, lon, h):
    X = ecef_from_geodetic(lat, lon, h)
    assert geodetic_height(WGS84, X)[0] == pytest.approx(h, abs=1e-6 * max(1.0, abs(h)) + 1e-6)


def test_geodetic_height_refuses_a_triaxial_body():
    from warpcam.geometry import Ellipsoid

    with pytest.raises(ValueError, match="ellipsoid of revolution"):
        geodetic_height(Ellipsoid([0, 0, 0], [3.0, 2.0, 1.0]), [[5.0, 0, 0]])
