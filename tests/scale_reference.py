"""Brute-force reference for the index and Dask tests: a dense engine call, its visible mask and np.nonzero.

Independent of the compaction code (``compact=True``) and of every index: the dense (M, N) arrays are what the
kernel computed for each (camera, point) pair."""

from __future__ import annotations

import numpy as np

import warpcam as wc
from warpcam.index import plain_engine

FIELDS = ("counts", "offsets", "camera_index", "point_index", "uv", "depth")


def brute_force(points, cameras, **kw):
    """(counts, camera_index, point_index, uv, depth) from one dense call, and its depth images."""
    with plain_engine():
        dense = wc.project(points, cameras, compact=False, **kw)
    vis = np.asarray(dense.culled) == 0
    cam, pt = np.nonzero(vis)
    counts = vis.sum(axis=1).astype(np.int64)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    uv, depth = np.asarray(dense.uv)[cam, pt], np.asarray(dense.depth)[cam, pt]
    return {"counts": counts, "offsets": offsets, "camera_index": cam.astype(np.int32), "point_index": pt,
            "uv": uv, "depth": depth}, dense.depth_images


def assert_same(result, ref: dict, depth_images=None) -> None:
    """Bit for bit: equal dtypes, shapes and bytes (float32 compared as raw bits)."""
    for k in FIELDS:
        a, b = np.asarray(getattr(result, k)), np.asarray(ref[k])
        assert a.dtype == b.dtype, (k, a.dtype, b.dtype)
        assert a.shape == b.shape, (k, a.shape, b.shape)
        assert a.tobytes() == b.tobytes(), k
    if depth_images is not None:
        assert len(result.depth_images) == len(depth_images)
        for a, b in zip(result.depth_images, depth_images, strict=True):
            assert a.tobytes() == b.tobytes()
