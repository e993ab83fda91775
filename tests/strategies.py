"""Hypothesis strategies for random cameras (shared by the geometry and engine tests)."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

finite = st.floats(allow_nan=False, allow_infinity=False)


@st.composite
def rotations(draw) -> np.ndarray:
    """Uniform-ish random rotation from a quaternion with components in [-1, 1]."""
    q = np.array([draw(st.floats(-1, 1)) for _ in range(4)])
    if np.linalg.norm(q) < 1e-3:
        q = np.array([1.0, 0.0, 0.0, 0.0])
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


@st.composite
def intrinsics(draw) -> np.ndarray:
    """K with skew, non-square pixels and an off-center principal point."""
    fx = draw(st.floats(50.0, 20000.0))
    aspect = draw(st.floats(0.5, 2.0))
    skew = draw(st.floats(-0.2, 0.2)) * fx
    cx = draw(st.floats(-500.0, 2500.0))
    cy = draw(st.floats(-500.0, 2500.0))
    return np.array([[fx, skew, cx], [0.0, fx * aspect, cy], [0.0, 0.0, 1.0]])


centers = st.lists(st.floats(-1e4, 1e4), min_size=3, max_size=3).map(np.array)
scales = st.one_of(st.floats(1e-6, 1e6), st.floats(-1e6, -1e-6))
