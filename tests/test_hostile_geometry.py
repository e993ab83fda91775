"""Bad input to the geometry core: each a clear ValueError or TypeError naming what was wrong."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import warpcam as wc

GOOD_P = np.array([[3, 2, 4, -2], [3, 4, -1, 3], [-1 / 3, 2 / 3, 2 / 3, 1]])


@pytest.mark.parametrize("fn", [wc.KRC_from_P, wc.center_from_P, wc.principal_point_from_P])
@pytest.mark.parametrize(("P", "match"), [
    (np.eye(4), r"shape \(3, 4\), got \(4, 4\)"),
    (np.zeros(12), r"shape \(3, 4\), got \(12,\)"),
    (np.where(np.eye(3, 4) > 0, np.nan, 1.0), "NaN"),
    (np.where(np.eye(3, 4) > 0, np.inf, 1.0), "inf"),
    (np.zeros((3, 4)), "rank 3"),
    (np.array([[1.0, 0, 0, 0], [2, 0, 0, 0], [0, 0, 1, 0]]), "rank 3"),
])
def test_bad_P(fn, P, match):
    with pytest.raises(ValueError, match=match):
        fn(P)


@pytest.mark.parametrize("P", ["P", [[1, 2], [3]], np.ones((3, 4), dtype=complex), np.ones((3, 4), dtype=bool)])
def test_non_numeric_P(P):
    with pytest.raises((TypeError, ValueError), match="P"):
        wc.KRC_from_P(P)


def test_affine_P_in_from_P_points_to_center_from_P():
    P = np.array([[2.0, 0, 0, 5], [0, 2, 0, 7], [0, 0, 0, 1]])
    with pytest.raises(ValueError, match="center_from_P"):
        wc.Camera.from_P(P, 10, 10)
    with pytest.raises(ValueError, match="center_from_P"):
        wc.KRC_from_P(P)
    with pytest.raises(ValueError, match="infinity"):
        wc.depth_from_P(P, [[0, 0, 1]])


@pytest.mark.parametrize(("R", "match"), [
    (np.diag([1.0, 1.0, -1.0]), "reflection"),
    (2 * np.eye(3), "rotation"),
    (np.eye(3)[:2], r"shape \(3, 3\)"),
    (np.full((3, 3), np.nan), "NaN"),
])
def test_non_rotation_R(R, match):
    with pytest.raises(ValueError, match=match):
        wc.Camera(np.eye(3), R, [0, 0, 0], 10, 10)
    with pytest.raises(ValueError, match=match):
        wc.P_from_KRC(np.eye(3), R, [0, 0, 0])


@pytest.mark.parametrize(("K", "match"), [
    ([[1, 0, 0], [1, 1, 0], [0, 0, 1]], "upper triangular"),
    ([[-1, 0, 0], [0, 1, 0], [0, 0, 1]], "positive focal"),
    ([[1, 0, 0], [0, 1, 0], [0, 0, 0]], r"K\[2, 2\]"),
])
def test_bad_K(K, match):
    with pytest.raises(ValueError, match=match):
        wc.Camera(K, np.eye(3), [0, 0, 0], 10, 10)


@pytest.mark.parametrize(("w", "h", "exc"), [(0, 10, ValueError), (10, -1, ValueError), (10.5, 10, TypeError),
                                             (True, 10, TypeError), ("10", 10, TypeError)])
def test_bad_size(w, h, exc):
    with pytest.raises(exc, match=r"width|height"):
        wc.Camera(np.eye(3), np.eye(3), [0, 0, 0], w, h)


@pytest.mark.parametrize(("X", "match"), [
    (np.ones((5, 2)), r"\(N, 3\) or \(N, 4\)"),
    (np.ones((2, 5, 3)), r"\(N, 3\) or \(N, 4\)"),
    ([[np.nan, 0, 1]], "NaN"),
    ([[0, 0, 0, 0]], "all-zero"),
])
def test_bad_points(X, match):
    with pytest.raises(ValueError, match=match):
        wc.project_points(GOOD_P, X)
    with pytest.raises(ValueError, match=match):
        wc.depth_from_P(GOOD_P, X)


def test_empty_points_give_empty_results():
    assert wc.project_points(GOOD_P, np.zeros((0, 3))).shape == (0, 2)
    assert wc.depth_from_P(GOOD_P, np.zeros((0, 4))).shape == (0,)


@given(hnp.arrays(np.float64, hnp.array_shapes(min_dims=0, max_dims=3, max_side=5),
                  elements=st.floats(allow_nan=True, allow_infinity=True)))
def test_arbitrary_arrays_never_crash(a):
    """Anything that is not a valid P is refused with ValueError; what is accepted decomposes cleanly."""
    try:
        K, R, C = wc.KRC_from_P(a)
    except ValueError as exc:
        assert str(exc)
        return
    assert np.all(np.isfinite(K)) and np.all(np.isfinite(R)) and np.all(np.isfinite(C))
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-9)


@given(hnp.arrays(np.float64, st.tuples(st.integers(0, 4), st.integers(2, 5)),
                  elements=st.floats(allow_nan=True, allow_infinity=True, width=32)))
def test_arbitrary_point_arrays(X):
    try:
        uv = wc.project_points(GOOD_P, X)
    except ValueError as exc:
        assert "X" in str(exc)
        return
    assert uv.shape == (X.shape[0], 2)
    assert X.shape[1] in (3, 4) and np.all(np.isfinite(X))


def test_affine_P_has_no_principal_point_and_an_axis_without_image():
    """A camera at infinity: no principal point (m³ = 0; NaN before); the world axis along its direction of
    projection has no vanishing point, the others have the image directions of P's columns."""
    P = np.array([[2.0, 0, 0, 5], [0, 2, 0, 7], [0, 0, 0, 1]])
    with pytest.raises(ValueError, match="camera at infinity"):
        wc.principal_point_from_P(P)
    with pytest.raises(ValueError, match=r"world axis Z is the direction of projection .* column 2 is 0"):
        wc.vanishing_points_from_P(P)
    P = np.array([[2.0, 0, 1, 5], [0, 2, 1, 7], [0, 0, 0, 1]])  # oblique projection: every axis has an image
    np.testing.assert_allclose(wc.vanishing_points_from_P(P), [[1, 0, 0], [0, 1, 0], [2**-0.5, 2**-0.5, 0]],
                               atol=1e-15)


@pytest.mark.parametrize("angle", [1e-7, 1e-9, 1e-10, 1e-11])
def test_look_at_with_up_nearly_along_the_view(angle):
    """up within 1e-7 … 1e-11 rad of the viewing direction still gives a rotation (it raised "R must be a
    rotation matrix" before), looking at the target, its x axis perpendicular to up (to rounding)."""
    rng = np.random.default_rng(int(-np.log10(angle)))
    for _ in range(50):
        z = rng.normal(size=3)
        z /= np.linalg.norm(z)
        perp = np.cross(z, rng.normal(size=3))
        up = 3.0 * (z + angle * perp / np.linalg.norm(perp))
        eye = rng.normal(size=3) * 10
        cam = wc.Camera.look_at(eye, eye + 7 * z, up, wc.K_from_params(100.0), 64, 64)
        np.testing.assert_allclose(cam.R @ cam.R.T, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(cam.R[2], z, atol=1e-14)
        assert abs(cam.R[0] @ up) < 1e-6 * np.linalg.norm(up)
    with pytest.raises(ValueError, match="must not be parallel"):
        wc.Camera.look_at([0, 0, 0], [0, 0, 1], [0, 0, 2], wc.K_from_params(100.0), 64, 64)
