"""Z-buffer kernels: per camera and pixel keep only the nearest visible point, ties to the lower index.

Three deterministic passes over the projected points (no ordering-dependent atomics):

1. ``zmin``: ``zdepth[pixel] = min(depth)`` over visible points (directions, w = 0, count as infinitely far);
2. ``zindex``: ``zidx[pixel] = min(index)`` over points whose depth equals ``zdepth[pixel]``;
3. ``zcull``: every visible point that is not ``zidx[pixel]`` gets the ZBUFFER bit.

That is the CUDA z-buffer (pixel buffers of all cameras in one flat array, camera m starting at ``offset[m]``);
the CPU's, with the same bits and no pixel buffer of the whole image, is :mod:`.zbands`.

Points inside the margin but outside the sensor have no pixel and are left as they are.
:func:`zbuffer_cull` runs the passes over a call's chunks.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import warp as wp

from .arrays import camera_spans, camera_views
from .buffers import progress_over
from .device import cpu_module_options
from .kernels import FLT_MAX, ZBUFFER, point_w
from .zbands import zbuffer_cpu

if TYPE_CHECKING:
    from .buffers import Buffers
    from .cameras import CameraSpec

wp.set_module_options(cpu_module_options())

NO_POINT_INDEX = np.iinfo(np.int64).max  # zidx fill: the pixel has no point yet
NO_POINT = wp.constant(wp.int64(NO_POINT_INDEX))


@wp.func
def pixel_of(uv: wp.vec2, m: int, width: wp.array(dtype=wp.int32), height: wp.array(dtype=wp.int32),
             offset: wp.array(dtype=wp.int64)) -> wp.int64:
    """Flat pixel index of uv in camera m's buffer, or −1 when uv is off the sensor."""
    px = int(wp.floor(uv[0]))
    py = int(wp.floor(uv[1]))
    if px < 0 or py < 0 or px >= width[m] or py >= height[m]:
        return wp.int64(-1)
    return offset[m] + wp.int64(py) * wp.int64(width[m]) + wp.int64(px)


@wp.func
def zbuffer_depth(w: wp.float32, depth: wp.float32) -> wp.float32:
    """The depth a point competes with: directions (w = 0) are behind every point."""
    if w == 0.0:
        return FLT_MAX
    return depth


@wp.kernel
def zmin_kernel(
    points: wp.array(dtype=Any),
    uv: wp.array2d(dtype=wp.vec2),
    depth: wp.array2d(dtype=wp.float32),
    culled: wp.array2d(dtype=wp.uint8),
    width: wp.array(dtype=wp.int32),
    height: wp.array(dtype=wp.int32),
    offset: wp.array(dtype=wp.int64),
    zdepth: wp.array(dtype=wp.float32),
):
    m, i = wp.tid()
    if culled[m, i] == wp.uint8(0):
        pix = pixel_of(uv[m, i], m, width, height, offset)
        if pix >= wp.int64(0):
            wp.atomic_min(zdepth, pix, zbuffer_depth(point_w(points[i]), depth[m, i]))


@wp.kernel
def zindex_kernel(
    points: wp.array(dtype=Any),
    uv: wp.array2d(dtype=wp.vec2),
    depth: wp.array2d(dtype=wp.float32),
    culled: wp.array2d(dtype=wp.uint8),
    width: wp.array(dtype=wp.int32),
    height: wp.array(dtype=wp.int32),
    offset: wp.array(dtype=wp.int64),
    zdepth: wp.array(dtype=wp.float32),
    base: wp.int64,
    zidx: wp.array(dtype=wp.int64),
):
    m, i = wp.tid()
    if culled[m, i] == wp.uint8(0):
        pix = pixel_of(uv[m, i], m, width, height, offset)
        if pix >= wp.int64(0) and zbuffer_depth(point_w(points[i]), depth[m, i]) == zdepth[pix]:
            wp.atomic_min(zidx, pix, base + wp.int64(i))


@wp.kernel
def zcull_kernel(
    uv: wp.array2d(dtype=wp.vec2),
    width: wp.array(dtype=wp.int32),
    height: wp.array(dtype=wp.int32),
    offset: wp.array(dtype=wp.int64),
    zidx: wp.array(dtype=wp.int64),
    base: wp.int64,
    culled: wp.array2d(dtype=wp.uint8),
):
    m, i = wp.tid()
    if culled[m, i] == wp.uint8(0):
        pix = pixel_of(uv[m, i], m, width, height, offset)
        if pix >= wp.int64(0) and zidx[pix] != base + wp.int64(i):
            culled[m, i] = culled[m, i] | ZBUFFER


