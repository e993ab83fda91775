"""Test helper: a supersampled Lambertian image of an ellipsoid on a black sky (the limb-navigation scene)."""

from __future__ import annotations

import numpy as np


def render_ellipsoid(K, R, C, body, sun_dir_world, width: int, height: int, *, supersample: int = 3,
                     peak: float = 1000.0, rows_per_chunk: int = 64) -> np.ndarray:
    """(H, W) float64 radiance: ``peak · max(0, n·sun)`` averaged over ``supersample²`` rays per pixel."""
    Kinv = np.linalg.inv(K)
    S = body.S
    o = S @ (np.asarray(C, float) - body.center)
    sun = np.asarray(sun_dir_world, float) / np.linalg.norm(sun_dir_world)
    img = np.zeros((height, width))
    off = (np.arange(supersample) + 0.5) / supersample
    for r0 in range(0, height, rows_per_chunk):
        r1 = min(height, r0 + rows_per_chunk)
        jj, ii, dy, dx = np.meshgrid(np.arange(r0, r1), np.arange(width), off, off, indexing="ij")
        pix = np.stack([ii + dx, jj + dy, np.ones_like(ii, dtype=float)], axis=-1).reshape(-1, 3)
        d = pix @ (R.T @ Kinv).T  # world directions
        dp = d @ S.T
        a = np.sum(dp * dp, axis=1)
        b = 2 * dp @ o
        c = o @ o - 1
        disc = b * b - 4 * a * c
        hit = disc > 0
        t = np.where(hit, (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a), 0.0)
        X = C + t[:, None] * d
        nrm = (X - body.center) @ (S.T @ S).T  # gradient of |S(X − c)|²
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        val = np.where(hit & (t > 0), peak * np.maximum(nrm @ sun, 0.0), 0.0)
        img[r0:r1] = val.reshape(r1 - r0, width, supersample * supersample).mean(axis=2)
    return img
