"""One-pass compaction on the CPU for one camera: a chained scan over blocks of points.

The two-pass compaction (:func:`warpcam.engine.compact.compact_project`) projects every point twice: once to
count the visible ones per block, once to write them after a scan of the counts. For one camera this module
projects each point once. The blocks go round-robin to ``lanes`` launches running at the same time (one per
CPU thread); a launch takes its blocks in order and, for each, projects it into its scratch and counts its
visible points, then waits for the block before it to publish where it ends (``prefix[b]``), publishes
``prefix[b + 1] = prefix[b] + count`` at once and only then writes its visible points from ``prefix[b]`` on —
so the next block's writer waits only for a projection, not for a write. The order is that of
``np.nonzero(visible)``, the same bits as the two-pass kernels, for any number of lanes.

The kernels here are CPU-only (this module is never built for CUDA: its native snippets use the CPU compiler's
atomics). A lane spins until its predecessor publishes, so every lane of a call must run at once: calls take
:data:`CHAIN_LOCK` (one chained call on the pool at a time) and a process's first call runs with one lane.
"""

from __future__ import annotations

import ctypes
import functools
import os
import threading

import numpy as np
import warp as wp

from .arrays import empty_aligned
from .blocks import STREAM_BYTES, store_fence, stream_out
from .device import cpu_module_options
from .kernels import CameraData, project_run, visible_positions, write_visible
from .pool import _WARMED, cpu_pool

wp.set_module_options(cpu_module_options())

#: rows of a block a streamed call writes through its row scratch at a time (cam 4, index 8, uv 8, depth 4 bytes)
STREAM_ROWS = 128
ROWS_BYTES = 24 * STREAM_ROWS

#: one chained call at a time on the pool: its lanes wait for each other, so none may queue behind another's
CHAIN_LOCK = threading.Lock()


@wp.func_native("""
const long long* p = reinterpret_cast<const long long*>(ptr) + i;
long long v;
int spins = 0;
while ((v = __atomic_load_n(p, __ATOMIC_ACQUIRE)) < 0) {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#endif
    if (++spins > 2048 && yield_fn != 0) {  /* the lane before is not running: give this core up */
        typedef signed (*wpc_yield_t)(void);  /* (Warp's generated code defines a macro int(x)) */
        reinterpret_cast<wpc_yield_t>(yield_fn)();
    }
}
return v;
""")
def wait_published(ptr: wp.uint64, i: wp.int64, yield_fn: wp.uint64) -> wp.int64:
    """Element ``i`` of the int64 array at ``ptr`` once it is ≥ 0 (an acquire load in a spin loop: what the
    publishing lane wrote before it is visible after). After a couple of thousand spins (the lane before is not
    running: its core is busy) each further spin calls ``yield_fn`` (the address of the OS's yield, see
    :func:`yield_address`; 0: spin only)."""
    ...


@wp.func_native("""
__atomic_store_n(reinterpret_cast<long long*>(ptr) + i, (long long)v, __ATOMIC_RELEASE);
""")
def publish(ptr: wp.uint64, i: wp.int64, v: wp.int64):
    """Store ``v`` at element ``i`` of the int64 array at ``ptr`` (a release store)."""
    ...


