"""Launch the projection kernels over one chunk of points: CPU point slices on the pool, or one CUDA launch."""

from __future__ import annotations

import numpy as np
import warp as wp

from . import kernels as _k
from .buffers import Buffers
from .pool import on_pool

CPU_BLOCK = 4096  # points per CPU task: one camera's data stays in registers over this run
MAX_SLICE = 1 << 28  # points per CPU launch (int32 indices)
GPU_BLOCK = 512  # threads per block of the table kernels (fewer blocks: fewer copies of the table)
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
        kernel = _k.project_block_kernels[(buf.pts.width, host.dtype)]
        n = buf.pts.n
        bases = (buf.uv.ctypes.data, buf.depth.ctypes.data, buf.culled.ctypes.data)

        def run(a: int, b: int) -> None:
            # pointers to point a and to camera 0's output a; the kernel adds 64-bit row offsets per camera
            wp.launch(kernel, dim=(b - a + CPU_BLOCK - 1) // CPU_BLOCK,
                      inputs=[host.ctypes.data + a * host.strides[0], b - a, cams, CPU_BLOCK,
                              bases[0] + 8 * a, bases[1] + 4 * a, bases[2] + a, n], device="cpu")

        k = min(2 * threads, max(1, (e - s) // CPU_BLOCK)) if threads > 1 else 1
        k = max(k, -(-(e - s) // MAX_SLICE))  # at most 2^28 points a launch: the kernel's int32 indices stay in range
        on_pool(kernel, run, np.linspace(s, e, k + 1).astype(np.int64), threads)
        return
    outs = buf.outputs(s, e)
    points = buf.points(s, e)
    if isinstance(cams, list):  # groups of up to TABLE_CAMERAS cameras, each table in shared memory
        for m0, m1, rows, with_body in cams:
            wp.launch_tiled(_k.project_table_kernels[with_body], dim=[-(-(e - s) // GPU_BLOCK)],
                            inputs=[points, rows, e - s], outputs=[o[m0:m1] for o in outs], block_dim=GPU_BLOCK,
                            device=dev)
    else:
        wp.launch(_k.project_camera_kernel, dim=e - s, inputs=[points, cams], outputs=[o[0] for o in outs],
                  block_dim=GPU_CAMERA_BLOCK, device=dev)
    buf.download(s, e, outs)
