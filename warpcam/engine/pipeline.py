"""``wc.project``: project and cull points and directions through one or many cameras with Warp.

Steps: validate the call into a :class:`ProjectRequest` → each camera as :class:`~warpcam.engine.cameras.CameraData`
(prepared in float64) → the projection kernel over (camera × point), chunk by chunk (:mod:`.launch`) → optional
z-buffer (:mod:`.zbuffer`) → optional compaction (:mod:`.compact`; without the z-buffer it projects in a count
and a write pass and never holds the dense result) → results in the caller's array kind (:mod:`.results`).
:class:`~warpcam.engine.projector.Projector` keeps the validated cameras for repeated calls. See README, "Engine".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from ..geometry.bodies import Ellipsoid
from ..resources import check_memory
from .arrays import PointsIn, points_in, to_kind
from .buffers import Buffers, chunk_points, host_points, progress_over
from .cameras import CameraSpec, camera_data, camera_specs, device_cameras
from .compact import compact_project, compact_visible
from .device import caller_stream, resolve_device
from .launch import project_chunk
from .pool import call_threads
from .results import CompactProjection, Projection
from .zbands import ZBAND_SHIFT
from .zbuffer import zbuffer_cull

#: below this many bytes of outputs the memory estimate (a read of /proc/meminfo) is skipped
CHECK_MEMORY_ABOVE = 1 << 28


@dataclass(slots=True)
class ProjectRequest:
    """One call of :func:`project`, validated: what to project, through which cameras, where and how (not frozen:
    a frozen dataclass's ``__init__`` costs 2 µs more, a tenth of a small call)."""

    points: PointsIn
    cameras: list[CameraSpec]
    table: np.ndarray  # the kernels' camera table (camera_data): (M,) of CAMERA_DTYPE
    device: str  # "cpu" or "cuda:N"
    zbuffer: bool
    return_depth_image: bool
    compact: bool
    chunk: int  # points per chunk
    threads: int  # CPU threads
    progress: bool
    out: Projection | CompactProjection | None  # an earlier result to write into
    cams: object = None  # device_cameras(table, device), when the caller keeps them (Projector)


def check_flags(zbuffer, return_depth_image, compact, out) -> None:
    """Validate the result options of a call (the same for :func:`project` and a Projector)."""
    if not isinstance(zbuffer, bool) or not isinstance(compact, bool):
        raise TypeError("zbuffer and compact must be bool")
    if return_depth_image and not zbuffer:
        raise ValueError("return_depth_image needs zbuffer=True")
    if out is not None:
        want = CompactProjection if compact else Projection
        if not isinstance(out, want):
            raise TypeError(f"out must be a {want.__name__} from an earlier call with compact={compact}, "
                            f"got {type(out).__name__}")


def project(
    points,
    cameras,
    *,
    image_size=None,
    device: str | None = None,
    near=None,
    far=None,
    margin_px=0.0,
    body: Ellipsoid | None = None,
    body_tol: float | None = None,
    zbuffer: bool = False,
    return_depth_image: bool = False,
    compact: bool = False,
    chunk_size: int | None = None,
    threads: int | None = None,
    progress: bool = False,
    out: Projection | CompactProjection | None = None,
) -> Projection | CompactProjection:
    """Project and cull points (w = 1) and directions (w = 0) through one or many cameras.

    Parameters
    ----------
    points : (N, 3) or (N, 4) array, float32 or float64
        NumPy, Warp, PyTorch or CuPy. (N, 3) are Euclidean points; (N, 4) homogeneous, w = 0 for
        directions at infinity (unit vectors to stars). Device arrays stay on their device.
    cameras : Camera, OrthographicCamera, a list of them, or (3, 4) / (M, 3, 4) finite P
        A stack of P needs ``image_size``. All cameras run in one launch over (camera × point).
    image_size : (2,) or (M, 2), optional
        (width, height) in pixels for a stack of P.
    device : {"cpu", "cuda", "cuda:N", None}
        None: the points' device, else CUDA when present, else CPU. On CPU every core is used (disjoint
        point slices on a thread pool: one Warp CPU launch runs on one thread).
    near, far : float or (M,), optional
        Depth range in world units; points outside get the "clipped" bit (directions never do).
    margin_px : float or (M,)
        Points up to this far outside the sensor still count as inside.
    body : Ellipsoid, optional
        Occluding body (``wc.WGS84``, ``wc.MOON``, ``Ellipsoid.sphere``): points and stars whose line of
        sight enters it first get the "body" bit.
    body_tol : float, optional
        World-unit slack for points on the body's surface (default 1e-7 × its largest radius).
    zbuffer : bool
        Keep only the nearest visible point per camera and pixel (ties: lower point index). The CPU z-buffer
        takes at most 2**30 points a call.
    return_depth_image : bool
        With ``zbuffer``: also return each camera's (H, W) depth image.
    compact : bool
        Return a :class:`CompactProjection` with the visible points only (``.to_dataframe()``: pandas). Without
        the z-buffer the dense (M, N) result is never held: a count pass projects the points and counts the
        visible ones per camera and block of points, a write pass projects them again and writes the visible
        ones at their offsets (memory: the visible points plus one count per camera and block). With the z-buffer
        the dense result is needed (each pixel's nearest point) and compacted afterwards.
    chunk_size : int, optional
        Points per chunk: host data larger than device memory streams through a CUDA device in chunks
        (default: as many as fit in ~1 GiB of outputs; points already on the device: all of them, one launch).
    threads : int, optional
        CPU threads (default: one for calls below :data:`~warpcam.engine.pool.SMALL_CALL` camera × points, half
        that with compaction or the z-buffer, where handing slices to a pool costs more than it saves; all cores
        above).
    progress : bool
        Show a progress bar over chunks.
    out : Projection or CompactProjection, optional
        An earlier result of the same kind (dense with the same (M, N) on the same device; or compact, whose
        arrays are reused when they have room for this call's visible points): its arrays are overwritten
        instead of allocating new ones (for loops over frames; fresh memory costs a page fault per 4 KiB). Its
        z-buffer scratch (CUDA pixel buffers, CPU binning arrays) is reused too. The earlier result's arrays then
        hold this call's values.

    Returns
    -------
    Projection or CompactProjection
    """
    pts = points_in(points)
    specs = camera_specs(cameras, image_size)
    dev = resolve_device(device, pts.device)
    check_flags(zbuffer, return_depth_image, compact, out)
    table = camera_data(specs, near, far, margin_px, body, body_tol)
    if compact and out is None and pts.kind == "numpy":  # spatial culling where it pays: warpcam.index.auto
        from ..index.auto import auto_project

        indexed = auto_project(pts.host, cameras, image_size=image_size, near=near, far=far, margin_px=margin_px,
                               body=body, body_tol=body_tol, zbuffer=zbuffer, return_depth_image=return_depth_image,
                               device=dev, threads=threads)
        if indexed is not None:
            return indexed
    request = ProjectRequest(
        points=pts, cameras=specs, table=table, device=dev, zbuffer=zbuffer,
        return_depth_image=bool(return_depth_image), compact=compact,
        threads=call_threads(threads, len(specs) * pts.n, dev, compact or zbuffer),
        chunk=chunk_points(chunk_size, len(specs), pts.n, dev, progress, pts.device_array is not None),
        progress=progress, out=out)
    return run_on_stream(points, request)


def run_on_stream(points, request: ProjectRequest) -> Projection | CompactProjection:
    """:func:`run`, on the caller's framework stream for PyTorch and CuPy device inputs (ordered with its
    producers and consumers)."""
    stream = caller_stream(points, request.points.kind, request.device)
    if stream is not None:
        with wp.ScopedStream(stream):
            return run(request)
    return run(request)


#: points per device launch of compaction on device-resident points (int32 point indices inside the kernels)
DEVICE_COMPACT_POINTS = (1 << 31) - (1 << 16)


def run(request: ProjectRequest) -> Projection | CompactProjection:
    """Carry out a validated call: allocate, project chunk by chunk, z-buffer, compact, hand back."""
    m, n, dev = len(request.cameras), request.points.n, request.device
    kind = request.points.kind
    out = request.out
    if request.compact and not request.zbuffer:  # never the dense result: count pass, scan, write pass
        host_points(request.points, dev)
        streamed = dev != "cpu" and request.points.device_array is None
        # device-resident points need no chunks here (no dense outputs): one count pass, one scan, one write pass
        chunk = request.chunk if dev == "cpu" or streamed else max(request.chunk, min(n, DEVICE_COMPACT_POINTS))
        chunks = Buffers.chunk_ranges(n, chunk)
        arrays, counts, offsets, storage = compact_project(request.points, request.table, dev, chunks,
                                                           request.threads, streamed,
                                                           None if out is None else out._storage)
        return CompactProjection(*(to_kind(a, kind) for a in arrays), counts, offsets, request.cameras, None,
                                 storage)
    # dense (M, N) outputs, 13 bytes per camera and point, and the z-buffer's memory: on CUDA 12 bytes per pixel,
    # on the CPU 8 bytes per camera and point on the sensor at most and 16 bytes a band per thread (a band's
    # cursors, zbands.py), plus 4 bytes per pixel for depth images: refused with a message
    need = 13.0 * m * n * (out is None or request.compact)
    pixels = sum(float(s.width) * s.height for s in request.cameras)
    if request.zbuffer and dev != "cpu":
        need += 12.0 * pixels
    elif request.zbuffer:
        bands = pixels / 2.0**ZBAND_SHIFT + m
        need += 8.0 * m * n + 16.0 * (request.threads + 1) * bands + 4.0 * pixels * request.return_depth_image
    if need > CHECK_MEMORY_ABOVE:
        check_memory(need, f"projecting {n} points through {m} camera(s)", "pass fewer points or cameras per "
                     "call, use compact=True without the z-buffer, or use smaller images for the z-buffer")
    dense_out = out if isinstance(out, Projection) else None
    buf = Buffers(request.points, m, dev, request.chunk, dense_out)
    cams = request.cams if request.cams is not None else device_cameras(request.table, dev) if m else None
    if m and n:
        for s, e in progress_over(buf.chunks, request.progress, "project"):
            project_chunk(buf, cams, s, e, request.threads)

    depth_images, zbuffers = None, None
    if request.zbuffer and m and n:
        depth_images, zbuffers = zbuffer_cull(buf, request.cameras, request.return_depth_image, request.progress,
                                              request.threads, None if out is None else out._zbuffers)
    elif request.zbuffer and request.return_depth_image:
        depth_images = [np.full((s.height, s.width), np.inf, np.float32) for s in request.cameras]

    if request.compact:
        arrays, counts, offsets = compact_visible(buf, request.threads)
        return CompactProjection(*(to_kind(a, kind) for a in arrays), counts, offsets, request.cameras, depth_images,
                                 None, zbuffers)
    uv, depth, culled = buf.uv, buf.depth, buf.culled
    if buf.tensors is not None:  # PyTorch's own tensors, which the Warp outputs view
        return Projection(*buf.tensors, request.cameras, depth_images, (uv, depth, culled), zbuffers)
    if isinstance(uv, wp.array):
        uv = wp.array(ptr=uv.ptr, dtype=wp.float32, shape=(m, n, 2), device=dev) if m * n else \
            wp.empty((m, n, 2), dtype=wp.float32, device=dev)
        uv._ref = buf.uv
    return Projection(to_kind(uv, kind), to_kind(depth, kind), to_kind(culled, kind), request.cameras,
                      depth_images, (buf.uv, buf.depth, buf.culled), zbuffers)
