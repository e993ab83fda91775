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


def zbuffer_reference(Xh, plain, cams):
    """Per camera: which points the z-buffer keeps visible, its depth image and how many visible points fall off
    the sensor, from a lexsort over (pixel, depth, index) of the plain projection ``plain`` of ``Xh``."""
    out = []
    for m, cam in enumerate(cams):
        culled = np.asarray(plain.culled)[m]
        uv = np.asarray(plain.uv)[m]
        depth = np.where(Xh[:, 3] == 0, np.inf, np.asarray(plain.depth)[m])
        idx = np.nonzero(culled == 0)[0]
        pix = np.floor(uv[idx]).astype(np.int64)
        on = (pix[:, 0] >= 0) & (pix[:, 0] < cam.width) & (pix[:, 1] >= 0) & (pix[:, 1] < cam.height)
        off = idx[~on]  # inside the margin, off the sensor
        idx, pix = idx[on], pix[on]
        flat = pix[:, 1] * cam.width + pix[:, 0]
        order = np.lexsort((idx, depth[idx], flat))  # by pixel, then depth, then index
        first = np.ones(len(order), bool)
        first[1:] = flat[order][1:] != flat[order][:-1]
        keep = np.zeros(len(Xh), bool)
        keep[idx[order][first]] = True
        keep[off] = True  # no pixel: left visible
        image = np.full(cam.width * cam.height, np.inf, np.float32)
        winners = idx[order][first]
        image[flat[order][first]] = np.where(np.isinf(depth[winners]), np.inf, depth[winners])
        out.append((keep, image.reshape(cam.height, cam.width), len(off)))
    return out


def check_zbuffer(z, plain, reference_result):
    """A z-buffered result ``z`` against :func:`zbuffer_reference`: which points stay visible, the depth images
    (when ``z`` has them), and only the ZBUFFER bit on the points it hides."""
    for m, (keep, image, _) in enumerate(reference_result):
        np.testing.assert_array_equal(np.asarray(z.visible)[m], keep)
        if z.depth_images is not None:
            np.testing.assert_array_equal(z.depth_images[m], image)
        hidden = (np.asarray(plain.culled)[m] == 0) & ~keep
        assert np.all(np.asarray(z.culled)[m][hidden] == BITS["zbuffer"])  # hidden: only the z-buffer bit
