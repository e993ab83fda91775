"""Launch the projection kernels over one chunk of points: CPU point slices on the pool, or one CUDA launch."""

from __future__ import annotations

import threading

import numpy as np
import warp as wp

from . import kernels as _k
from .arrays import data_ptr, empty_aligned
from .blocks import STAGE_BYTES, STREAM_BYTES, project_block_kernels
from .buffers import Buffers
from .pool import _WARMED, cpu_pool

CPU_BLOCK = 4096  # points per CPU task: one camera's data stays in registers over this run
MAX_SLICE = 1 << 28  # points per CPU launch (int32 indices)
GPU_BLOCK = 512  # threads per block of the table kernels (fewer blocks: fewer copies of the table)
GPU_TABLE_POINTS = 1  # points a thread of the table kernels (2: each camera's staged fields serve two points)
GPU_CAMERA_BLOCK = 128  # threads per block of the one-camera kernel (H100: 0.094 ms against 0.104 at 64)


def project_chunk(buf: Buffers, cams, s: int, e: int, threads: int) -> None:
    """Project points [s, e) through every camera into ``buf``'s outputs.

    ``cams`` is :func:`~warpcam.engine.cameras.device_cameras` for ``buf.device``. CPU: the point range is split
    into up to 2 × ``threads`` slices of whole CPU_BLOCKs (and at most MAX_SLICE points each) on the pool; CUDA:
    the one-camera kernel, or the table kernel per group of up to TABLE_CAMERAS cameras.
    """
    dev = buf.device
    if dev == "cpu":
        host = buf.pts.host
        bases = (data_ptr(buf.uv), data_ptr(buf.depth), data_ptr(buf.culled))
        project_cpu(cpu_launches(project_block_kernels[(buf.pts.width, host.dtype)], cams, _LOCAL.__dict__),
                    host, s, e, bases, buf.pts.n, threads)
        return
    outs = buf.outputs(s, e)
    cuda_launches(buf.points(s, e), cams, outs, e - s, dev)
    buf.download(s, e, outs)


def cuda_launches(points: wp.array, cams, outs, count: int, dev: str, record: bool = False) -> list:
    """Launch (or, with ``record``, only record) the CUDA projection of ``count`` points into ``outs``
    ((M, count) uv, depth, culled): the one-camera kernel, or the table kernel per group of up to TABLE_CAMERAS
    cameras. Returns the recorded :class:`warp.Launch` objects, to run with ``.launch(stream)`` (empty without
    ``record``)."""
    launches = []
    if isinstance(cams, list):  # groups of up to TABLE_CAMERAS cameras, each table in shared memory
        for m0, m1, rows, rows32, with_body in cams:
            cmd = wp.launch_tiled(_k.project_table_kernels[(with_body, GPU_TABLE_POINTS)], dim=table_grid(count),
                                  inputs=[points, rows, rows32, count], outputs=[o[m0:m1] for o in outs],
                                  block_dim=GPU_BLOCK, device=dev, record_cmd=record)
            launches.append(cmd)
    else:
        launches.append(wp.launch(_k.project_camera_kernel, dim=count, inputs=[points, cams],
                                  outputs=[o[0] for o in outs], block_dim=GPU_CAMERA_BLOCK, device=dev,
                                  record_cmd=record))
    return launches if record else []


