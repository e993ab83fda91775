"""Stream compaction of visible points: count → scan → write, in a deterministic order.

The order is camera-major, then point index ascending — the order of ``np.nonzero(visible)``.
Each thread owns a block of ``block`` consecutive points of one camera: it counts them, an exclusive
scan (:func:`warp.utils.array_scan`) turns the counts into output offsets, and the same thread writes
its visible points in index order from its offset. :func:`compact_visible` runs the three steps per chunk
and merges the chunks.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import warp as wp

from .pool import on_pool

if TYPE_CHECKING:
    from .buffers import Buffers

wp.set_module_options({"enable_backward": False})

COMPACT_BLOCK = 256  # points per compaction thread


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


def compact_visible(buf: Buffers, threads: int) -> tuple[tuple, np.ndarray, np.ndarray]:
    """The visible points of ``buf``'s dense outputs, camera-major then by point index, over all its chunks.

    Returns
    -------
    arrays : (camera_index (K,) int32, point_index (K,) int64, uv (K, 2) float32, depth (K,) float32)
        Warp arrays on the device, or NumPy arrays for host data (CPU, or streamed through a CUDA device).
    counts : (M,) int64 ndarray
    offsets : (M + 1,) int64 ndarray
    """
    m, dev = buf.m, buf.device
    parts = []  # per chunk: (counts per camera (M,), arrays)
    for s, e in buf.chunks if m else []:
        if e == s:
            continue
        uv, depth, culled = buf.outputs(s, e, upload=True)
        nb = (e - s + COMPACT_BLOCK - 1) // COMPACT_BLOCK
        counts = wp.empty(m * nb, dtype=wp.int64, device=dev)
        _launch_blocks(count_kernel, m, nb, dev, threads, [culled, COMPACT_BLOCK], [], [counts])
        offs = wp.empty_like(counts)
        wp.utils.array_scan(counts, offs, inclusive=False)
        tail = np.concatenate([offs[-1:].numpy(), counts[-1:].numpy()])  # the one host sync: output size
        total = int(tail.sum())
        cam_i = wp.empty(total, dtype=wp.int32, device=dev)
        pt_i = wp.empty(total, dtype=wp.int64, device=dev)
        o_uv = wp.empty(total, dtype=wp.vec2, device=dev)
        o_d = wp.empty(total, dtype=wp.float32, device=dev)
        _launch_blocks(write_kernel, m, nb, dev, threads, [uv, depth, culled, COMPACT_BLOCK],
                       [offs, wp.int64(s)], [cam_i, pt_i, o_uv, o_d])
        per_cam = offs.numpy()[::nb] if total else np.zeros(m, np.int64)
        per_cam = np.diff(np.append(per_cam, total))
        parts.append((per_cam, (cam_i, pt_i, o_uv, o_d)))
    counts = np.sum([p[0] for p in parts], axis=0).astype(np.int64) if parts else np.zeros(m, np.int64)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    if len(parts) == 1:
        arrays = parts[0][1]
    else:
        arrays = _merge_by_camera(parts, m, dev, int(offsets[-1]))
    cam_i, pt_i, o_uv, o_d = arrays
    o_uv2 = wp.array(ptr=o_uv.ptr, dtype=wp.float32, shape=(o_uv.shape[0], 2), device=dev) if o_uv.shape[0] \
        else wp.empty((0, 2), dtype=wp.float32, device=dev)
    o_uv2._ref = o_uv
    arrays = (cam_i, pt_i, o_uv2, o_d)
    if dev == "cpu" or buf.streamed:  # host data in, host arrays out
        arrays = tuple(a.numpy() for a in arrays)
    return arrays, counts, offsets


def _launch_blocks(kernel, m: int, nb: int, dev: str, threads: int, before: list, after: list, outputs: list) -> None:
    """Launch a (M, blocks) kernel whose inputs are ``[*before, b0, *after]``; on CPU, disjoint block ranges
    run on the thread pool (the kernels write only their own blocks' outputs, so no atomics are needed)."""
    def run(b0: int, b1: int) -> None:
        wp.launch(kernel, dim=(m, b1 - b0), inputs=[*before, int(b0), *after], outputs=outputs, device=dev)

    if dev != "cpu" or threads < 2 or nb < 2 * threads:
        run(0, nb)
        return
    on_pool(kernel, run, np.linspace(0, nb, threads + 1).astype(int), threads)


def _merge_by_camera(parts, m: int, dev: str, total: int):
    """Concatenate per-chunk compactions into camera-major order (chunks in order within a camera)."""
    outs = (wp.empty(total, dtype=wp.int32, device=dev), wp.empty(total, dtype=wp.int64, device=dev),
            wp.empty(total, dtype=wp.vec2, device=dev), wp.empty(total, dtype=wp.float32, device=dev))
    pos = 0
    for cam in range(m):
        for per_cam, arrays in parts:
            start = int(np.sum(per_cam[:cam]))
            k = int(per_cam[cam])
            if k:
                for dst, src in zip(outs, arrays, strict=True):
                    wp.copy(dst, src, dest_offset=pos, src_offset=start, count=k)
                pos += k
    return outs
