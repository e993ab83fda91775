"""Cameras and points shared by the camera-format tests (COLMAP, NeRF, OpenCV, BOP, convert)."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st
from strategies import rotations

import warpcam as wc


def random_camera(rng, name="cam", square=False, width=None, height=None) -> wc.Camera:
    """A skew-free camera with random K (fx ≠ fy unless ``square``), R, C and size."""
    W = int(rng.integers(64, 4096)) if width is None else width
    H = int(rng.integers(64, 4096)) if height is None else height
    fx = rng.uniform(100.0, 8000.0)
    fy = fx if square else fx * rng.uniform(0.6, 1.6)
    K = wc.K_from_params(fx, fy, rng.uniform(-0.2, 1.2) * W, rng.uniform(-0.2, 1.2) * H)
    return wc.Camera(K, wc.R_from_euler(rng.uniform(-np.pi, np.pi, 3), "xyz"), rng.normal(0, 20, 3), W, H, name)


def points_in_front(cam, n=50, rng=None) -> np.ndarray:
    """(n, 3) world points over and beyond the image, 0.5–200 units in front of the camera."""
    rng = np.random.default_rng(0) if rng is None else rng
    uv = rng.uniform(-0.3, 1.3, (n, 2)) * [cam.width, cam.height]
    rays = np.linalg.solve(cam.K, np.column_stack([uv, np.ones(n)]).T).T
    return (rays * rng.uniform(0.5, 200.0, n)[:, None]) @ cam.R + cam.C


@st.composite
def pinhole_cameras(draw, square=None) -> wc.Camera:
    """Hypothesis: a skew-free pinhole camera (``square``: fx == fy; None: either)."""
    W, H = draw(st.integers(1, 20000)), draw(st.integers(1, 20000))
    fx = draw(st.floats(1.0, 1e5))
    sq = draw(st.booleans()) if square is None else square
    fy = fx if sq else fx * draw(st.floats(0.2, 5.0))
    cx, cy = draw(st.floats(-2.0, 3.0)) * W, draw(st.floats(-2.0, 3.0)) * H
    C = [draw(st.floats(-1e4, 1e4)) for _ in range(3)]
    name = draw(st.from_regex(r"[A-Za-z0-9_.-]{1,20}", fullmatch=True))
    return wc.Camera(wc.K_from_params(fx, fy, cx, cy), draw(rotations()), C, W, H, name)


def assert_same_P(a, b, rtol=1e-12):
    """Two cameras' P agree to ``rtol`` relative to the size of what makes them (both are K R [I | −C],
    K[2,2] = 1): P's largest entry, or |K| · |C| where the last column ``−K R C`` cancels (a centre along the
    axis far from the origin): there float64 rounding of any stored pose (t = −R C, R made orthonormal again)
    is ε · |K| · |C|, above ε · |P| (found by hypothesis: 4e-13 … 1e-12 of |P| for cx = 4418 px, |C| = 3548)."""
    scale = max(np.abs(a.P).max(), np.abs(a.K).max() * np.abs(a.C).max())
    err = np.abs(a.P - b.P).max() / scale
    assert err <= rtol, f"P differs by {err:.3g} relative"
    assert (a.width, a.height) == (b.width, b.height)
    return err


@st.composite
def mutations(draw, data: bytes) -> bytes:
    """``data`` with one to three random edits: a slice deleted, replaced by random bytes, or duplicated."""
    out = bytearray(data)
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(out)))
        j = draw(st.integers(i, min(len(out), i + 12)))
        kind = draw(st.sampled_from(["delete", "replace", "duplicate"]))
        if kind == "delete":
            del out[i:j]
        elif kind == "replace":
            out[i:j] = draw(st.binary(min_size=1, max_size=8))
        else:
            out[i:i] = out[i:j]
    return bytes(out)
