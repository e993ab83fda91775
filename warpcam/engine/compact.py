"""Stream compaction of visible points: count → scan → write, in a deterministic order.

The order is camera-major, then point index ascending — the order of ``np.nonzero(visible)``.
Each thread owns a block of ``block`` consecutive points of one camera: it counts them, an exclusive
scan (:func:`warp.utils.array_scan`) turns the counts into output offsets, and the same thread writes
its visible points in index order from its offset. :func:`compact_visible` runs the three steps per chunk
and merges the chunks.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import warp as wp

from . import kernels as _k
from .arrays import ALIGN_MIN_BYTES, PointsIn, camera_spans, camera_views, empty_aligned
from .cameras import camera_struct
from .kernels import CameraData, body_bits, homogeneous, project_one
from .pool import on_pool

if TYPE_CHECKING:
    from .buffers import Buffers

wp.set_module_options({"enable_backward": False})

COMPACT_BLOCK = 256  # points per compaction thread
GPU_COUNT_SPAN = wp.constant(4)  # blocks of points a thread block of the GPU count pass counts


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
    m0: int,
    cam_index: wp.array(dtype=wp.int32),
    point_index: wp.array(dtype=wp.int64),
    out_uv: wp.array(dtype=wp.vec2),
    out_depth: wp.array(dtype=wp.float32),
):
    """Launch dim (M, blocks), as :func:`count_kernel`: block b0 + b of camera m writes its visible points from
    its offset; the outputs' rows are cameras ``m0 + m``."""
    m, bl = wp.tid()
    b = b0 + bl
    n = culled.shape[1]
    start = b * block
    end = wp.min(start + block, n)
    o = offsets[m * ((n + block - 1) // block) + b]
    for i in range(start, end):
        if culled[m, i] == wp.uint8(0):
            cam_index[o] = m0 + m
            point_index[o] = point_base + wp.int64(i)
            out_uv[o] = uv[m, i]
            out_depth[o] = depth[m, i]
            o += wp.int64(1)


@wp.kernel
def visible_kernel(culled: wp.array2d(dtype=wp.uint8), visible: wp.array2d(dtype=wp.bool)):
    m, i = wp.tid()
    visible[m, i] = culled[m, i] == wp.uint8(0)


@wp.func
def visible_of(points: wp.array(dtype=Any), cam: CameraData, i: int):
    """(visible 0/1, u, v, depth) of point i through ``cam`` (0 past the end of ``points``)."""
    vis = wp.int32(0)
    u = wp.float32(0.0)
    v = wp.float32(0.0)
    z = wp.float32(0.0)
    if i < points.shape[0]:
        X = homogeneous(points[i])
        u, v, z, bits = project_one(X, cam)
        if body_bits(X, cam, bits) == wp.uint8(0):
            vis = wp.int32(1)
    return vis, u, v, z


@wp.func
def camera_at(cams: wp.array(dtype=CameraData), m: int) -> CameraData:
    """Camera ``m`` of a table in global memory."""
    return cams[m]


@wp.func
def camera_at(cam: CameraData, m: int) -> CameraData:  # noqa: F811  (a Warp overload)
    """The one camera, passed by value (its fields in the constant bank, as the dense one-camera kernel)."""
    return cam


@wp.kernel
def count_project_kernel(points: wp.array(dtype=Any), cams: Any, counts: wp.array(dtype=wp.int64)):
    """GPU count pass of compaction without the dense result: ``wp.launch_tiled`` dim (M, ⌈blocks /
    GPU_COUNT_SPAN⌉), ``cams`` the camera table or one camera by value. A thread block counts GPU_COUNT_SPAN (4)
    blocks of ``block_dim`` points (one point a thread in each, consecutive threads on consecutive points): all its
    points projected first (more loads in flight), then one tile sum of each thread's four visible flags packed
    in 16-bit fields of an int64 (a block's count is at most ``block_dim`` ≤ 2¹⁶ − 1), which gives the four
    blocks' counts ``counts[m·nb + b]``."""
    m, g, lane = wp.tid()
    bd = wp.block_dim()
    nb = (points.shape[0] + bd - 1) // bd
    cam = camera_at(cams, m)
    b = g * GPU_COUNT_SPAN
    v0, _u0, _v0, _z0 = visible_of(points, cam, b * bd + lane)
    v1, _u1, _v1, _z1 = visible_of(points, cam, (b + 1) * bd + lane)
    v2, _u2, _v2, _z2 = visible_of(points, cam, (b + 2) * bd + lane)
    v3, _u3, _v3, _z3 = visible_of(points, cam, (b + 3) * bd + lane)
    packed = (wp.int64(v0) | (wp.int64(v1) << wp.int64(16)) | (wp.int64(v2) << wp.int64(32))
              | (wp.int64(v3) << wp.int64(48)))
    total = wp.tile_extract(wp.tile_sum(wp.tile(packed)), 0)
    if lane == 0:
        mask = wp.int64(0xFFFF)
        for k in range(GPU_COUNT_SPAN):
            if b + k < nb:
                counts[m * nb + b + k] = (total >> wp.int64(16 * k)) & mask


@wp.kernel
def write_project_kernel(points: wp.array(dtype=Any), cams: Any, offsets: wp.array(dtype=wp.int64),
                         point_base: wp.int64, cam_index: wp.array(dtype=wp.int32),
                         point_index: wp.array(dtype=wp.int64), out_uv: wp.array(dtype=wp.vec2),
                         out_depth: wp.array(dtype=wp.float32)):
    """GPU write pass (launch dim (M, blocks), one point a thread, ``cams`` as :func:`count_project_kernel`):
    each block projects its points again, an exclusive tile scan of the visible flags gives each visible point its
    place after ``offsets[m·nb + b]`` (the exclusive scan of the counts, camera-major), in point order."""
    m, b, lane = wp.tid()
    bd = wp.block_dim()
    nb = (points.shape[0] + bd - 1) // bd
    i = b * bd + lane
    vis, u, v, z = visible_of(points, camera_at(cams, m), i)
    pos = wp.untile(wp.tile_scan_exclusive(wp.tile(vis)))
    if vis == 1:
        o = offsets[m * nb + b] + wp.int64(pos)
        cam_index[o] = m
        point_index[o] = point_base + wp.int64(i)
        out_uv[o] = wp.vec2(u, v)
        out_depth[o] = z


@wp.kernel
def scan_ends_kernel(counts: wp.array(dtype=wp.int64), offsets: wp.array(dtype=wp.int64), nb: int,
                     ends: wp.array(dtype=wp.int64)):
    """Launch dim M + 1: camera m's first output row (``offsets[m·nb]``) into ``ends[m]``, and the total (the
    last block's offset and count) into ``ends[M]`` — one small read-back instead of the whole scan."""
    m = wp.tid()
    last = counts.shape[0] - 1
    if m * nb <= last:
        ends[m] = offsets[m * nb]
    else:
        ends[m] = offsets[last] + counts[last]


def scan_ends(counts: wp.array, offsets: wp.array, nb: int, m: int) -> np.ndarray:
    """(M + 1,) int64: each camera's first output row and the total, from the (M·nb,) counts and their exclusive
    scan, in one small read-back (:func:`scan_ends_kernel`)."""
    ends = wp.empty(m + 1, dtype=wp.int64, device=counts.device)
    wp.launch(scan_ends_kernel, dim=m + 1, inputs=[counts, offsets, nb], outputs=[ends], device=counts.device)
    return ends.numpy()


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
        outs = buf.outputs(s, e, upload=True)
        nb = (e - s + COMPACT_BLOCK - 1) // COMPACT_BLOCK
        counts = wp.empty(m * nb, dtype=wp.int64, device=dev)
        spans = camera_spans(outs[0])  # with several cameras and 2²⁸ rows or more, a launch a camera
        for c0, c1 in spans:
            part = counts if len(spans) == 1 else counts[c0 * nb:c1 * nb]
            _launch_blocks(count_kernel, c1 - c0, nb, dev, threads, [camera_views(outs, c0, c1)[2], COMPACT_BLOCK],
                           [], [part])
        offs = wp.empty_like(counts)
        wp.utils.array_scan(counts, offs, inclusive=False)
        ends = scan_ends(counts, offs, nb, m)  # the one host sync: each camera's first row and the output size
        total = int(ends[-1])
        cam_i = wp.empty(total, dtype=wp.int32, device=dev)
        pt_i = wp.empty(total, dtype=wp.int64, device=dev)
        o_uv = wp.empty(total, dtype=wp.vec2, device=dev)
        o_d = wp.empty(total, dtype=wp.float32, device=dev)
        for c0, c1 in spans:
            part = offs if len(spans) == 1 else offs[c0 * nb:c1 * nb]
            _launch_blocks(write_kernel, c1 - c0, nb, dev, threads, [*camera_views(outs, c0, c1), COMPACT_BLOCK],
                           [part, wp.int64(s), c0], [cam_i, pt_i, o_uv, o_d])
        parts.append((np.diff(ends), (cam_i, pt_i, o_uv, o_d)))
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


CPU_COMPACT_BLOCK = 4096  # points per CPU compaction task (its scratch: 13 bytes a point, in L2)
GPU_COMPACT_BLOCK = 256  # threads (one point each) per GPU compaction block


@dataclass
class CompactStorage:
    """Output arrays of a compaction with room for ``capacity`` visible points (``out=`` reuses them)."""

    device: str
    capacity: int
    arrays: tuple  # camera_index (C,) int32, point_index (C,) int64, uv (C, 2) float32, depth (C,) float32


def _storage(dev: str, host: bool, total: int, out: CompactStorage | None) -> CompactStorage:
    """Room for ``total`` visible points: ``out`` when it is on this side and large enough, else new arrays
    (with 1/8 headroom, so a loop whose visible count grows a little keeps reusing them)."""
    where = "host" if host else dev
    if out is not None and out.device == where and out.capacity >= total:
        return out
    cap = total + total // 8 if out is not None else total
    if host:
        arrays = tuple(empty_aligned(shape, t, ALIGN_MIN_BYTES)
                       for shape, t in ((cap, np.int32), (cap, np.int64), ((cap, 2), np.float32), (cap, np.float32)))
    else:
        arrays = (wp.empty(cap, dtype=wp.int32, device=dev), wp.empty(cap, dtype=wp.int64, device=dev),
                  wp.empty(cap, dtype=wp.vec2, device=dev), wp.empty(cap, dtype=wp.float32, device=dev))
    return CompactStorage(where, cap, arrays)


def _cpu_pass(host: np.ndarray, s: int, e: int, cams, threads: int, write: bool, slots: np.ndarray,
              point_base: int, arrays=None) -> None:
    """One CPU pass (count, or write from the offsets ``slots``) over points [s, e) of ``host``, the blocks split
    into disjoint ranges on the pool; ``slots`` is the (M, nb) int64 array the pass reads or fills."""
    kernel = _k.compact_block_kernels[(host.shape[1], host.dtype, write)]
    block = CPU_COMPACT_BLOCK
    n = e - s
    nb = slots.shape[1]
    ptr = host.ctypes.data + s * host.strides[0]
    outs = [0, 0, 0, 0] if arrays is None else [a.ctypes.data for a in arrays]

    def run(b0: int, b1: int) -> None:
        scratch = (np.empty(2 * block, np.float32), np.empty(block, np.float32), np.empty(block, np.uint8),
                   np.empty(block, np.int32))
        wp.launch(kernel, dim=b1 - b0, inputs=[ptr, n, cams, block, b0, nb, *(a.ctypes.data for a in scratch),
                                               slots.ctypes.data, wp.int64(point_base), *outs], device="cpu")

    k = min(threads, nb) if threads > 1 else 1
    on_pool((kernel, "compact"), run, np.linspace(0, nb, k + 1).astype(np.int64), threads)


def compact_project(pts: PointsIn, table: np.ndarray, dev: str, chunks: list, threads: int, streamed: bool,
                    out: CompactStorage | None = None, gpu_layout: bool | None = None,
                    ) -> tuple[tuple, np.ndarray, np.ndarray, CompactStorage]:
    """The visible points of ``pts`` through the cameras of ``table``, camera-major then by point index, without
    the dense (M, N) result: a count pass projects every block of points and counts its visible ones per camera,
    an exclusive scan of the counts gives each (camera, block) its output offset, and a write pass projects the
    blocks again and writes their visible points there. Memory: the K visible points plus M × N / block counts.

    Returns
    -------
    arrays : (camera_index (K,) int32, point_index (K,) int64, uv (K, 2) float32, depth (K,) float32)
        NumPy arrays for host data (CPU, or streamed through a CUDA device), else Warp arrays on the device
        (views of ``storage``).
    counts : (M,) int64 ndarray
    offsets : (M + 1,) int64 ndarray
    storage : CompactStorage
        The arrays the result lives in (pass it back as ``out`` to reuse them).

    ``gpu_layout`` (default: on CUDA) runs the GPU kernels, one (camera, block) per thread, on any device (the tests
    run them on the CPU); else the CPU block kernels.
    """
    m = len(table)
    chunks = [(s, e) for s, e in chunks if e > s] if m else []
    gpu = dev != "cpu" if gpu_layout is None else gpu_layout
    host_out = streamed or not gpu  # host arrays out for host data
    if not gpu:
        from . import launch  # (imported here: launch → buffers → results → this module)

        limit = launch.MAX_SLICE  # int32 point counts per launch
        chunks = [(a, min(a + limit, e)) for s, e in chunks for a in range(s, e, limit)]
        cams = wp.array(ptr=table.ctypes.data, dtype=CameraData, shape=(m,), device="cpu")
        cams._ref = table
        host = pts.host
    elif m == 1:  # by value: its fields in the constant bank
        cams = camera_struct(table[0])
    else:
        raw = wp.array(np.frombuffer(table.tobytes(), np.uint8), dtype=wp.uint8, device=dev)  # the table's bytes
        cams = wp.array(ptr=raw.ptr, dtype=CameraData, shape=(m,), device=dev) if m else None
        if m:
            cams._ref = raw

    def device_points(s: int, e: int) -> wp.array:
        if pts.device_array is not None:
            return pts.device_array[s:e]
        return wp.array(pts.host[s:e], dtype=pts.vec, device=dev)

    # GPU kernels: one point per thread, a block of threads per (camera, block of points; GPU_COUNT_SPAN blocks in
    # the count pass) — on a CPU (the tests) a Warp block is one thread unless wp.config.enable_cpu_blocks; CPU
    # kernels: a task per CPU_COMPACT_BLOCK points
    cpu_blocks = dev == "cpu" and bool(getattr(wp.config, "enable_cpu_blocks", False))
    block = (GPU_COMPACT_BLOCK if dev != "cpu" or cpu_blocks else 1) if gpu else CPU_COMPACT_BLOCK

    def tiled(kernel, nb: int, inputs: list, outputs: list) -> None:
        wp.launch_tiled(kernel, dim=[m, nb], inputs=inputs, outputs=outputs, block_dim=block, device=dev)

    def count(points: wp.array, nb: int) -> wp.array:  # the count pass: nb blocks, GPU_COUNT_SPAN a thread block
        counts_d = wp.empty(m * nb, dtype=wp.int64, device=dev)
        tiled(count_project_kernel, -(-nb // GPU_COUNT_SPAN), [points, cams], [counts_d])
        return counts_d

    nbs = [-(-(e - s) // block) for s, e in chunks]
    if gpu and len(chunks) == 1 and not streamed:  # all on the device: one scan there, one sync
        s, e = chunks[0]
        points = device_points(s, e)
        counts_d = count(points, nbs[0])
        offs_d = wp.empty_like(counts_d)
        wp.utils.array_scan(counts_d, offs_d, inclusive=False)
        offsets = scan_ends(counts_d, offs_d, nbs[0], m)  # each camera's first output row and the total
        total = int(offsets[-1])
        store = _storage(dev, host_out, total, out)
        if total:
            tiled(write_project_kernel, nbs[0], [points, cams, offs_d, wp.int64(s)], list(store.arrays))
        return _views(store, total), np.diff(offsets), offsets, store

    if not gpu and m == 1 and len(chunks) == 1:  # one camera on the CPU: one pass (a chained scan)
        store = _chain_storage(chunks[0][1] - chunks[0][0], out)
        if store is not None:
            return _compact_chain(host, chunks[0], cams, threads, store, out)

    # count pass per chunk, then one host scan over (camera, chunk, block) and the write pass per chunk
    slots = [np.zeros((m, nb), np.int64) for nb in nbs]
    for (s, e), sl in zip(chunks, slots, strict=True):
        if not gpu:
            _cpu_pass(host, s, e, cams, threads, False, sl, s)
        else:
            sl[:] = count(device_points(s, e), sl.shape[1]).numpy().reshape(sl.shape)
    allc = np.concatenate(slots, axis=1) if slots else np.zeros((m, 0), np.int64)
    counts = allc.sum(axis=1).astype(np.int64)
    total = int(counts.sum())
    flat = np.cumsum(allc.ravel()) - allc.ravel()  # exclusive scan, camera-major, chunks in order within a camera
    offs = flat.reshape(allc.shape)
    store = _storage(dev, host_out, total, out)
    col = 0
    if total:
        for (s, e), nb in zip(chunks, nbs, strict=True):
            sl = np.ascontiguousarray(offs[:, col:col + nb])
            col += nb
            if not gpu:
                _cpu_pass(host, s, e, cams, threads, True, sl, s, store.arrays)
                continue
            points = device_points(s, e)
            part = int(allc[:, col - nb:col].sum())
            if not part:
                continue
            if streamed:  # write this chunk's points into device arrays, then into the host outputs at their rows
                base = sl.ravel()
                local = np.cumsum(allc[:, col - nb:col].ravel()) - allc[:, col - nb:col].ravel()
                tmp = (wp.empty(part, dtype=wp.int32, device=dev), wp.empty(part, dtype=wp.int64, device=dev),
                       wp.empty(part, dtype=wp.vec2, device=dev), wp.empty(part, dtype=wp.float32, device=dev))
                tiled(write_project_kernel, nb, [points, cams, wp.array(local, dtype=wp.int64, device=dev),
                                                 wp.int64(s)], list(tmp))
                got = [t.numpy() for t in tmp]
                # the chunk's rows per camera are contiguous in the output: copy camera by camera
                per_cam = allc[:, col - nb:col].sum(axis=1)
                src = np.concatenate([[0], np.cumsum(per_cam)])
                for cam_m in np.nonzero(per_cam)[0]:
                    dst0, k, src0 = int(base[cam_m * nb]), int(per_cam[cam_m]), int(src[cam_m])
                    for dst, a in zip(store.arrays, got, strict=True):
                        dst[dst0:dst0 + k] = a[src0:src0 + k]
                continue
            tiled(write_project_kernel, nb, [points, cams, wp.array(sl.ravel(), dtype=wp.int64, device=dev),
                                             wp.int64(s)], list(store.arrays))
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    return _views(store, total), counts, offsets, store


#: the largest fresh one-camera result (24 bytes a point, for all N points) the one-pass CPU compaction allocates
#: before it knows the count: pages of rows never written are never touched. Above, the two passes.
CHAIN_FRESH_BYTES = 1 << 31


def _chain_storage(n: int, out: CompactStorage | None) -> CompactStorage | None:
    """Where the one-pass compaction of ``n`` points through one camera writes: ``out``'s host arrays, else new
    arrays with room for all ``n`` points (None when those would exceed :data:`CHAIN_FRESH_BYTES`)."""
    if out is not None and out.device == "host":
        return out
    if 24 * n > CHAIN_FRESH_BYTES:
        return None
    return _storage("cpu", True, n, None)


def _compact_chain(host: np.ndarray, chunk: tuple[int, int], cams, threads: int, store: CompactStorage,
                   out: CompactStorage | None) -> tuple[tuple, np.ndarray, np.ndarray, CompactStorage]:
    """:func:`compact_project` for one camera and one chunk on the CPU, through :func:`~.chain.compact_chain`;
    when the visible points overflow ``store`` (an ``out`` too small), they are written again into new arrays by
    the two-pass write kernel from the chain's block offsets."""
    from .chain import compact_chain

    s, e = chunk
    prefix = compact_chain(host, s, e, cams, threads, CPU_COMPACT_BLOCK, store.arrays, store.capacity)
    total = int(prefix[-1])
    if total > store.capacity:
        store = _storage("cpu", True, total, out)
        _cpu_pass(host, s, e, cams, threads, True, np.ascontiguousarray(prefix[None, :-1]), s, store.arrays)
    return _views(store, total), np.array([total], np.int64), np.array([0, total], np.int64), store


def _views(store: CompactStorage, total: int) -> tuple:
    """The first ``total`` rows of the storage: NumPy views, or Warp views with uv as (K, 2) float32."""
    cam_i, pt_i, o_uv, o_d = store.arrays
    if isinstance(cam_i, np.ndarray):
        return cam_i[:total], pt_i[:total], o_uv[:total], o_d[:total]
    dev = cam_i.device
    uv2 = wp.array(ptr=o_uv.ptr, dtype=wp.float32, shape=(total, 2), device=dev) if total else \
        wp.empty((0, 2), dtype=wp.float32, device=dev)
    uv2._ref = o_uv
    return cam_i[:total], pt_i[:total], uv2, o_d[:total]


def _host_copy(a) -> np.ndarray:
    """A NumPy view or copy of a Warp or NumPy array."""
    return a if isinstance(a, np.ndarray) else a.numpy()



def compact_groups(host: np.ndarray, groups: list, table: np.ndarray, threads: int,
                   out: CompactStorage | None = None) -> tuple[tuple, np.ndarray, np.ndarray, CompactStorage]:
    """The visible points of each group's candidate points through the group's cameras, on the CPU, written
    straight into one camera-major result with the catalog's point indices (no per-group result, no merge copy).

    Parameters
    ----------
    host : (N, 3) or (N, 4) float32 or float64 C-contiguous NumPy array
        The whole catalog.
    groups : list of (cams, cand)
        ``cams`` (g,) int64 indices into ``table``, each camera in at most one group; ``cand`` (k,) int64 distinct
        catalog indices, **ascending**, a superset of what any of the group's cameras sees.
    table : (M,) CameraData NumPy array (:func:`~warpcam.engine.cameras.camera_data`)
    threads : int
        CPU threads: the (group, block range) tasks of each pass are shared out by their camera × point pairs.
    out : CompactStorage, optional
        Arrays of an earlier result to write into when they have room.

    Returns
    -------
    arrays : (camera_index (K,) int32, point_index (K,) int64, uv (K, 2) float32, depth (K,) float32) NumPy views
    counts : (M,) int64
        Cameras in no group have none.
    offsets : (M + 1,) int64
    storage : CompactStorage

    Each (camera, point) pair runs through the same block kernel as :func:`compact_project`, so the values are
    those of one brute-force ``compact=True`` call over the whole catalog, bit for bit; camera j's points come in
    its group's candidate order, which is ascending catalog order. A task gathers its own candidates' rows (memory:
    the tasks in flight, not every group's points).
    """
    m = len(table)
    block = CPU_COMPACT_BLOCK
    work = []  # (cams, cand, camera rows, slots (g, nb))
    for cams, cand in groups:
        cams, cand = np.asarray(cams, np.int64), np.asarray(cand, np.int64)
        if len(cams) and len(cand):
            work.append((cams, cand, np.ascontiguousarray(table[cams]),
                         np.zeros((len(cams), -(-len(cand) // block)), np.int64)))
    tasks = []  # (group, first block, end block): at most TASK_PAIRS camera × point pairs each
    for w, (cams, _cand, _rows, slots) in enumerate(work):
        per = max(1, TASK_PAIRS // max(1, len(cams) * block))
        tasks += [(w, b0, min(b0 + per, slots.shape[1])) for b0 in range(0, slots.shape[1], per)]
    pairs = np.array([len(work[w][0]) * (min(len(work[w][1]), b1 * block) - b0 * block) for w, b0, b1 in tasks])
    k = max(1, min(threads, len(tasks)))
    cut = np.searchsorted(np.cumsum(pairs), np.linspace(0, pairs.sum(), k + 1)[1:-1]) + 1 if len(tasks) else []
    bounds = np.concatenate([[0], np.asarray(cut, np.int64), [len(tasks)]]).clip(0, len(tasks))
    stride = host.shape[1] * host.itemsize
    offs: list = []

    def run_pass(write: bool, arrays) -> None:
        kernel = _k.compact_block_kernels[(host.shape[1], host.dtype, write)]
        outs = [0, 0, 0, 0] if arrays is None else [a.ctypes.data for a in arrays]

        def run(t0: int, t1: int) -> None:
            scratch = (np.empty(2 * block, np.float32), np.empty(block, np.float32), np.empty(block, np.uint8),
                       np.empty(block, np.int32))
            sp = [a.ctypes.data for a in scratch]
            for w, b0, b1 in tasks[t0:t1]:
                _cams, cand, rows, slots = work[w]
                pts = np.ascontiguousarray(host[cand[b0 * block:b1 * block]])
                cw = wp.array(ptr=rows.ctypes.data, dtype=CameraData, shape=(len(rows),), device="cpu")
                sl = offs[w] if write else slots
                # the kernel reads candidate rows [b0·block, b1·block) at ptr + row·stride: point ptr at row 0
                ptr = (pts.ctypes.data - b0 * block * stride) % (1 << 64)
                wp.launch(kernel, dim=b1 - b0, inputs=[ptr, len(cand), cw, block, b0, sl.shape[1], *sp,
                                                       sl.ctypes.data, wp.int64(0), *outs], device="cpu")

        on_pool((kernel, "groups"), run, bounds, threads)

    run_pass(False, None)
    counts = np.zeros(m, np.int64)
    for cams, _cand, _rows, slots in work:
        counts[cams] = slots.sum(axis=1)
    offsets = np.zeros(m + 1, np.int64)
    np.cumsum(counts, out=offsets[1:])
    total = int(offsets[-1])
    offs += [offsets[cams][:, None] + np.cumsum(slots, axis=1) - slots for cams, _c, _r, slots in work]
    store = _storage("cpu", True, total, out)
    arrays = _views(store, total)
    if total:
        run_pass(True, arrays)
    cam_index, point_index = arrays[0], arrays[1]

    def relabel(w0: int, w1: int) -> None:
        """The kernel wrote each group's own camera rank and candidate positions: the call's camera indices and
        the catalog's point indices instead (NumPy releases the GIL in these loops: groups in parallel)."""
        for cams, cand, _rows, _slots in work[w0:w1]:
            runs = [cams] if len(cams) == 1 or bool((np.diff(cams) == 1).all()) else [[j] for j in cams]
            for run in runs:
                lo, hi = offsets[run[0]], offsets[run[-1] + 1]
                np.take(cand, point_index[lo:hi], out=point_index[lo:hi])
                cam_index[lo:hi] = np.repeat(np.asarray(run, np.int32), counts[run])

    if total:
        on_pool(("compact_groups", "relabel"), relabel, np.linspace(0, len(work), min(threads, len(work)) + 1
                                                                     ).astype(np.int64), threads)
    return arrays, counts, offsets, store


#: camera × point pairs per task of :func:`compact_groups` (enough to hide a launch, few enough to balance)
TASK_PAIRS = 1 << 18