def zbuffer_cull(buf: Buffers, specs: list[CameraSpec], return_depth_image: bool, progress: bool,
                 threads: int, reuse: tuple | None = None) -> tuple[list[np.ndarray] | None, tuple]:
    """Give every visible point that a nearer one (or an as near one with a lower index) hides in its pixel the
    ZBUFFER bit, in ``buf``'s culled outputs, over all its chunks.

    ``reuse``: the z-buffers of an earlier call: on CUDA its pixel buffers when the image sizes and device are
    the same, on the CPU its binning scratch (grown when too small: fresh pages cost more than the binning's
    writes into them).

    Returns
    -------
    depth_images : list of (H, W) float32 ndarray, or None
        With ``return_depth_image``: each camera's nearest depth per pixel, +inf where no point landed.
    zbuffers : (zdepth, zidx, scratch)
        CUDA: the pixel buffers (``scratch`` None); CPU: ``(None, None, scratch)``, the binning's arrays (a dict).
        For ``reuse`` by a later call.
    """
    dev = buf.device
    widths = np.array([s.width for s in specs], np.int32)
    heights = np.array([s.height for s in specs], np.int32)
    offsets = np.concatenate([[0], np.cumsum(widths.astype(np.int64) * heights)]).astype(np.int64)
    pixels = int(offsets[-1])
    m = len(specs)
    if dev == "cpu":
        image = np.full(pixels, np.inf, np.float32) if return_depth_image else None
        scratch = reuse[2] if reuse is not None and isinstance(reuse[2], dict) else {}
        zbuffer_cpu(buf, widths, heights, offsets, image, threads, progress, scratch)
        zbuffers = (None, None, scratch)
        flat = image
    else:
        w_a, h_a = wp.array(widths, device=dev), wp.array(heights, device=dev)
        off_a = wp.array(offsets[:-1], device=dev)
        if reuse is not None and reuse[0] is not None and reuse[0].shape == (pixels,) and str(reuse[0].device) == dev:
            zdepth, zidx = reuse[:2]
        else:
            zdepth = wp.empty(pixels, dtype=wp.float32, device=dev)
            zidx = wp.empty(pixels, dtype=wp.int64, device=dev)
        zdepth.fill_(float(np.finfo(np.float32).max))
        zidx.fill_(NO_POINT_INDEX)
        sizes = (w_a, h_a, off_a)  # per camera; with several cameras and 2²⁸ rows or more, a launch a camera
        for s, e in progress_over(buf.chunks, progress, "z-buffer depth"):
            points, outs = buf.points(s, e), buf.outputs(s, e, upload=True)  # (host chunks: uploaded once)
            for c0, c1 in camera_spans(outs[0]):
                wp.launch(zmin_kernel, dim=(c1 - c0, e - s),
                          inputs=[points, *camera_views(outs, c0, c1), *camera_views(sizes, c0, c1)],
                          outputs=[zdepth], device=dev)
        for s, e in progress_over(buf.chunks, progress, "z-buffer index"):
            points, outs = buf.points(s, e), buf.outputs(s, e, upload=True)
            for c0, c1 in camera_spans(outs[0]):
                wp.launch(zindex_kernel, dim=(c1 - c0, e - s),
                          inputs=[points, *camera_views(outs, c0, c1), *camera_views(sizes, c0, c1), zdepth,
                                  wp.int64(s)],
                          outputs=[zidx], device=dev)
        for s, e in progress_over(buf.chunks, progress, "z-buffer cull"):
            outs = buf.outputs(s, e, upload=True)
            for c0, c1 in camera_spans(outs[0]):
                uv, _, culled = camera_views(outs, c0, c1)
                wp.launch(zcull_kernel, dim=(c1 - c0, e - s),
                          inputs=[uv, *camera_views(sizes, c0, c1), zidx, wp.int64(s)], outputs=[culled], device=dev)
            buf.download(s, e, outs, which=(2,))
        zbuffers = (zdepth, zidx, None)
        flat = None
        if return_depth_image:
            flat = zdepth.numpy()
            flat = np.where(flat >= np.finfo(np.float32).max, np.float32(np.inf), flat)
    if not return_depth_image:
        return None, zbuffers
    return [flat[offsets[i]:offsets[i + 1]].reshape(specs[i].height, specs[i].width) for i in range(m)], zbuffers
