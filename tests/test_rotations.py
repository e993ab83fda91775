"""Euler angles: all six Tait–Bryan orders, intrinsic and extrinsic, against SciPy."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation
from strategies import rotations

import warpcam as wc

ORDERS = ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"]
ALL_ORDERS = ORDERS + [o.lower() for o in ORDERS]
angle = st.floats(-np.pi + 1e-6, np.pi - 1e-6)
middle = st.floats(-np.pi / 2 + 1e-4, np.pi / 2 - 1e-4)


@pytest.mark.parametrize("order", ALL_ORDERS)
@given(a=angle, b=middle, c=angle)
def test_R_from_euler_matches_scipy(order, a, b, c):
    np.testing.assert_allclose(wc.R_from_euler([a, b, c], order),
                               Rotation.from_euler(order, [a, b, c]).as_matrix(), atol=1e-12)


@pytest.mark.parametrize("order", ALL_ORDERS)
@given(a=angle, b=middle, c=angle)
def test_euler_round_trip(order, a, b, c):
    np.testing.assert_allclose(wc.euler_from_R(wc.R_from_euler([a, b, c], order), order), [a, b, c],
                               atol=1e-7)


@pytest.mark.parametrize("order", ALL_ORDERS)
@given(R=rotations())
def test_euler_from_R_reconstructs_any_rotation(order, R):
    np.testing.assert_allclose(wc.R_from_euler(wc.euler_from_R(R, order), order), R, atol=1e-9)


@pytest.mark.parametrize("order", ALL_ORDERS)
@pytest.mark.parametrize("sign", [1, -1])
@given(a=angle, c=angle)
def test_gimbal_lock_still_reconstructs(order, sign, a, c):
    R = wc.R_from_euler([a, sign * np.pi / 2, c], order)
    ang = wc.euler_from_R(R, order)
    np.testing.assert_allclose(ang[1], sign * np.pi / 2, atol=1e-12)
    np.testing.assert_allclose(ang[2 if order.isupper() else 0], 0.0)
    np.testing.assert_allclose(wc.R_from_euler(ang, order), R, atol=1e-12)


def test_intrinsic_reads_as_reversed_extrinsic():
    ang = [0.3, -0.2, 1.1]
    np.testing.assert_allclose(wc.R_from_euler(ang, "ZYX"), wc.R_from_euler(ang[::-1], "xyz"), atol=1e-15)


def test_degrees_flag():
    np.testing.assert_allclose(wc.R_from_euler([90, 0, 0], "xyz", degrees=True),
                               [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-15)


@pytest.mark.parametrize("order", ["xyx", "XYz", "abc", "xy", 3])
def test_bad_orders(order):
    with pytest.raises(ValueError, match="order"):
        wc.R_from_euler([0, 0, 0], order)
