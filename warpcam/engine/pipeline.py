"""``wc.project``: project and cull points and directions through one or many cameras with Warp.

Steps: validate the call into a :class:`ProjectRequest` → each camera as :class:`~warpcam.engine.cameras.CameraData`
(prepared in float64) → the projection kernel over (camera × point), chunk by chunk (:mod:`.launch`) → optional
z-buffer (:mod:`.zbuffer`) → optional compaction (:mod:`.compact`) → results in the caller's array kind
(:mod:`.results`). See README, "Engine".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from ..geometry.bodies import Ellipsoid
from ..resources import check_memory
from .arrays import PointsIn, points_in, to_kind
from .buffers import Buffers, chunk_points, progress_over
from .cameras import CameraSpec, camera_data, camera_specs, device_cameras
from .compact import compact_visible
from .device import caller_stream, resolve_device
from .launch import project_chunk
from .pool import cpu_threads
from .results import CompactProjection, Projection
from .zbuffer import zbuffer_cull


@dataclass(frozen=True)
class ProjectRequest:
    """One call of :func:`project`, validated: what to project, through which cameras, where and how."""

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
    out: Projection | None  # an earlier dense result to write into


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
    out: Projection | None = None,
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
        Keep only the nearest visible point per camera and pixel (ties: lower point index).
    return_depth_image : bool
        With ``zbuffer``: also return each camera's (H, W) depth image.
    compact : bool
        Return a :class:`CompactProjection` with the visible points only (``.to_dataframe()``: pandas).
    chunk_size : int, optional
        Points per chunk: host data larger than device memory streams through a CUDA device in chunks
        (default: as many as fit in ~1 GiB of outputs).
    threads : int, optional
        CPU threads (default: all cores).
    progress : bool
        Show a progress bar over chunks.
    out : Projection, optional
        An earlier dense CPU result with the same (M, N): its arrays are overwritten instead of
        allocating new ones (for loops over frames; fresh memory costs a page fault per 4 KiB).

    Returns
    -------
    Projection or CompactProjection
    """
    pts = points_in(points)
    specs = camera_specs(cameras, image_size)
    dev = resolve_device(device, pts.device)
    if not isinstance(zbuffer, bool) or not isinstance(compact, bool):
        raise TypeError("zbuffer and compact must be bool")
    if return_depth_image and not zbuffer:
        raise ValueError("return_depth_image needs zbuffer=True")
    if out is not None and compact:
        raise ValueError("out is for dense results; compact=True allocates its own")
    request = ProjectRequest(
        points=pts, cameras=specs, table=camera_data(specs, near, far, margin_px, body, body_tol), device=dev,
        zbuffer=zbuffer, return_depth_image=bool(return_depth_image), compact=compact,
        threads=cpu_threads(threads), chunk=chunk_points(chunk_size, len(specs), pts.n, dev, progress),
        progress=progress, out=out)
    stream = caller_stream(points, pts.kind, dev)
    if stream is not None:  # work on the caller's framework stream: ordered with its producers and consumers
        with wp.ScopedStream(stream):
            return run(request)
    return run(request)


def run(request: ProjectRequest) -> Projection | CompactProjection:
    """Carry out a validated call: allocate, project chunk by chunk, z-buffer, compact, hand back."""
    m, n, dev = len(request.cameras), request.points.n, request.device
    # dense (M, N) outputs, 13 bytes per camera and point, and z-buffers, 12 bytes per pixel: refused with a message
    check_memory(13.0 * m * n + 12.0 * request.zbuffer * sum(float(s.width) * s.height for s in request.cameras),
                 f"projecting {n} points through {m} camera(s)", "pass fewer points or cameras per call, or use "
                 "smaller images for the z-buffer")
    buf = Buffers(request.points, m, dev, request.chunk)
    if request.out is not None:
        buf.reuse(request.out)
    cams = device_cameras(request.table, dev) if m else None
    if m and n:
        for s, e in progress_over(buf.chunks, request.progress, "project"):
            project_chunk(buf, cams, s, e, request.threads)

    depth_images = None
    if request.zbuffer and m and n:
        depth_images = zbuffer_cull(buf, request.cameras, request.return_depth_image, request.progress,
                                    request.threads)
    elif request.zbuffer and request.return_depth_image:
        depth_images = [np.full((s.height, s.width), np.inf, np.float32) for s in request.cameras]

    kind = request.points.kind
    if request.compact:
        arrays, counts, offsets = compact_visible(buf, request.threads)
        return CompactProjection(*(to_kind(a, kind) for a in arrays), counts, offsets, request.cameras, depth_images)
    uv, depth, culled = buf.uv, buf.depth, buf.culled
    if isinstance(uv, wp.array):
        uv = wp.array(ptr=uv.ptr, dtype=wp.float32, shape=(m, n, 2), device=dev) if m * n else \
            wp.empty((m, n, 2), dtype=wp.float32, device=dev)
        uv._ref = buf.uv
    return Projection(to_kind(uv, kind), to_kind(depth, kind), to_kind(culled, kind), request.cameras,
                      depth_images)
