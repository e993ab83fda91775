"""The ceiling of a Warp CPU kernel's data movement: a kernel with the projection's memory traffic (12 bytes read,
13 written a point, in four streams) and no arithmetic, on one and on two threads. ``benchmarks/run.py --ratios``
times it beside the Projector at 10⁷ points: how far the Projector is from what Warp's CPU code can move."""

from __future__ import annotations

import itertools
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import warp as wp

from warpcam.engine.device import cpu_module_options

wp.set_module_options(cpu_module_options())  # compiled as the engine's kernels are


@wp.kernel
def data_only_kernel(pts_ptr: wp.uint64, n: int, uv_ptr: wp.uint64, depth_ptr: wp.uint64, culled_ptr: wp.uint64):
    """Launch dim 1: copy x, y into uv, z into depth and write a zero flag for ``n`` points (flat pointers and a
    ``while`` loop, as the projection kernel, so LLVM vectorises it the same way)."""
    pts = wp.array(ptr=pts_ptr, shape=(n * 3,), dtype=wp.float32)
    uv = wp.array(ptr=uv_ptr, shape=(n * 2,), dtype=wp.float32)
    depth = wp.array(ptr=depth_ptr, shape=(n,), dtype=wp.float32)
    culled = wp.array(ptr=culled_ptr, shape=(n,), dtype=wp.uint8)
    j = wp.int32(0)
    while j < n:
        uv[2 * j] = pts[3 * j]
        uv[2 * j + 1] = pts[3 * j + 1]
        depth[j] = pts[3 * j + 2]
        culled[j] = wp.uint8(0)
        j += 1


class DataOnly:
    """``DataOnly(X, threads)()`` moves the projection's bytes of the (N, 3) float32 points ``X`` with ``threads``
    launches on disjoint halves."""

    def __init__(self, X: np.ndarray, threads: int):
        n = len(X)
        self.uv, self.depth = np.empty((n, 2), np.float32), np.empty(n, np.float32)
        self.culled = np.empty(n, np.uint8)
        cut = np.linspace(0, n, threads + 1).astype(np.int64)
        self.args = [[X.ctypes.data + 12 * int(a), int(b - a), self.uv.ctypes.data + 8 * int(a),
                      self.depth.ctypes.data + 4 * int(a), self.culled.ctypes.data + int(a)]
                     for a, b in itertools.pairwise(cut)]
        self.pool = ThreadPoolExecutor(threads) if threads > 1 else None

    def __call__(self) -> None:
        if self.pool is None:
            wp.launch(data_only_kernel, dim=1, inputs=self.args[0], device="cpu")
            return
        list(self.pool.map(lambda a: wp.launch(data_only_kernel, dim=1, inputs=a, device="cpu"), self.args))