def _make_chain_kernel(width: int, dtype):
    itemsize = wp.types.type_size_in_bytes(dtype)

    @wp.kernel(name=f"compact_chain_kernel_{width}_{wp.types.type_repr(dtype)}")
    def compact_chain_kernel(
        points_ptr: wp.uint64,
        count: int,
        cams: wp.array(dtype=CameraData),
        block: int,
        lane: int,
        lanes: int,
        scratch_uv: wp.uint64,
        scratch_depth: wp.uint64,
        scratch_culled: wp.uint64,
        scratch_index: wp.uint64,
        prefix_ptr: wp.uint64,
        capacity: wp.int64,
        point_base: wp.int64,
        cam_ptr: wp.uint64,
        index_ptr: wp.uint64,
        uv_ptr: wp.uint64,
        depth_ptr: wp.uint64,
        yield_fn: wp.uint64,
        rows_ptr: wp.uint64,
        stream: wp.int32,
    ):
        """Launch dim = this lane's blocks: task t is block ``t·lanes + lane`` of ``block`` points of the
        ``count`` at ``points_ptr`` (C-contiguous (count, width)), through camera 0 of ``cams``. ``prefix``
        (nb + 1 int64, −1 but ``prefix[0]`` = 0) carries the chain; rows past ``capacity`` are not written
        (the caller sees ``prefix[nb]`` > capacity and writes again). The loops are those of the two-pass
        kernels (:func:`warpcam.engine.kernels._make_compact_block_kernel`). With ``stream`` ≠ 0 a block's rows go
        :data:`STREAM_ROWS` at a time through the lane's row scratch at ``rows_ptr`` (:data:`ROWS_BYTES`) and
        out by non-temporal stores (:func:`warpcam.engine.blocks.stream_out`)."""
        t = wp.tid()
        b = t * lanes + lane
        start = b * block
        end = wp.min(start + block, count)
        if start < 0:
            return  # never taken (non-negative indices for the vectoriser)
        k = end - start
        points = wp.array(ptr=points_ptr + wp.uint64(start) * wp.uint64(wp.static(width * itemsize)),
                          shape=(k * width,), dtype=dtype)
        uv = wp.array(ptr=scratch_uv, shape=(2 * block,), dtype=wp.float32)
        depth = wp.array(ptr=scratch_depth, shape=(block,), dtype=wp.float32)
        culled = wp.array(ptr=scratch_culled, shape=(block,), dtype=wp.uint8)
        idx = wp.array(ptr=scratch_index, shape=(block,), dtype=wp.int32)
        cam = cams[0]
        project_run(points, wp.static(width), k, cam, uv, depth, culled)
        q = visible_positions(culled, k, idx)
        o = wait_published(prefix_ptr, wp.int64(b), yield_fn)
        publish(prefix_ptr, wp.int64(b + 1), o + wp.int64(q))  # the next block may go on: this one's end is known
        if o + wp.int64(q) > capacity:
            return
        ou = wp.uint64(o)
        first = point_base + wp.int64(start)
        if stream == 0:
            write_visible(idx, q, 0, first, uv, depth,
                          wp.array(ptr=cam_ptr + ou * wp.uint64(4), shape=(k,), dtype=wp.int32),
                          wp.array(ptr=index_ptr + ou * wp.uint64(8), shape=(k,), dtype=wp.int64),
                          wp.array(ptr=uv_ptr + ou * wp.uint64(8), shape=(2 * k,), dtype=wp.float32),
                          wp.array(ptr=depth_ptr + ou * wp.uint64(4), shape=(k,), dtype=wp.float32))
            return
        r0 = wp.int32(0)
        while r0 < q:
            # chunks that end on rows o + r0 ≡ 0 (mod 16): their lines of all four outputs are whole (64 bytes)
            c = wp.min(q - r0, wp.static(STREAM_ROWS) - int((ou + wp.uint64(r0)) & wp.uint64(15)))
            write_visible(wp.array(ptr=scratch_index + wp.uint64(r0) * wp.uint64(4), shape=(c,), dtype=wp.int32), c,
                          0, first, uv, depth,
                          wp.array(ptr=rows_ptr, shape=(c,), dtype=wp.int32),
                          wp.array(ptr=rows_ptr + wp.uint64(wp.static(4 * STREAM_ROWS)), shape=(c,), dtype=wp.int64),
                          wp.array(ptr=rows_ptr + wp.uint64(wp.static(12 * STREAM_ROWS)), shape=(2 * c,),
                                   dtype=wp.float32),
                          wp.array(ptr=rows_ptr + wp.uint64(wp.static(20 * STREAM_ROWS)), shape=(c,), dtype=wp.float32))
            r = ou + wp.uint64(r0)
            cc = wp.int64(c)
            stream_out(cam_ptr + r * wp.uint64(4), rows_ptr, wp.int64(4) * cc)
            stream_out(index_ptr + r * wp.uint64(8), rows_ptr + wp.uint64(wp.static(4 * STREAM_ROWS)), wp.int64(8) * cc)
            stream_out(uv_ptr + r * wp.uint64(8), rows_ptr + wp.uint64(wp.static(12 * STREAM_ROWS)), wp.int64(8) * cc)
            stream_out(depth_ptr + r * wp.uint64(4), rows_ptr + wp.uint64(wp.static(20 * STREAM_ROWS)),
                       wp.int64(4) * cc)
            r0 += c
        store_fence()

    return compact_chain_kernel


