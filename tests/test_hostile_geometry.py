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
