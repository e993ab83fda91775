"""Z-buffer kernels: per camera and pixel keep only the nearest visible point, ties to the lower index.

Three deterministic passes over the projected points (no ordering-dependent atomics):

1. ``zmin``: ``zdepth[pixel] = min(depth)`` over visible points (directions, w = 0, count as infinitely far);
2. ``zindex``: ``zidx[pixel] = min(index)`` over points whose depth equals ``zdepth[pixel]``;
3. ``zcull``: every visible point that is not ``zidx[pixel]`` gets the ZBUFFER bit.

On the CPU passes 1 and 2 are one ordered pass per image tile instead: the visible points are binned by tile of
``ZTILE`` × ``ZTILE`` pixels in point order (a count pass and a write pass over point ranges, one per pool
thread, with a tile-major scan between them), then each tile's points take its pixels in order, "strictly
nearer than what the pixel holds" keeping the nearest point and, among equally near ones, the first; tiles
hold disjoint pixels, so the threads take disjoint tile ranges, each tile's pixel buffers in cache. Pass 3 is a
sequential pass that marks every visible point on the sensor (``zmark``) and one access per pixel that unmarks
its winner: the same bits with one random access per pixel rather than per point. In a call of one chunk
without depth images each tile's task does that unmark itself and resets beforehand only the pixels its points
land in, so neither the fill nor the cull ever visits the whole image (``ztile``); otherwise the whole buffer is
filled first and ``zunmark`` scans every pixel after the last chunk.

Pixel buffers of all cameras live in one flat array, camera m starting at ``offset[m]``.
Points inside the margin but outside the sensor have no pixel and are left as they are.
:func:`zbuffer_cull` runs the passes over a call's chunks.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import warp as wp

from .buffers import progress_over
from .device import cpu_module_options
from .kernels import FLT_MAX, ZBUFFER, flag, point_w
from .pool import on_pool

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


ZBLOCK = 4096  # points (mark) or pixels (unmark) per (camera, block) task of the CPU cull kernels
ZBIN_ENTRIES = 1 << 24  # CPU z-buffer: cameras binned together hold at most this many (camera, point) pairs


ZTILE = 64  # CPU z-buffer: image tiles of ZTILE × ZTILE pixels (48 KiB of pixel buffers: in L2)


@wp.kernel
def zbin_kernel(
    points: wp.array(dtype=Any),
    uv_ptr: wp.uint64,
    uv_row: wp.int64,
    depth_ptr: wp.uint64,
    depth_row: wp.int64,
    culled_ptr: wp.uint64,
    culled_row: wp.int64,
    width: wp.array(dtype=wp.int32),
    height: wp.array(dtype=wp.int32),
    tile_base: wp.array(dtype=wp.int64),
    tiles_x: wp.array(dtype=wp.int32),
    m0: int,
    m1: int,
    lo: int,
    hi: int,
    write: int,
    cursor: wp.array(dtype=wp.int64),
    entry_pix: wp.array(dtype=wp.int32),
    entry_idx: wp.array(dtype=wp.int64),
    entry_depth: wp.array(dtype=wp.float32),
):
    """CPU z-buffer, binning (launch dim 1: one task's points [lo, hi) through cameras [m0, m1), in order): with
    ``write`` 0 count the visible points on the sensor per image tile into ``cursor[tile]``; with ``write`` 1 append
    each one's pixel, index and z-buffer depth at ``cursor[tile]`` (an exclusive scan of the counts, tile-major
    then task: every tile's entries come in point order). The (M, n) outputs come as camera 0's first point and
    row strides in bytes (flat rows: see :func:`zmark_block_kernel`); on the sensor ``0 ≤ u < W``, ``0 ≤ v < H``,
    where truncation is ``floor``."""
    k = hi - lo
    for m in range(m0, m1):
        row_uv = wp.array(ptr=uv_ptr + wp.uint64(m) * wp.uint64(uv_row) + wp.uint64(lo) * wp.uint64(8),
                          shape=(2 * k,), dtype=wp.float32)
        row_depth = wp.array(ptr=depth_ptr + wp.uint64(m) * wp.uint64(depth_row) + wp.uint64(lo) * wp.uint64(4),
                             shape=(k,), dtype=wp.float32)
        row_culled = wp.array(ptr=culled_ptr + wp.uint64(m) * wp.uint64(culled_row) + wp.uint64(lo), shape=(k,),
                              dtype=wp.uint8)
        w = width[m]
        wf = wp.float32(w)
        hf = wp.float32(height[m])
        base = tile_base[m]
        tx = tiles_x[m]
        j = wp.int32(0)
        while j < k:
            u = row_uv[2 * j]
            v = row_uv[2 * j + 1]
            on = (flag(row_culled[j] == wp.uint8(0)) & flag(u >= 0.0) & flag(u < wf) & flag(v >= 0.0)
                  & flag(v < hf))
            if on == 1:
                px = int(u)
                py = int(v)
                tile = base + wp.int64((py // ZTILE) * tx + px // ZTILE)
                o = cursor[tile]
                if write == 1:
                    entry_pix[o] = py * w + px
                    entry_idx[o] = wp.int64(lo + j)
                    entry_depth[o] = zbuffer_depth(point_w(points[lo + j]), row_depth[j])
                cursor[tile] = o + wp.int64(1)
            j += 1


@wp.func
def unmark_winners(zidx: Any, k: int, base: wp.int64, count: wp.int64, culled: Any):
    """For each of the ``k`` pixels of the flat ``zidx``: its winner, when one of the chunk's ``count`` points from
    ``base``, loses the ZBUFFER bit in the chunk's flat ``culled`` row (an empty pixel holds NO_POINT, past every
    chunk)."""
    j = wp.int32(0)
    while j < k:
        q = zidx[j] - base
        if (flag(q >= wp.int64(0)) & flag(q < count)) == 1:
            culled[int(q)] = culled[int(q)] & ~ZBUFFER
        j += 1


@wp.kernel
def ztile_kernel(
    tile_start: wp.array(dtype=wp.int64),
    tile_offset: wp.array(dtype=wp.int64),
    k0: int,
    k1: int,
    entry_pix: wp.array(dtype=wp.int32),
    entry_idx: wp.array(dtype=wp.int64),
    entry_depth: wp.array(dtype=wp.float32),
    base: wp.int64,
    zdepth: wp.array(dtype=wp.float32),
    zidx: wp.array(dtype=wp.int64),
    tile_cam: wp.array(dtype=wp.int32),
    tile_x0: wp.array(dtype=wp.int32),
    tile_y0: wp.array(dtype=wp.int32),
    width: wp.array(dtype=wp.int32),
    height: wp.array(dtype=wp.int32),
    filled: int,
    unmark: int,
    count: wp.int64,
    culled_ptr: wp.uint64,
    culled_row: wp.int64,
):
    """CPU z-buffer, per tile (launch dim 1: tiles [k0, k1) of a camera group, tile k of camera ``tile_cam[k]``
    with its top-left pixel at (``tile_x0[k]``, ``tile_y0[k]``)). Only a tile with entries does any work, so the
    cost follows the visible points, not the image size:

    1. unless ``filled`` (the caller filled the whole buffer), the pixels its entries land in are reset (depth
       +inf: an empty pixel is farther than any point, directions at ``FLT_MAX`` included; no point);
    2. its entries, in point order, take their pixel when strictly nearer than what it holds (the first point of
       equal depth keeps it);
    3. with ``unmark``, each pixel's winner, when one of the chunk's ``count`` points from ``base``, loses the
       ZBUFFER bit that :func:`zmark_block_kernel` gave every visible point on the sensor (``culled_ptr``: the
       chunk's camera 0 outputs, ``culled_row`` their row stride in bytes) — the cull pass for a call of one
       chunk, with the tile's pixels still in cache.

    Steps 1 and 3 go entry by entry in a tile with few entries, row by row over the whole tile (flat rows,
    vectorised) in a tile with at least one entry per four pixels.

    A tile's pixels are one camera's and no other tile's, and a point wins at most one pixel of a camera, so tasks
    over disjoint tile ranges never write the same element."""
    for k in range(k0, k1):
        j0 = tile_start[k]
        j1 = tile_start[k + 1]
        if j0 == j1:
            continue
        m = tile_cam[k]
        w = width[m]
        x0 = tile_x0[k]
        y0 = tile_y0[k]
        nx = wp.min(x0 + ZTILE, w) - x0
        y1 = wp.min(y0 + ZTILE, height[m])
        off = tile_offset[k]
        # a tile with few entries touches only their pixels; one with many works on whole pixel rows (vectorised)
        by_rows = (j1 - j0) * wp.int64(4) >= wp.int64(nx * (y1 - y0))
        if filled == 0:
            if by_rows:
                for y in range(y0, y1):
                    p0 = wp.uint64(off + wp.int64(y) * wp.int64(w) + wp.int64(x0))
                    zd = wp.array(ptr=zdepth.ptr + p0 * wp.uint64(4), shape=(nx,), dtype=wp.float32)
                    zi = wp.array(ptr=zidx.ptr + p0 * wp.uint64(8), shape=(nx,), dtype=wp.int64)
                    x = wp.int32(0)
                    while x < nx:
                        zd[x] = wp.inf
                        zi[x] = NO_POINT
                        x += 1
            else:
                j = j0
                while j < j1:
                    pix = off + wp.int64(entry_pix[j])
                    zdepth[pix] = wp.inf
                    zidx[pix] = NO_POINT
                    j += wp.int64(1)
        j = j0
        while j < j1:
            pix = off + wp.int64(entry_pix[j])
            d = entry_depth[j]
            if d < zdepth[pix]:
                zdepth[pix] = d
                zidx[pix] = base + entry_idx[j]
            j += wp.int64(1)
        if unmark != 0:
            culled = wp.array(ptr=culled_ptr + wp.uint64(m) * wp.uint64(culled_row), shape=(int(count),),
                              dtype=wp.uint8)
            if by_rows:
                for y in range(y0, y1):
                    p0 = wp.uint64(off + wp.int64(y) * wp.int64(w) + wp.int64(x0))
                    unmark_winners(wp.array(ptr=zidx.ptr + p0 * wp.uint64(8), shape=(nx,), dtype=wp.int64), nx, base,
                                   count, culled)
            else:
                j = j0
                while j < j1:
                    q = entry_idx[j]
                    if zidx[off + wp.int64(entry_pix[j])] == base + q:  # this entry won its pixel
                        culled[int(q)] = culled[int(q)] & ~ZBUFFER
                    j += wp.int64(1)


@wp.kernel
def zmark_block_kernel(
    uv_ptr: wp.uint64,
    uv_row: wp.int64,
    culled_ptr: wp.uint64,
    culled_row: wp.int64,
    n: int,
    width: wp.array(dtype=wp.int32),
    height: wp.array(dtype=wp.int32),
    block: int,
    m0: int,
):
    """CPU cull, step 1 (a sequential pass, launch dim (cameras, blocks of ``block`` of the ``n`` points) for the
    cameras from ``m0``): every visible point on the sensor gets the ZBUFFER bit; :func:`zunmark_kernel` (or the
    unmark step of :func:`ztile_kernel`) then clears it from each pixel's winner. ``uv_ptr``/``culled_ptr`` point
    at camera 0's first point of the (M, n) outputs, ``*_row`` are their row strides in bytes; flat arrays and a
    branch-free ``while`` loop, so the CPU compiler vectorises it. On the sensor: ``0 ≤ u < W`` and ``0 ≤ v < H``,
    the test of :func:`pixel_of` (``floor`` keeps these bounds)."""
    mt, b = wp.tid()
    m = m0 + mt
    start = b * block
    k = wp.min(start + block, n) - start
    if start < 0:
        return  # never taken (non-negative indices for the vectoriser)
    uv = wp.array(ptr=uv_ptr + wp.uint64(m) * wp.uint64(uv_row) + wp.uint64(start) * wp.uint64(8), shape=(2 * k,),
                  dtype=wp.float32)
    culled = wp.array(ptr=culled_ptr + wp.uint64(m) * wp.uint64(culled_row) + wp.uint64(start), shape=(k,),
                      dtype=wp.uint8)
    w = wp.float32(width[m])
    h = wp.float32(height[m])
    j = wp.int32(0)
    while j < k:
        u = uv[2 * j]
        v = uv[2 * j + 1]
        c = culled[j]
        on = flag(c == wp.uint8(0)) & flag(u >= 0.0) & flag(u < w) & flag(v >= 0.0) & flag(v < h)
        culled[j] = wp.where(on == 1, ZBUFFER, c)
        j += 1


@wp.kernel
def zunmark_kernel(
    width: wp.array(dtype=wp.int32),
    height: wp.array(dtype=wp.int32),
    offset: wp.array(dtype=wp.int64),
    zidx_ptr: wp.uint64,
    base: wp.int64,
    count: wp.int64,
    block: int,
    b0: int,
    culled_ptr: wp.uint64,
    culled_row: wp.int64,
):
    """CPU cull, step 2 (launch dim (M, blocks of ``block`` pixels from block ``b0``)): the point that won a pixel
    of camera m, when it is one of this chunk's ``count`` points from ``base``, keeps no ZBUFFER bit — the same
    bits as :func:`zcull_kernel`, with one random access per pixel instead of one per point. A point wins at most
    one pixel of a camera, so launches over disjoint pixel blocks never write the same byte. ``zidx_ptr`` is the
    flat pixel buffer, ``culled_ptr`` the chunk's camera 0 outputs with their row stride in bytes (an empty pixel
    holds NO_POINT, past every chunk)."""
    m, bl = wp.tid()
    npix = width[m] * height[m]
    start = (b0 + bl) * block
    k = wp.min(start + block, npix) - start
    if k <= 0:
        return
    zidx = wp.array(ptr=zidx_ptr + wp.uint64(offset[m] + wp.int64(start)) * wp.uint64(8), shape=(k,), dtype=wp.int64)
    culled = wp.array(ptr=culled_ptr + wp.uint64(m) * wp.uint64(culled_row), shape=(int(count),), dtype=wp.uint8)
    unmark_winners(zidx, k, base, count, culled)


def zbuffer_cull(buf: Buffers, specs: list[CameraSpec], return_depth_image: bool, progress: bool,
                 threads: int, reuse: tuple | None = None) -> tuple[list[np.ndarray] | None, tuple]:
    """Give every visible point that a nearer one (or an as near one with a lower index) hides in its pixel the
    ZBUFFER bit, in ``buf``'s culled outputs, over all its chunks.

    ``reuse``: the ``(zdepth, zidx, scratch)`` buffers of an earlier call: its pixel buffers when the image sizes
    and device are the same, and (CPU) its binning scratch, grown when too small (fresh pages cost more than the
    binning's writes into them).

    Returns
    -------
    depth_images : list of (H, W) float32 ndarray, or None
        With ``return_depth_image``: each camera's nearest depth per pixel, +inf where no point landed.
    zbuffers : (zdepth, zidx, scratch)
        The pixel buffers and the CPU binning's scratch (a dict; for ``reuse`` by a later call).
    """
    dev = buf.device
    widths = np.array([s.width for s in specs], np.int32)
    heights = np.array([s.height for s in specs], np.int32)
    offsets = np.concatenate([[0], np.cumsum(widths.astype(np.int64) * heights)]).astype(np.int64)
    w_a, h_a = wp.array(widths, device=dev), wp.array(heights, device=dev)
    off_a = wp.array(offsets[:-1], device=dev)
    pixels = int(offsets[-1])
    far = float(np.finfo(np.float32).max)
    scratch = reuse[2] if reuse is not None else {}
    if reuse is not None and reuse[0].shape == (pixels,) and str(reuse[0].device) == dev:
        zdepth, zidx = reuse[:2]
    elif dev == "cpu":  # NumPy memory (its fill runs at memset speed; Warp's CPU fill_ element by element)
        zdepth = wp.array(np.empty(pixels, np.float32), device="cpu", copy=False)
        zidx = wp.array(np.empty(pixels, np.int64), device="cpu", copy=False)
    else:
        zdepth = wp.empty(pixels, dtype=wp.float32, device=dev)
        zidx = wp.empty(pixels, dtype=wp.int64, device=dev)
    fill_all = return_depth_image or len(buf.chunks) > 1  # (the CPU z-buffer else fills only the tiles it uses)
    if dev == "cpu" and fill_all:
        zdepth.numpy().fill(np.inf)  # (ztile_kernel: an empty pixel is farther than any point)
        zidx.numpy().fill(NO_POINT_INDEX)
    elif dev != "cpu":
        zdepth.fill_(far)
        zidx.fill_(NO_POINT_INDEX)
    m = len(specs)
    if dev == "cpu":
        _zbuffer_cpu(buf, (w_a, h_a, off_a), zdepth, zidx, threads, progress, fill_all, scratch)
    else:
        for s, e in progress_over(buf.chunks, progress, "z-buffer depth"):
            uv, depth, culled = buf.outputs(s, e, upload=True)
            wp.launch(zmin_kernel, dim=(m, e - s), inputs=[buf.points(s, e), uv, depth, culled, w_a, h_a, off_a],
                      outputs=[zdepth], device=dev)
        for s, e in progress_over(buf.chunks, progress, "z-buffer index"):
            uv, depth, culled = buf.outputs(s, e, upload=True)
            wp.launch(zindex_kernel, dim=(m, e - s),
                      inputs=[buf.points(s, e), uv, depth, culled, w_a, h_a, off_a, zdepth, wp.int64(s)],
                      outputs=[zidx], device=dev)
        for s, e in progress_over(buf.chunks, progress, "z-buffer cull"):
            outs = buf.outputs(s, e, upload=True)
            wp.launch(zcull_kernel, dim=(m, e - s), inputs=[outs[0], w_a, h_a, off_a, zidx, wp.int64(s)],
                      outputs=[outs[2]], device=dev)
            buf.download(s, e, outs, which=(2,))
    if not return_depth_image:
        return None, (zdepth, zidx, scratch)
    flat = zdepth.numpy()
    flat = np.where(flat >= np.finfo(np.float32).max, np.float32(np.inf), flat)
    return [flat[offsets[i]:offsets[i + 1]].reshape(specs[i].height, specs[i].width) for i in range(m)], \
        (zdepth, zidx, scratch)


def _zbuffer_cpu(buf: Buffers, sizes, zdepth, zidx, threads: int, progress: bool, filled_all: bool,
                 scratch: dict) -> None:
    """The CPU z-buffer: the visible points binned by image tile (in point order), each tile with entries filled
    (unless ``filled_all``: the caller filled the whole buffer) and resolved in cache; then the cull pass (mark
    every visible point on the sensor, unmark each pixel's winner): for a call of one chunk inside each tile's
    task, else over every pixel after the last chunk."""
    m = buf.m
    w = sizes[0].numpy().astype(np.int64)
    h = sizes[1].numpy().astype(np.int64)
    tx, ty = -(-w // ZTILE), -(-h // ZTILE)
    tile_base = np.concatenate([[0], np.cumsum(tx * ty)]).astype(np.int64)
    tb_a, tx_a = wp.array(tile_base[:-1], device="cpu"), wp.array(tx.astype(np.int32), device="cpu")
    pix_offset = sizes[2].numpy()
    single = len(buf.chunks) == 1
    tasks = max(1, threads)
    for s, e in progress_over(buf.chunks, progress, "z-buffer depth"):
        uv, depth, culled = buf.outputs(s, e)
        points = buf.points(s, e)
        n = e - s
        bounds = np.linspace(0, n, tasks + 1).astype(np.int64)
        # cameras in groups of at most ZBIN_ENTRIES possible entries (memory: 16 bytes a visible point of a group)
        per = max(1, ZBIN_ENTRIES // max(n, 1))
        for m0 in range(0, m, per):
            _zbin_group((points, uv, depth, culled), sizes, (tb_a, tx_a, tile_base, tx, ty, pix_offset, filled_all),
                        (m0, min(m, m0 + per)), bounds, s, zdepth, zidx, buf.pts.vec, threads, single, scratch)
    if single:
        return
    max_pixels = int((sizes[0].numpy().astype(np.int64) * sizes[1].numpy()).max())
    for s, e in progress_over(buf.chunks, progress, "z-buffer cull"):
        uv, _, culled = buf.outputs(s, e)
        _zmark(uv, culled, sizes, 0, m, s, e, threads)

        def unmark(b0: int, b1: int, culled=culled, s=s, n=e - s) -> None:
            wp.launch(zunmark_kernel, dim=(m, b1 - b0), inputs=[*sizes, wp.uint64(zidx.ptr), wp.int64(s), wp.int64(n),
                                                                ZBLOCK, int(b0), wp.uint64(culled.ptr),
                                                                wp.int64(culled.strides[0])], device="cpu")

        nb = -(-max_pixels // ZBLOCK)
        on_pool(zunmark_kernel, unmark, np.linspace(0, nb, max(1, threads) + 1).astype(int), threads)


def _zmark(uv, culled, sizes, m0: int, m1: int, s: int, e: int, threads: int) -> None:
    """:func:`zmark_block_kernel` over cameras [m0, m1) of the chunk [s, e) (its (M, n) outputs ``uv``,
    ``culled``), the points split over the pool."""
    def mark(a: int, b: int) -> None:
        wp.launch(zmark_block_kernel, dim=(m1 - m0, -(-int(b - a) // ZBLOCK)), inputs=[
            uv.ptr + 8 * (int(a) - s), wp.int64(uv.strides[0]), culled.ptr + (int(a) - s),
            wp.int64(culled.strides[0]), int(b - a), sizes[0], sizes[1], ZBLOCK, m0], device="cpu")

    on_pool(zmark_block_kernel, mark, np.linspace(s, e, max(1, threads) + 1).astype(int), threads)


def _zbin_group(outs, sizes, tiling, cams, bounds: np.ndarray, s: int, zdepth, zidx, vec, threads: int,
                single: bool, scratch: dict) -> None:
    """Cameras [m0, m1) of one chunk (points from ``s``): count the entries per (task, tile), scan them tile-major,
    bin, then resolve the tiles with entries on the pool (see :func:`zbin_kernel`, :func:`ztile_kernel`); for a
    call of one chunk (``single``) mark the group's visible points first and unmark the winners tile by tile."""
    points, uv, depth, culled = outs
    rows = [wp.uint64(uv.ptr), wp.int64(uv.strides[0]), wp.uint64(depth.ptr), wp.int64(depth.strides[0]),
            wp.uint64(culled.ptr), wp.int64(culled.strides[0])]  # camera 0's first point of the chunk; row strides
    tb_a, tx_a, tile_base, tx, ty, pix_offset, filled_all = tiling
    m0, m1 = cams
    tasks = len(bounds) - 1
    n = int(bounds[-1])
    k_lo, k_hi = int(tile_base[m0]), int(tile_base[m1])
    nt = k_hi - k_lo
    counts = np.zeros((tasks, int(tile_base[-1])), np.int64)  # per task: its points' entries per tile, then cursors

    def binning(t0: int, t1: int, write: int, arrays) -> None:
        for t in range(t0, t1):
            cur = wp.array(counts[t], device="cpu", copy=False)
            wp.launch(zbin_kernel, dim=1, inputs=[points, *rows, sizes[0], sizes[1], tb_a, tx_a, m0, m1,
                                                  int(bounds[t]), int(bounds[t + 1]), write, cur],
                      outputs=list(arrays), device="cpu")

    none = (wp.zeros(0, dtype=wp.int32, device="cpu"), wp.zeros(0, dtype=wp.int64, device="cpu"),
            wp.zeros(0, dtype=wp.float32, device="cpu"))
    on_pool((zbin_kernel, vec, 0), lambda a, b: binning(a, b, 0, none), range(tasks + 1), threads)
    flat = counts[:, k_lo:k_hi].T.ravel()  # tile-major, then task: each tile's entries in point order
    total = int(flat.sum())
    if not total:
        return
    start = np.cumsum(flat) - flat
    counts[:, k_lo:k_hi] = start.reshape(nt, tasks).T  # the write pass's cursors
    arrays = tuple(wp.array(a, device="cpu", copy=False) for a in _entry_arrays(scratch, total))
    on_pool((zbin_kernel, vec, 1), lambda a, b: binning(a, b, 1, arrays), range(tasks + 1), threads)
    if single:  # the binning has read the visible points' bits: now every one on the sensor gets ZBUFFER
        _zmark(uv, culled, sizes, m0, m1, s, s + n, threads)
    tile_start = np.append(start.reshape(nt, tasks)[:, 0], total).astype(np.int64)
    tile_cam = np.repeat(np.arange(m0, m1), (tx * ty)[m0:m1])
    local = np.arange(k_lo, k_hi) - tile_base[tile_cam]  # each tile's index within its camera, row-major
    per_tile = [wp.array(a, device="cpu") for a in (
        tile_start, pix_offset[tile_cam].astype(np.int64), tile_cam.astype(np.int32),
        (local % tx[tile_cam] * ZTILE).astype(np.int32), (local // tx[tile_cam] * ZTILE).astype(np.int32))]
    cut = np.clip(np.searchsorted(tile_start, np.linspace(0, total, tasks + 1)[1:-1]), 0, nt)
    kb = np.maximum.accumulate(np.concatenate([[0], cut, [nt]]).astype(np.int64))  # tile ranges of equal entries

    def resolve(k0: int, k1: int) -> None:
        wp.launch(ztile_kernel, dim=1, inputs=[*per_tile[:2], int(k0), int(k1), *arrays, wp.int64(s), zdepth, zidx,
                                               *per_tile[2:], sizes[0], sizes[1], int(filled_all), int(single),
                                               wp.int64(n), wp.uint64(culled.ptr), wp.int64(culled.strides[0])],
                  device="cpu")

    on_pool(ztile_kernel, resolve, kb, threads)


def _entry_arrays(scratch: dict, total: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The binning's entry arrays (pixel int32, index int64, depth float32) for ``total`` entries, from
    ``scratch`` when they have room (else new ones, 1/8 larger, kept there for the next call)."""
    have = scratch.get("entries")
    if have is None or len(have[0]) < total:
        cap = total + total // 8
        have = scratch["entries"] = (np.empty(cap, np.int32), np.empty(cap, np.int64), np.empty(cap, np.float32))
    return have[0][:total], have[1][:total], have[2][:total]