#: CPU kernels of the one-pass compaction, by (point width, dtype)
chain_kernels = {(w, np.dtype(t)): _make_chain_kernel(w, wt)
                 for w in (3, 4) for t, wt in ((np.float32, wp.float32), (np.float64, wp.float64))}


@functools.cache
def yield_address() -> int:
    """The address of the OS's "give up this core" call (``sched_yield``, Windows ``SwitchToThread``), 0 where
    none is found."""
    try:
        if os.name == "nt":
            fn = ctypes.windll.kernel32.SwitchToThread  # type: ignore[attr-defined]
        else:
            fn = ctypes.CDLL(None).sched_yield
        return ctypes.cast(fn, ctypes.c_void_p).value or 0
    except (AttributeError, OSError):
        return 0


def usable_cpus() -> int:
    """The CPUs this process may run on (its affinity mask where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def compact_chain(host: np.ndarray, s: int, e: int, cams: wp.array, threads: int, block: int, arrays: tuple,
                  capacity: int) -> np.ndarray:
    """Project points [s, e) of ``host`` (C-contiguous (N, width)) through the one camera of ``cams`` and write
    their visible points into ``arrays`` (camera_index, point_index, uv, depth with room for ``capacity`` rows;
    point indices count from ``s``).

    Returns the (nb + 1,) int64 ``prefix``: ``prefix[b]`` is block b's first output row, ``prefix[nb]`` the
    number of visible points. When that exceeds ``capacity`` the rows are incomplete: write them again with the
    two-pass write kernel and ``prefix[:-1]`` as its offsets.
    """
    kernel = chain_kernels[(host.shape[1], host.dtype)]
    n = e - s
    nb = -(-n // block)
    prefix = np.full(nb + 1, -1, np.int64)
    prefix[0] = 0
    ptr = host.ctypes.data + s * host.strides[0]
    outs = [a.ctypes.data for a in arrays]
    # one lane for a process's first call (Warp builds and loads the module on a first launch: alone) and on a
    # pool thread (lanes queued behind the caller's own pool job would never start)
    alone = kernel not in _WARMED or threading.current_thread().name.startswith("warpcam")
    lanes = 1 if alone else max(1, min(threads, nb, usable_cpus()))  # more lanes than cores would wait in turn

    # every lane's scratch and launch prepared before any starts: a lane that failed to start would leave the
    # others waiting for its blocks
    scratch = [(np.empty(2 * block, np.float32), np.empty(block, np.float32), np.empty(block, np.uint8),
                np.empty(block, np.int32)) for _ in range(lanes)]
    rows = [empty_aligned((ROWS_BYTES,), np.uint8) for _ in range(lanes)]
    stream = int(24 * capacity >= STREAM_BYTES)  # rows streamed past the caches (as dense outputs are)
    cmds = [wp.launch(kernel, dim=-(-(nb - lane) // lanes), inputs=[
        ptr, n, cams, block, lane, lanes, *(a.ctypes.data for a in scratch[lane]), prefix.ctypes.data,
        wp.int64(capacity), wp.int64(s), *outs, wp.uint64(yield_address()), rows[lane].ctypes.data, stream],
        device="cpu", record_cmd=True)
        for lane in range(lanes)]
    if lanes == 1:
        cmds[0].launch()
        _WARMED.add(kernel)
        return prefix
    with CHAIN_LOCK:
        pool = cpu_pool(threads)
        futures = [pool.submit(cmd.launch) for cmd in cmds[1:]]
        cmds[0].launch()
        for f in futures:
            f.result()
    return prefix
