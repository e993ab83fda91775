"""Wahba solvers against SciPy's align_vectors, the QUEST covariance against Monte Carlo, RANSAC with outliers."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from warpcam.nav import (
    R_from_directions,
    R_from_directions_ransac,
    R_from_quaternion,
    attitude_covariance,
    attitude_error_rad,
)

METHODS = ["svd", "q-method", "quest"]


def _unit(rng, n):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _noisy(b, sigma, rng):
    """Directions perturbed by isotropic tangent noise of σ per axis."""
    e = rng.normal(scale=sigma, size=b.shape)
    e -= np.sum(e * b, axis=1, keepdims=True) * b
    out = b + e
    return out / np.linalg.norm(out, axis=1, keepdims=True)


@pytest.mark.parametrize("method", METHODS)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 40))
def test_noiseless_recovers_R(method, seed, n):
    rng = np.random.default_rng(seed)
    R = Rotation.random(random_state=rng).as_matrix()
    r = _unit(rng, n)
    sol = R_from_directions(r @ R.T, r, method=method)
    np.testing.assert_allclose(sol.R, R, atol=1e-9)
    assert sol.residuals_rad.max() < 1e-8


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("seed", range(5))
def test_noisy_matches_scipy_align_vectors(method, seed):
    rng = np.random.default_rng(seed)
    R = Rotation.random(random_state=rng).as_matrix()
    r = _unit(rng, 25)
    b = _noisy(r @ R.T, 1e-3, rng)
    w = rng.uniform(0.5, 2.0, 25)
    ref = Rotation.align_vectors(b, r, weights=w)[0].as_matrix()
    np.testing.assert_allclose(R_from_directions(b, r, weights=w, method=method).R, ref, atol=1e-10)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("axis", [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]])
def test_rotations_near_180_degrees(method, axis):
    rng = np.random.default_rng(3)
    R = Rotation.from_rotvec(np.pi * np.array(axis) / np.linalg.norm(axis)).as_matrix()
    r = _unit(rng, 6)
    np.testing.assert_allclose(R_from_directions(r @ R.T, r, method=method).R, R, atol=1e-9)


def test_quaternion_convention_is_the_transpose_of_scipy_active_matrix():
    rng = np.random.default_rng(0)
    for q in rng.normal(size=(20, 4)):
        np.testing.assert_allclose(R_from_quaternion(q), Rotation.from_quat(q).as_matrix().T, atol=1e-12)


@pytest.mark.parametrize("method", METHODS)
def test_covariance_matches_monte_carlo(method):
    """Sample covariance of δθ over 1,200 noisy solves vs [Σ σ⁻² (I − b bᵀ)]⁻¹: within 13 % (3σ) per diagonal."""
    rng = np.random.default_rng(11)
    R = Rotation.random(random_state=rng).as_matrix()
    # A star-tracker-like cone of 12 directions within 8° of the boresight (weak roll).
    b0 = np.column_stack([rng.uniform(-0.14, 0.14, (12, 2)), np.ones(12)])
    b0 /= np.linalg.norm(b0, axis=1, keepdims=True)
    r = b0 @ R
    sigma = rng.uniform(5e-6, 2e-5, 12)
    errs = []
    for _ in range(1200):
        b = np.vstack([_noisy(b0[i:i + 1], sigma[i], rng) for i in range(12)])
        errs.append(attitude_error_rad(R_from_directions(b, r, sigma_rad=sigma, method=method).R, R))
    errs = np.array(errs)
    P = attitude_covariance(b0, sigma)
    np.testing.assert_allclose(np.cov(errs.T).diagonal(), P.diagonal(), rtol=0.13)
    assert np.abs(errs.mean(axis=0)).max() < 4 * np.sqrt(P.diagonal().max() / 1200)
    # Roll (z) is the weak axis for a narrow cone.
    assert P[2, 2] > 10 * max(P[0, 0], P[1, 1])


def test_ransac_rejects_outliers():
    rng = np.random.default_rng(5)
    R = Rotation.random(random_state=rng).as_matrix()
    r = _unit(rng, 40)
    b = _noisy(r @ R.T, 1e-5, rng)
    bad = rng.choice(40, 14, replace=False)
    b[bad] = _unit(rng, 14)
    sol = R_from_directions_ransac(b, r, threshold_rad=1e-4, sigma_rad=1e-5, seed=1)
    truth = np.ones(40, bool)
    truth[bad] = False
    np.testing.assert_array_equal(sol.inliers, truth)
    assert np.linalg.norm(attitude_error_rad(sol.R, R)) < 2e-5
    plain = R_from_directions(b, r)
    assert np.linalg.norm(attitude_error_rad(plain.R, R)) > 1e-2  # the outliers would ruin a plain fit


@pytest.mark.parametrize(("b", "r", "msg"), [
    ([[0, 0, 1]], [[0, 0, 1]], "at least 2"),
    ([[0, 0, 1], [0, 0, 2]], [[0, 0, 1], [0, 1, 0]], "parallel"),
    ([[0, 0, 1], [0, 0, 0]], [[0, 0, 1], [0, 1, 0]], "zero vector"),
    ([[0, 0, 1], [0, 1, 0]], [[0, 0, 1]], "same shape"),
    ([[0, 0, 1], [0, np.nan, 0]], [[0, 0, 1], [0, 1, 0]], "finite"),
])
def test_bad_input(b, r, msg):
    with pytest.raises(ValueError, match=msg):
        R_from_directions(b, r)


def test_bad_method_and_sigma():
    with pytest.raises(ValueError, match="method"):
        R_from_directions([[0, 0, 1], [0, 1, 0]], [[0, 0, 1], [0, 1, 0]], method="triad")
    with pytest.raises(ValueError, match="sigma_rad"):
        R_from_directions([[0, 0, 1], [0, 1, 0]], [[0, 0, 1], [0, 1, 0]], sigma_rad=-1.0)
