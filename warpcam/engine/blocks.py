"""The CPU kernel of dense projection: points in blocks; large calls stage their outputs in cache and stream them.

A dense call writes 13 bytes a camera and point (uv, depth, culled) and reads 12 or more. A plain store to a
line that is not in cache first reads the line (read for ownership), so a large call moved about 38 bytes a
point for its 25 and ran at 73-75 % of the copy bandwidth measured beside it (NumPy's copy streams its stores).
In a call of :data:`STREAM_BYTES` output bytes or more, each run of :data:`STAGE_POINTS` points is projected
into a per-launch scratch that stays in L1 (by the same vectorised loop) and copied out with
:func:`stream_out`: whole 64-byte lines of the outputs by non-temporal stores, which write a line without
reading it and leave the caches to the data still to come (10⁷ points on two threads: 85 % of the copy
bandwidth). Runs of 64 to 128 points keep the streamed lines few enough to drain while the next run is computed
(runs of 512 points serialised the two and were slower than plain stores). Smaller calls, whose outputs stay in
cache, store straight into the outputs (staged, they ran 20-30 % slower).

CPU-only (never built for CUDA: the native snippets use the CPU compiler's builtins); the CUDA kernels are in
:mod:`warpcam.engine.kernels`.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .device import cpu_module_options
from .kernels import CameraData, project_run

wp.set_module_options(cpu_module_options())

#: points a run of the block kernel projects into its scratch before they are copied to the outputs
STAGE_POINTS = 128
#: bytes of scratch a launch of the block kernel needs: uv, depth and culled of :data:`STAGE_POINTS` points
STAGE_BYTES = 13 * STAGE_POINTS
#: dense calls whose outputs (13 bytes a camera and point) reach this size stream their outputs past the caches;
#: smaller ones keep them in cache for whatever reads them next
STREAM_BYTES = 1 << 24


@wp.func_native("""
typedef float wpc_line __attribute__((vector_size(64)));
typedef float wpc_line_u __attribute__((vector_size(64), aligned(4)));
char* d = reinterpret_cast<char*>(dst);
const char* s = reinterpret_cast<const char*>(src);
long long k = nbytes;
long long head = (64 - (long long)(reinterpret_cast<unsigned long long>(d) & 63)) & 63;
if (head > k) head = k;
__builtin_memcpy(d, s, head);
d += head;
s += head;
k -= head;
while (k >= 64) {
    __builtin_nontemporal_store(*reinterpret_cast<const wpc_line_u*>(s), reinterpret_cast<wpc_line*>(d));
    d += 64;
    s += 64;
    k -= 64;
}
__builtin_memcpy(d, s, k);
""")
def stream_out(dst: wp.uint64, src: wp.uint64, nbytes: wp.int64):
    """Copy ``nbytes`` from ``src`` to ``dst``: the 64-byte lines of ``dst`` that the copy covers whole by
    non-temporal stores (no read of the line; weakly ordered: end the task with :func:`store_fence`), the ragged
    ends by plain stores."""
    ...


@wp.func_native("""
#if defined(__x86_64__) || defined(__i386__)
__builtin_ia32_sfence();
#endif
""")
def store_fence():
    """Order this thread's non-temporal stores before its later stores (x86 ``sfence``; elsewhere the
    compiler's non-temporal stores are ordered as plain ones)."""
    ...


def _make_project_block_kernel(width: int, dtype):
    """The CPU kernel for points of ``width`` 3 or 4 and scalar ``dtype`` (compile-time constants: (N, 3)
    input folds w = 1 away)."""

    itemsize = wp.types.type_size_in_bytes(dtype)

    # one name per closure: Warp keys kernels by name, and closures sharing one silently share one build
    @wp.kernel(name=f"project_block_kernel_{width}_{wp.types.type_repr(dtype)}")
    def project_block_kernel(
        points_ptr: wp.uint64,
        count: int,
        cams: wp.array(dtype=CameraData),
        block: int,
        uv_ptr: wp.uint64,
        depth_ptr: wp.uint64,
        culled_ptr: wp.uint64,
        row: wp.uint64,
        scratch: wp.uint64,
        stream: wp.int32,
    ):
        """CPU layout. ``count`` points at ``points_ptr`` (C-contiguous (count, width)); camera m's outputs start
        at ``uv_ptr + 8·row·m``, ``depth_ptr + 4·row·m`` and ``culled_ptr + row·m`` (rows of C-contiguous
        (M, N, 2), (M, N) arrays: row = N). Launch dim ceil(count / block): task t projects points
        [t·block, (t+1)·block) through every camera, camera-outer, so one camera's data stays in registers;
        with ``stream`` ≠ 0 each run of :data:`STAGE_POINTS` points goes into ``scratch`` (:data:`STAGE_BYTES`,
        this launch's own: one CPU launch runs its tasks in order on one thread), then to the outputs by
        :func:`stream_out`; else straight into the outputs.

        Written for the CPU compiler's loop vectoriser (AVX2/AVX-512): flat 1-D arrays built from pointers
        (their stride is a compile-time constant; strided or struct-typed accesses stop it), a ``while`` loop
        (Warp's ``range()`` iterator hides the trip count) and a branch-free body. Pointer offsets are 64-bit,
        so M·N may exceed 2³¹."""
        t = wp.tid()
        start = t * block
        end = wp.min(start + block, count)
        if start < 0:
            return  # never taken; tells the compiler the indices are non-negative (no wrap-around code)
        for m in range(cams.shape[0]):
            cam = cams[m]
            j0 = start
            while j0 < end:
                k = wp.min(end - j0, wp.static(STAGE_POINTS))
                points = wp.array(ptr=points_ptr + wp.uint64(j0) * wp.uint64(wp.static(width * itemsize)),
                                  shape=(k * width,), dtype=dtype)
                o = wp.uint64(m) * row + wp.uint64(j0)  # this run's first output element (64-bit offsets)
                # streamed: into the scratch, then copied out; else straight into the outputs (in cache, the
                # copy from the scratch cost 20-30 %)
                at_uv = wp.where(stream != 0, scratch, uv_ptr + o * wp.uint64(8))
                at_depth = wp.where(stream != 0, scratch + wp.uint64(wp.static(8 * STAGE_POINTS)),
                                    depth_ptr + o * wp.uint64(4))
                at_culled = wp.where(stream != 0, scratch + wp.uint64(wp.static(12 * STAGE_POINTS)), culled_ptr + o)
                uv = wp.array(ptr=at_uv, shape=(2 * k,), dtype=wp.float32)
                depth = wp.array(ptr=at_depth, shape=(k,), dtype=wp.float32)
                culled = wp.array(ptr=at_culled, shape=(k,), dtype=wp.uint8)
                project_run(points, wp.static(width), k, cam, uv, depth, culled)
                if stream != 0:
                    kk = wp.int64(k)
                    stream_out(uv_ptr + o * wp.uint64(8), at_uv, wp.int64(8) * kk)
                    stream_out(depth_ptr + o * wp.uint64(4), at_depth, wp.int64(4) * kk)
                    stream_out(culled_ptr + o, at_culled, kk)
                j0 += k
        if stream != 0:
            store_fence()

    return project_block_kernel


#: CPU kernels by (point width, dtype)
project_block_kernels = {(w, np.dtype(t)): _make_project_block_kernel(w, wt)
                         for w in (3, 4) for t, wt in ((np.float32, wp.float32), (np.float64, wp.float64))}
