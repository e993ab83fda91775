"""Float64 NumPy reference for the engine's tests, built only from the geometry core."""

from __future__ import annotations

import numpy as np

import warpcam as wc

BITS = wc.CULL_BITS


def reference(points, cam, near=-np.inf, far=np.inf, margin=0.0):
    """uv (N, 2), depth (N,), culled bits (N,) and the distance (px) to the nearest decision boundary."""
    X = np.asarray(points, np.float64)
    Xh = X if X.shape[1] == 4 else np.hstack([X, np.ones((len(X), 1))])
    T = Xh[:, 3]
    bits = np.zeros(len(X), np.uint8)
    if isinstance(cam, wc.OrthographicCamera):
        Xe = Xh[:, :3] / np.where(T != 0, T, 1)[:, None]
        x_cam = (Xe - cam.C) @ cam.R.T
        uv = x_cam[:, :2] @ cam.K[:2, :2].T + cam.K[:2, 2]
        depth = np.where(T != 0, x_cam[:, 2], 0.0)
        uv[T == 0] = 0.0
        bits[(depth <= 0) & (T != 0)] |= BITS["behind"]
        bits[T == 0] |= BITS["outside"]  # a direction has no finite image in an affine camera
    else:
        P = cam.P if isinstance(cam, wc.Camera) else cam
        uv = wc.project_points(P, Xh)
        depth = wc.depth_from_P(P, Xh)
        bits[depth <= 0] |= BITS["behind"]
        uv = np.nan_to_num(uv, nan=0.0)
    W, H = cam.width, cam.height
    inside = (uv[:, 0] >= -margin) & (uv[:, 0] < W + margin) & (uv[:, 1] >= -margin) & (uv[:, 1] < H + margin)
    bits[~inside] |= BITS["outside"]
    bits[(T != 0) & ((depth < near) | (depth > far))] |= BITS["clipped"]
    edge = np.min(np.abs(np.stack([uv[:, 0] + margin, uv[:, 0] - W - margin, uv[:, 1] + margin,
                                   uv[:, 1] - H - margin])), axis=0)
    return uv, depth, bits, edge
