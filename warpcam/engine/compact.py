"""Stream compaction of visible points: count → scan → write, in a deterministic order.

The order is camera-major, then point index ascending — the order of ``np.nonzero(visible)``.
Each thread owns a block of ``block`` consecutive points of one camera: it counts them, an exclusive
scan (:func:`warp.utils.array_scan`) turns the counts into output offsets, and the same thread writes
its visible points in index order from its offset.
"""

from __future__ import annotations

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def count_kernel(culled: wp.array2d(dtype=wp.uint8), block: int, b0: int, counts: wp.array(dtype=wp.int64)):
    """Launch dim (M, blocks): block b0 + b of camera m (b0 lets CPU threads take disjoint block ranges)."""
    m, bl = wp.tid()
    b = b0 + bl
    n = culled.shape[1]
    start = b * block
    end = wp.min(start + block, n)
    c = wp.int64(0)
    for i in range(start, end):
        if culled[m, i] == wp.uint8(0):
            c += wp.int64(1)
    counts[m * ((n + block - 1) // block) + b] = c


@wp.kernel
def write_kernel(
    uv: wp.array2d(dtype=wp.vec2),
    depth: wp.array2d(dtype=wp.float32),
    culled: wp.array2d(dtype=wp.uint8),
    block: int,
    b0: int,
    offsets: wp.array(dtype=wp.int64),
    point_base: wp.int64,
    cam_index: wp.array(dtype=wp.int32),
    point_index: wp.array(dtype=wp.int64),
    out_uv: wp.array(dtype=wp.vec2),
    out_depth: wp.array(dtype=wp.float32),
):
    m, bl = wp.tid()
    b = b0 + bl
    n = culled.shape[1]
    start = b * block
    end = wp.min(start + block, n)
    o = offsets[m * ((n + block - 1) // block) + b]
    for i in range(start, end):
        if culled[m, i] == wp.uint8(0):
            cam_index[o] = m
            point_index[o] = point_base + wp.int64(i)
            out_uv[o] = uv[m, i]
            out_depth[o] = depth[m, i]
            o += wp.int64(1)


@wp.kernel
def visible_kernel(culled: wp.array2d(dtype=wp.uint8), visible: wp.array2d(dtype=wp.bool)):
    m, i = wp.tid()
    visible[m, i] = culled[m, i] == wp.uint8(0)
