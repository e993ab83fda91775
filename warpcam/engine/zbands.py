"""The CPU z-buffer: per camera and pixel keep only the nearest visible point, ties to the lower index — the bits
of :mod:`.zbuffer`'s CUDA passes, with no pixel buffer of the whole image.

Every visible point on the sensor has a 64-bit key, ``ordered depth << 32 | point index`` (directions, w = 0, at
FLT_MAX), so the nearest point and among equally near ones the first has the smallest key. The points are
binned by band — ``2**ZBAND_SHIFT`` consecutive pixels of a camera's row-major image, whose keys fit in L2 — in
point order and in one pass (:func:`zband_kernel`: one lane of points per thread, each bin a chain of pages taken
as they fill, so no count pass), one 64-bit entry each: ``ordered depth << 32 | pixel in band << 16 | low 16 bits
of the index`` (a page holds points of one span of 2¹⁶ indices, its high bits kept with the page). Each band
then keeps, pixel by pixel, the smallest key of its entries in a key buffer of the band's size and clears its
winners' ZBUFFER bit (:func:`zresolve_kernel`, the bands shared out over the threads by their entries). The
random accesses are into one band (in cache), not the image.

Memory: 8 bytes a visible (camera, point) pair (cameras in groups of at most ``ZBIN_ENTRIES`` pairs), half
a MiB a thread and 16 bytes a band per thread (its cursor and page end) — not 12 bytes a pixel of every camera.
Points inside the margin but outside the sensor have no pixel and are left as they are.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import warp as wp

from .buffers import progress_over
from .device import cpu_module_options
from .kernels import ZBUFFER, flag, point_w
from .pool import on_pool

if TYPE_CHECKING:
    from .buffers import Buffers

wp.set_module_options(cpu_module_options())

ZBAND_SHIFT = 16  # CPU z-buffer: a band is 2**ZBAND_SHIFT pixels (512 KiB of 64-bit keys: in L2); at most 16
ZPAGE = 1024  # CPU z-buffer: entries a page of a band's bin (fewer where part-full pages would reserve too much)
ZPAGE_MIN = 16  # CPU z-buffer: entries a page at least
ZSPAN = 16  # CPU z-buffer: a page holds points of one span of 2**ZSPAN indices (the entry keeps the low bits); ≤ 16
ZLANE_POINTS = 4096  # CPU z-buffer: points a binning lane at least (else fewer lanes than threads)
ZBIN_ENTRIES = 1 << 24  # CPU z-buffer: cameras binned together hold at most this many (camera, point) pairs
EMPTY_KEY = wp.constant(wp.uint64(np.iinfo(np.uint64).max))  # a pixel no point landed in: after every key
MAX_ZBUFFER_POINTS = 1 << 30  # CPU z-buffer: points a call (int32 point and entry indices in the binning)
FLT_MAX_BITS = wp.constant(wp.uint32(0x7F7FFFFF))  # float32 bits of FLT_MAX (a direction's z-buffer depth)
INF_BITS = wp.constant(wp.uint32(0x7F800000))  # float32 bits of +inf
SIGN_BIT = wp.constant(wp.uint32(0x80000000))
LOW16 = wp.constant(wp.uint64(0xFFFF))
HIGH32 = wp.constant(wp.uint64(0xFFFFFFFF00000000))  # an entry's (and a key's) ordered depth
LOW32 = wp.constant(wp.uint64(0xFFFFFFFF))  # a key's point index
ZPREFETCH = 512  # CPU z-buffer: bytes ahead of a bin's next entry that its cache line is asked for
ZAHEAD = 256  # CPU z-buffer: pixels ahead of a dense band's winners scan whose winner's culled byte is asked for


@wp.func_native("""
__builtin_prefetch(reinterpret_cast<const char*>(ptr), 1, 3);
""")
def prefetch_write(ptr: wp.uint64):
    """Ask for the cache line at ``ptr``, to be written (a hint). The binning writes to one place per band:
    more streams than the hardware prefetcher follows."""
    ...


@wp.func_native("""
return reinterpret_cast<const long long*>(ptr)[i];
""")
def load_i64(ptr: wp.uint64, i: wp.int64) -> wp.int64:
    """Element ``i`` of the int64 array at ``ptr`` (a raw load: no index wrap-around, no runtime stride)."""
    ...


@wp.func_native("""
reinterpret_cast<long long*>(ptr)[i] = v;
""")
def store_i64(ptr: wp.uint64, i: wp.int64, v: wp.int64):
    """Store ``v`` at element ``i`` of the int64 array at ``ptr`` (raw, as :func:`load_i64`)."""
    ...


@wp.func_native("""
reinterpret_cast<unsigned long long*>(ptr)[i] = v;
""")
def store_u64(ptr: wp.uint64, i: wp.int64, v: wp.uint64):
    """Store ``v`` at element ``i`` of the uint64 array at ``ptr`` (raw, as :func:`load_i64`)."""
    ...


@wp.func
def ordered_depth(bits: wp.uint32) -> wp.uint32:
    """A float32's bits as an unsigned integer of the same order (−0 as +0): negative values flipped, positive
    ones above them."""
    if bits == SIGN_BIT:
        return SIGN_BIT  # −0 is +0
    if (bits & SIGN_BIT) != wp.uint32(0):
        return ~bits
    return bits | SIGN_BIT


@wp.func
def depth_bits(ordered: wp.uint32) -> wp.uint32:
    """The inverse of :func:`ordered_depth`: the float32 bits of an ordered depth."""
    if (ordered & SIGN_BIT) != wp.uint32(0):
        return ordered & ~SIGN_BIT
    return ~ordered


@wp.func
def key_of_entry(entry: wp.uint64, span: wp.uint64, span_shift: int) -> wp.uint64:
    """The key ``ordered depth << 32 | point index`` of a bin entry of a page of index span ``span`` (spans of
    ``2**span_shift`` indices)."""
    return (entry & HIGH32) | (span << wp.uint64(span_shift)) | (entry & LOW16)


@wp.kernel
def zband_kernel(
    points: wp.array(dtype=Any),
    uv_ptr: wp.uint64,
    uv_row: wp.int64,
    depth_ptr: wp.uint64,
    depth_row: wp.int64,
    culled_ptr: wp.uint64,
    culled_row: wp.int64,
    width: wp.array(dtype=wp.int32),
    height: wp.array(dtype=wp.int32),
    band_base: wp.array(dtype=wp.int32),
    shift: int,
    span_shift: int,
    page: int,
    m0: int,
    m1: int,
    lo: int,
    hi: int,
    cursor: wp.array(dtype=wp.int64),
    page_end: wp.array(dtype=wp.int64),
    next_page: wp.array(dtype=wp.int64),
    page_band: wp.array(dtype=wp.int32),
    page_span: wp.array(dtype=wp.int32),
    page_fill: wp.array(dtype=wp.int32),
    entry: wp.array(dtype=wp.uint64),
):
    """CPU z-buffer, binning (launch dim 1: one lane's points [lo, hi) through cameras [m0, m1), in order). Every
    visible point on the sensor (``0 ≤ u < W``, ``0 ≤ v < H``, truncation is ``floor`` there) gets the ZBUFFER bit
    (the winners lose it in :func:`zresolve_kernel`) and an entry in the bin of its band (``2**shift`` pixels of
    the row-major image, ``shift`` ≤ 16): ``ordered depth << 32 | pixel in band << 16 | index & (2**span_shift -
    1)`` (``span_shift`` ≤ 16).

    A bin is a chain of pages of ``page`` entries: ``cursor[band]`` is where the band's next entry goes and
    ``page_end[band]`` where its page ends; a full page (or the first, or the first of a new span of
    2**span_shift point indices) takes the lane's next page ``next_page[0]``, recorded in ``page_band`` and
    ``page_span``; the page it leaves gets its ``page_fill`` (the last page of each band is the caller's to
    close). The (M, n)
    outputs come as camera 0's first point and row strides in bytes; ``depth_ptr`` is read as float32 bits."""
    k = hi - lo
    mask = (wp.int64(1) << wp.int64(shift)) - wp.int64(1)
    span_mask = (wp.uint64(1) << wp.uint64(span_shift)) - wp.uint64(1)
    for m in range(m0, m1):
        row_uv = wp.array(ptr=uv_ptr + wp.uint64(m) * wp.uint64(uv_row) + wp.uint64(lo) * wp.uint64(8),
                          shape=(2 * k,), dtype=wp.float32)
        row_depth = wp.array(ptr=depth_ptr + wp.uint64(m) * wp.uint64(depth_row) + wp.uint64(lo) * wp.uint64(4),
                             shape=(k,), dtype=wp.uint32)
        row_culled = wp.array(ptr=culled_ptr + wp.uint64(m) * wp.uint64(culled_row) + wp.uint64(lo), shape=(k,),
                              dtype=wp.uint8)
        w = wp.int64(width[m])
        wf = wp.float32(width[m])
        hf = wp.float32(height[m])
        base = band_base[m]
        b_end = band_base[m + 1]
        j = wp.int32(0)
        while j < k:
            span = (lo + j) >> span_shift
            s_end = wp.min(((span + 1) << span_shift) - lo, k)  # this span's end
            for band in range(base, b_end):  # a new span: every band's next entry takes a new page
                page_end[band] = cursor[band]
            while j < s_end:
                u = row_uv[2 * j]
                v = row_uv[2 * j + 1]
                on = (flag(row_culled[j] == wp.uint8(0)) & flag(u >= 0.0) & flag(u < wf) & flag(v >= 0.0)
                      & flag(v < hf))
                if on == 1:
                    flat = wp.int64(int(v)) * w + wp.int64(int(u))
                    bin_ = wp.int64(base) + (flat >> wp.int64(shift))
                    o = load_i64(cursor.ptr, bin_)
                    if o == load_i64(page_end.ptr, bin_):
                        if o > wp.int64(0):  # close the page it leaves
                            last = (o - wp.int64(1)) // wp.int64(page)
                            page_fill[int(last)] = int(o - last * wp.int64(page))
                        g = next_page[0]
                        next_page[0] = g + wp.int64(1)
                        page_band[int(g)] = int(bin_)
                        page_span[int(g)] = span
                        o = g * wp.int64(page)
                        store_i64(page_end.ptr, bin_, o + wp.int64(page))
                    bits = row_depth[j]
                    if point_w(points[lo + j]) == 0.0:
                        bits = FLT_MAX_BITS
                    prefetch_write(entry.ptr + wp.uint64(o * wp.int64(8) + wp.int64(ZPREFETCH)))
                    store_u64(entry.ptr, o, (wp.uint64(ordered_depth(bits)) << wp.uint64(32))
                              | (wp.uint64(flat & mask) << wp.uint64(16)) | (wp.uint64(lo + j) & span_mask))
                    store_i64(cursor.ptr, bin_, o + wp.int64(1))
                    row_culled[j] = ZBUFFER
                j += 1


@wp.func
def take_pixel(key: wp.uint64, culled: wp.array(dtype=wp.uint8), image: wp.array(dtype=wp.uint32), q: int,
               with_image: bool):
    """The winner of pixel ``q`` of a band, whose key is ``key``: its ZBUFFER bit cleared in ``culled``, and with
    ``with_image`` its depth (+inf for a direction) as float32 bits at ``image[q]``."""
    i = int(key & LOW32)
    culled[i] = culled[i] & ~ZBUFFER
    if with_image:
        bits = depth_bits(wp.uint32(key >> wp.uint64(32)))
        image[q] = wp.where(bits == FLT_MAX_BITS, INF_BITS, bits)


@wp.kernel
def zresolve_kernel(
    kbase: int,
    k0: int,
    k1: int,
    band_pages: wp.array(dtype=wp.int64),
    pages: wp.array(dtype=wp.int64),
    page_fill: wp.array(dtype=wp.int32),
    page_span: wp.array(dtype=wp.int32),
    entry: wp.array(dtype=wp.uint64),
    band_cam: wp.array(dtype=wp.int32),
    band_pixels: wp.array(dtype=wp.int32),
    band_offset: wp.array(dtype=wp.int64),
    span_shift: int,
    page: int,
    keys_ptr: wp.uint64,
    culled_ptr: wp.uint64,
    culled_row: wp.int64,
    n: wp.int64,
    image_ptr: wp.uint64,
):
    """CPU z-buffer, per band (launch dim 1: bands ``kbase + k`` for k in [k0, k1); band ``kbase + k``'s pages
    are ``pages[band_pages[k]:band_pages[k + 1]]``, page g holding ``page_fill[g]`` entries from ``g·page``, of
    points of index span ``page_span[g]``, spans of ``2**span_shift``). In the task's own key buffer at
    ``keys_ptr`` (a band's pixels, in L2) each pixel keeps the smallest key of the entries that land in it; the
    point of each pixel's key, the pixel's winner, loses the ZBUFFER bit in its camera's row of the ``n`` culled
    outputs (``culled_ptr``: camera 0's, ``culled_row`` the row stride in bytes). With ``image_ptr`` (the flat
    float32 depth images, filled with +inf beforehand; 0 for none) each pixel with a point gets its depth, +inf
    for a direction; ``band_offset[b]`` is the band's first pixel there.

    A band with fewer entries than pixels resets and reads back only the pixels they land in (at 10⁶ points
    on one thread: 5.2 ms instead of 11.7 with the whole band from a quarter); a dense one works on the whole
    band. A point wins at most one pixel of a camera and bands hold disjoint
    pixels, so tasks over disjoint band ranges never write the same element."""
    for kk in range(k0, k1):
        b = kbase + kk
        g0 = int(band_pages[kk])
        g1 = int(band_pages[kk + 1])
        if g0 == g1:
            continue
        npix = band_pixels[b]
        keys = wp.array(ptr=keys_ptr, shape=(npix,), dtype=wp.uint64)
        culled = wp.array(ptr=culled_ptr + wp.uint64(band_cam[b]) * wp.uint64(culled_row), shape=(int(n),),
                          dtype=wp.uint8)
        image = wp.array(ptr=image_ptr + wp.uint64(band_offset[b]) * wp.uint64(4), shape=(npix,), dtype=wp.uint32)
        with_image = image_ptr != wp.uint64(0)
        entries = wp.int32(0)
        for gi in range(g0, g1):
            entries += page_fill[int(pages[gi])]
        dense = entries >= npix
        if dense:
            q = wp.int32(0)
            while q < npix:
                keys[q] = EMPTY_KEY
                q += 1
        for gi in range(g0, g1):
            g = pages[gi]
            e = g * wp.int64(page)
            e1 = e + wp.int64(page_fill[int(g)])
            if not dense:
                while e < e1:
                    keys[int((entry[e] >> wp.uint64(16)) & LOW16)] = EMPTY_KEY
                    e += wp.int64(1)
        for gi in range(g0, g1):
            g = pages[gi]
            span = wp.uint64(page_span[int(g)])
            e = g * wp.int64(page)
            e1 = e + wp.int64(page_fill[int(g)])
            while e < e1:
                x = entry[e]
                p = int((x >> wp.uint64(16)) & LOW16)
                keys[p] = wp.min(keys[p], key_of_entry(x, span, span_shift))
                e += wp.int64(1)
        if dense:
            q = wp.int32(0)
            while q < npix:
                ahead = keys[wp.min(q + ZAHEAD, npix - 1)]  # its winner's culled byte, asked for early
                if ahead != EMPTY_KEY:
                    prefetch_write(culled.ptr + (ahead & LOW32))
                key = keys[q]
                if key != EMPTY_KEY:
                    take_pixel(key, culled, image, q, with_image)
                q += 1
        else:
            for gi in range(g0, g1):
                g = pages[gi]
                span = wp.uint64(page_span[int(g)])
                e = g * wp.int64(page)
                e1 = e + wp.int64(page_fill[int(g)])
                while e < e1:
                    x = entry[e]
                    p = int((x >> wp.uint64(16)) & LOW16)
                    key = key_of_entry(x, span, span_shift)
                    if keys[p] == key:  # this entry won its pixel
                        take_pixel(key, culled, image, p, with_image)
                    e += wp.int64(1)


def zbuffer_cpu(buf: Buffers, widths: np.ndarray, heights: np.ndarray, offsets: np.ndarray,
                image: np.ndarray | None, threads: int, progress: bool, scratch: dict) -> None:
    """The CPU z-buffer over the whole dense result (the CPU holds every chunk's outputs): cameras in groups of
    at most ZBIN_ENTRIES (camera, point) pairs, each binned by band (:func:`zband_kernel`, the points split in
    one lane per thread) and resolved band by band (:func:`zresolve_kernel`, bands split over the threads by
    their entries). ``image``: the flat depth images (+inf), or None."""
    m, n = buf.m, buf.pts.n
    if n > MAX_ZBUFFER_POINTS:
        raise ValueError(f"the CPU z-buffer takes at most {MAX_ZBUFFER_POINTS} points a call, got {n}: pass fewer "
                         "points per call")
    shift = ZBAND_SHIFT
    pixels = widths.astype(np.int64) * heights
    nbands = -(-pixels // (1 << shift))
    band_base = np.concatenate([[0], np.cumsum(nbands)]).astype(np.int64)
    band_cam = np.repeat(np.arange(m), nbands)
    band_first = (np.arange(int(band_base[-1])) - band_base[band_cam]) << shift  # its first pixel in the image
    band_pixels = np.minimum(1 << shift, pixels[band_cam] - band_first).astype(np.int32)
    per_band = [wp.array(a, device="cpu") for a in (band_cam.astype(np.int32), band_pixels,
                                                     offsets[band_cam] + band_first)] + [ZSPAN]
    geometry = [wp.array(a, device="cpu") for a in (widths, heights, band_base.astype(np.int32))] + [shift, ZSPAN]
    uv, depth, culled = buf.uv, buf.depth, buf.culled
    outs = [wp.uint64(uv.ctypes.data), wp.int64(uv.strides[0]), wp.uint64(depth.ctypes.data),
            wp.int64(depth.strides[0]), wp.uint64(culled.ctypes.data), wp.int64(culled.strides[0])]
    points = buf.points(0, n)
    lanes = max(1, min(threads, n // ZLANE_POINTS))
    bounds = np.linspace(0, n, lanes + 1).astype(np.int64)
    spans = int(_lane_spans(bounds).max())
    # cameras a group: at most ZBIN_ENTRIES (camera, point) pairs, and room for at most ZBIN_ENTRIES entries in
    # part-full pages (one a band, span and lane at most; memory not touched unless written, but reserved)
    per = max(1, min(ZBIN_ENTRIES // max(n, 1), ZBIN_ENTRIES // (lanes * spans * ZPAGE_MIN * int(nbands.max()))))
    groups = [(m0, min(m, m0 + per)) for m0 in range(0, m, per)]
    for m0, m1 in progress_over(groups, progress, "z-buffer"):
        k_lo, k_hi = int(band_base[m0]), int(band_base[m1])
        binned = _zbin(points, outs, geometry, (m0, m1, k_lo, k_hi), bounds, threads, scratch, buf.pts.vec)
        _zresolve(binned, (k_lo, k_hi), per_band, band_pixels, culled, n, image, threads, scratch)


def _lane_spans(bounds: np.ndarray) -> np.ndarray:
    """How many spans of 2**ZSPAN point indices each lane of ``bounds`` (point ranges) touches."""
    return ((bounds[1:] - 1) >> ZSPAN) - (bounds[:-1] >> ZSPAN) + 1


def _zbin(points, outs, geometry, cams, bounds: np.ndarray, threads: int, scratch: dict, vec):
    """Bin cameras [m0, m1) (bands [k_lo, k_hi)) of every point with :func:`zband_kernel`, one lane per range of
    ``bounds``.

    Returns ``(pages, band_pages, page)``: the pages taken, band by band; where band ``k_lo + b``'s pages start
    in them (``band_pages[b]``, and the end); the entries a page (the pages' fills and spans are in
    ``scratch["bins"]``)."""
    m0, m1, k_lo, k_hi = cams
    lanes = len(bounds) - 1
    # a lane's pages: its entries (at most its points × cameras) in full pages, plus at most one part-full page
    # per band and index span
    entries = np.diff(bounds) * (m1 - m0)
    part = np.minimum((k_hi - k_lo) * _lane_spans(bounds), entries)  # a part-full page has an entry
    page = ZPAGE
    while page > ZPAGE_MIN and int(part.sum()) * page > max(int(entries.sum()), 1 << 20):
        page //= 2
    per_lane = -(-entries // page) + part
    first = np.concatenate([[0], np.cumsum(per_lane)]).astype(np.int64)
    bins = _bin_arrays(scratch, int(first[-1]), page)
    arrays = [wp.array(a, device="cpu", copy=False) for a in bins]
    cursor = np.zeros((lanes, k_hi), np.int64)  # by band: where its next entry goes, and where its page ends
    page_end = np.zeros((lanes, k_hi), np.int64)
    next_page = first[:-1].copy().reshape(lanes, 1)  # each lane's next page

    def lane(t0: int, t1: int) -> None:
        for t in range(t0, t1):
            state = [wp.array(a[t], device="cpu", copy=False) for a in (cursor, page_end, next_page)]
            wp.launch(zband_kernel, dim=1, inputs=[points, *outs, *geometry, page, m0, m1, int(bounds[t]),
                                                   int(bounds[t + 1]), *state, *arrays[:3]],
                      outputs=[arrays[3]], device="cpu")

    on_pool((zband_kernel, vec), lane, range(lanes + 1), threads)
    page_band, fill = bins[0], bins[2]
    for t in range(lanes):  # each band's last page in a lane holds up to its cursor
        hit = np.nonzero(cursor[t, k_lo:])[0] + k_lo
        last = (cursor[t, hit] - 1) // page
        fill[last] = cursor[t, hit] - last * page
    taken = np.concatenate([np.arange(first[t], next_page[t, 0]) for t in range(lanes)])
    pages = taken[np.argsort(page_band[taken], kind="stable")]
    return pages, np.searchsorted(page_band[pages], np.arange(k_lo, k_hi + 1)), page


def _zresolve(binned, bands: tuple[int, int], per_band, band_pixels: np.ndarray, culled: np.ndarray, n: int,
              image: np.ndarray | None, threads: int, scratch: dict) -> None:
    """Resolve bands [k_lo, k_hi) from their bins (``binned``: :func:`_zbin`'s pages and band starts) with
    :func:`zresolve_kernel`: the bands in ranges of about equal entries, one a thread, each with its own key
    buffer."""
    pages, band_pages, page = binned
    k_lo, k_hi = bands
    _, page_span, fill, entry = scratch["bins"]
    entries = np.concatenate([[0], np.cumsum(fill[pages])])[band_pages]  # before each band's first page
    if entries[-1] == 0:
        return
    tasks = max(1, min(threads, k_hi - k_lo))
    cut = np.searchsorted(entries[:-1], np.linspace(0, entries[-1], tasks + 1)[1:-1], side="right")
    kb = np.maximum.accumulate(np.concatenate([[0], cut, [k_hi - k_lo]]).astype(np.int64))
    width = int(band_pixels[k_lo:k_hi].max())
    keys = scratch.get("keys")
    if keys is None or keys.shape[0] < tasks or keys.shape[1] < width:
        keys = scratch["keys"] = np.empty((max(tasks, threads), width), np.uint64)
    inputs = [wp.array(band_pages, device="cpu"), wp.array(pages, device="cpu"),
              *(wp.array(a, device="cpu", copy=False) for a in (fill, page_span, entry)), *per_band]
    out = [wp.uint64(culled.ctypes.data), wp.int64(culled.strides[0]), wp.int64(n),
           wp.uint64(0 if image is None else image.ctypes.data)]

    def resolve(t0: int, t1: int) -> None:
        for t in range(t0, t1):
            wp.launch(zresolve_kernel, dim=1, inputs=[k_lo, int(kb[t]), int(kb[t + 1]), *inputs, page,
                                                      wp.uint64(keys[t].ctypes.data), *out], device="cpu")

    on_pool(zresolve_kernel, resolve, range(tasks + 1), threads)


def _bin_arrays(scratch: dict, pages: int, page: int):
    """The binning's arrays for ``pages`` pages: each page's band, index span and fill (int32), and the entries
    (uint64, ``page`` a page); from ``scratch`` when they have room (else new ones, 1/8 larger, kept there for the
    next call; pages never written cost nothing)."""
    have = scratch.get("bins")
    if have is None or len(have[0]) < pages or len(have[3]) < pages * page:
        cap = pages + pages // 8
        have = scratch["bins"] = (np.empty(cap, np.int32), np.empty(cap, np.int32), np.empty(cap, np.int32),
                                  np.empty(cap * page, np.uint64))
    return have