def table_grid(count: int) -> list[int]:
    """The ``wp.launch_tiled`` dim of a table kernel over ``count`` points: blocks of GPU_BLOCK threads,
    GPU_TABLE_POINTS points a thread."""
    return [-(-count // (GPU_BLOCK * GPU_TABLE_POINTS))]


class CpuLaunch:
    """One recorded CPU launch of a ``project_block_kernel`` (``wp.launch(..., record_cmd=True)``) whose pointer
    and count parameters are rewritten in place: a replay skips :func:`warp.launch`'s argument packing and
    validation (most of a small call's cost). Holds the launch's scratch. Not for concurrent use: each pool
    slice has its own."""

    __slots__ = ("cams", "cmd", "params", "scratch", "tasks")

    def __init__(self, kernel, cams: wp.array):
        self.scratch = empty_aligned((STAGE_BYTES,), np.uint8)
        self.cmd = wp.launch(kernel, dim=1, inputs=[0, 0, cams, CPU_BLOCK, 0, 0, 0, 0, self.scratch.ctypes.data, 0],
                             device="cpu", record_cmd=True)
        # [bounds, points_ptr, count, cams, block, uv, depth, culled, row, scratch, stream] as ctypes
        self.params = self.cmd.params
        self.tasks = 1
        self.cams = cams

    def set_cameras(self, cams: wp.array) -> None:
        if cams is not self.cams:
            self.params[3] = cams.__ctype__()
            self.cams = cams

    def __call__(self, points_ptr: int, count: int, uv_ptr: int, depth_ptr: int, culled_ptr: int, row: int,
                 stream: int) -> None:
        tasks = (count + CPU_BLOCK - 1) // CPU_BLOCK
        if tasks != self.tasks:
            self.cmd.set_dim(tasks)
            self.tasks = tasks
        p = self.params
        p[1].value = points_ptr
        p[2].value = count
        p[5].value = uv_ptr
        p[6].value = depth_ptr
        p[7].value = culled_ptr
        p[8].value = row
        p[10].value = stream
        self.cmd.launch()


_LOCAL = threading.local()  # each calling thread's recorded launches, by (kernel, slice)


def cpu_launches(kernel, cams: wp.array, cache: dict) -> _LaunchSet:
    """The recorded launches of ``kernel`` in ``cache`` (created on first use), set to ``cams``."""
    launches = cache.get(kernel)
    if launches is None:
        launches = cache[kernel] = _LaunchSet(kernel)
    launches.cams = cams
    return launches


class _LaunchSet:
    """Recorded launches of one kernel, one per slice, created when first needed (on the calling thread: Warp
    loads the module there, so pool threads never race on a first launch)."""

    def __init__(self, kernel):
        self.kernel = kernel
        self.items: list[CpuLaunch] = []
        self.cams = None

    def get(self, k: int) -> list[CpuLaunch]:
        while len(self.items) < k:
            self.items.append(CpuLaunch(self.kernel, self.cams))
            _WARMED.add(self.kernel)
        for item in self.items[:k]:
            item.set_cameras(self.cams)
        return self.items[:k]


def project_cpu(launches: _LaunchSet, host, s: int, e: int, bases: tuple[int, int, int], row: int,
                threads: int) -> None:
    """Project points [s, e) of ``host`` (C-contiguous (N, width)) into the outputs at ``bases`` (uv, depth,
    culled of C-contiguous (M, row, ...) arrays): one slice here with one thread, else ``threads`` slices of
    whole CPU_BLOCKs (and at most MAX_SLICE points each), one of them on this thread and the rest on the pool.
    Outputs of :data:`~warpcam.engine.blocks.STREAM_BYTES` or more (all cameras, all ``row`` points) are written
    with non-temporal stores."""
    n = e - s
    stream = int(13 * launches.cams.shape[0] * row >= STREAM_BYTES)
    k = min(threads, max(1, n // CPU_BLOCK)) if threads > 1 else 1
    k = max(k, -(-n // MAX_SLICE))  # at most 2^28 points a launch: the kernel's int32 indices stay in range
    items = launches.get(k)
    stride = host.strides[0]
    p0 = data_ptr(host)
    if k == 1:
        items[0](p0 + s * stride, n, bases[0] + 8 * s, bases[1] + 4 * s, bases[2] + s, row, stream)
        return
    step = -(-n // k)
    step = -(-step // CPU_BLOCK) * CPU_BLOCK if k * CPU_BLOCK <= n else step  # whole blocks where possible
    jobs = []
    for j, item in enumerate(items):
        a, b = s + j * step, min(s + (j + 1) * step, e)
        if b > a:
            jobs.append((item, (p0 + a * stride, b - a, bases[0] + 8 * a, bases[1] + 4 * a, bases[2] + a, row,
                                 stream)))
    if threads > 1 and len(jobs) > 1:
        pool = cpu_pool(threads)
        futures = [pool.submit(item, *args) for item, args in jobs[1:]]
        jobs[0][0](*jobs[0][1])
        for f in futures:
            f.result()
    else:
        for item, args in jobs:
            item(*args)
