"""``wc.project``: project and cull points and directions through one or many cameras with Warp.

Pipeline: validate → prepare each camera in float64 (:class:`~warpcam.engine.kernels.CameraData`) →
launch one kernel over (camera × point) → optional z-buffer → optional compaction → results in the
caller's array kind. See README, "Engine".
"""

from __future__ import annotations

import ctypes
import itertools
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
import warp as wp

from ..geometry._checks import as_float_array, as_P, as_size
from ..geometry.bodies import Ellipsoid
from ..geometry.camera import Camera, OrthographicCamera
from ..geometry.decompose import AFFINE_RTOL, KRC_from_P
from . import compact as _compact
from . import kernels as _k
from . import zbuffer as _z
from .arrays import PointsIn, points_in, to_kind

#: Meaning of the bits of ``Projection.culled`` (a point is visible exactly when ``culled == 0``).
CULL_BITS = {
    "behind": 1,  # depth ≤ 0: behind the camera or on its principal plane (depth_from_P's sign)
    "outside": 2,  # outside the sensor (+ margin), or its image is at infinity
    "clipped": 4,  # depth outside [near, far] (points only; directions are never clipped)
    "body": 8,  # the line of sight enters the occluding body first (stars: the ray meets the body)
    "zbuffer": 16,  # another point is nearer in the same pixel (or as near with a lower index)
    "invalid": 32,  # NaN/inf coordinates or the all-zero homogeneous vector
}
CPU_BLOCK = 4096  # points per CPU task: one camera's data stays in registers over this run
MAX_SLICE = 1 << 28  # points per CPU launch (int32 indices)
GPU_BLOCK = 512  # threads per block of the table kernels (fewer blocks: fewer copies of the table)
GPU_CAMERA_BLOCK = 128  # threads per block of the one-camera kernel (H100: 0.094 ms against 0.104 at 64)
COMPACT_BLOCK = 256  # points per compaction thread

_initialised = False
_WARMED: set = set()  # CPU kernels (and point types) already loaded
_POOLS: dict[int, ThreadPoolExecutor] = {}


def _pool(threads: int) -> ThreadPoolExecutor:
    """One long-lived pool per thread count: Warp CPU launches release the GIL, so slices run in parallel."""
    if threads not in _POOLS:
        _POOLS[threads] = ThreadPoolExecutor(max_workers=threads, thread_name_prefix="warpcam")
    return _POOLS[threads]


def _init() -> None:
    global _initialised
    if not _initialised:
        wp.config.quiet = True
        wp.init()
        _initialised = True


def resolve_device(device: str | None, points_device: str | None = None) -> str:
    """'cpu' or 'cuda:N'. None: the points' device, else CUDA when present, else CPU."""
    _init()
    if device is None:
        if points_device is not None:
            return points_device
        return "cuda:0" if wp.get_cuda_device_count() > 0 else "cpu"
    if not isinstance(device, str):
        raise TypeError(f"device must be 'cpu', 'cuda', 'cuda:N' or None, got {device!r}")
    if device == "cpu":
        return "cpu"
    if device == "cuda" or device.startswith("cuda:"):
        if wp.get_cuda_device_count() == 0:
            raise ValueError(f"device {device!r} requested but no CUDA device is available")
        return "cuda:0" if device == "cuda" else str(wp.get_device(device))
    raise ValueError(f"device must be 'cpu', 'cuda', 'cuda:N' or None, got {device!r}")


# ---------------------------------------------------------------------------------------------------
# cameras


@dataclass(frozen=True)
class CameraSpec:
    """A camera as the engine sees it: K, R, C in float64, size, and whether it is affine."""

    K: np.ndarray
    R: np.ndarray
    C: np.ndarray
    width: int
    height: int
    affine: bool
    name: str | None = None


def camera_specs(cameras, image_size=None) -> list[CameraSpec]:
    """Normalise ``cameras``: a Camera or OrthographicCamera, a sequence of them, or a (3, 4) / (M, 3, 4)
    stack of finite P with ``image_size`` (W, H) or (M, 2)."""
    if isinstance(cameras, (Camera, OrthographicCamera)):
        cameras = [cameras]
    if isinstance(cameras, (list, tuple)) and all(isinstance(c, (Camera, OrthographicCamera)) for c in cameras):
        if image_size is not None:
            raise ValueError("image_size is only for stacks of P; Camera objects carry their own size")
        return [CameraSpec(c.K, c.R, c.C, c.width, c.height, isinstance(c, OrthographicCamera), c.name)
                for c in cameras]
    Ps = as_float_array("cameras", cameras)
    if Ps.ndim == 2:
        Ps = Ps[None]
    if Ps.ndim != 3 or Ps.shape[1:] != (3, 4):
        raise ValueError(f"cameras must be a Camera, a list of cameras, or P of shape (3, 4) or (M, 3, 4), "
                         f"got shape {Ps.shape}")
    if image_size is None:
        raise ValueError("a stack of P needs image_size=(width, height) or an (M, 2) array of sizes")
    sizes = np.asarray(image_size)
    if sizes.shape == (2,):
        sizes = np.broadcast_to(sizes, (len(Ps), 2))
    if sizes.shape != (len(Ps), 2):
        raise ValueError(f"image_size must be (width, height) or shape ({len(Ps)}, 2), got shape {sizes.shape}")
    specs = []
    for m, P in enumerate(Ps):
        P = as_P(f"cameras[{m}]", P)
        M = P[:, :3]
        if abs(np.linalg.det(M)) <= AFFINE_RTOL * np.linalg.norm(M, 2) ** 3:
            raise ValueError(f"cameras[{m}] is an affine P (M singular): a P at infinity does not say which "
                             "way the camera looks; pass an OrthographicCamera(K, R, C, width, height)")
        K, R, C = KRC_from_P(P)
        specs.append(CameraSpec(K, R, C, as_size("width", int(sizes[m, 0])),
                                as_size("height", int(sizes[m, 1])), False))
    return specs


def _per_camera(name: str, value, m: int, default: float) -> np.ndarray:
    if value is None:
        return np.full(m, default)
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(m, float(arr))
    if arr.shape != (m,):
        raise ValueError(f"{name} must be a number or one per camera ({m},), got shape {arr.shape}")
    if np.isnan(arr).any():
        raise ValueError(f"{name} must not be NaN")
    return arr


def camera_data(specs: list[CameraSpec], near, far, margin_px, body: Ellipsoid | None, body_tol) -> np.ndarray:
    """The kernels' camera table: an (M,) structured array of :data:`CAMERA_DTYPE` (host side, float64)."""
    m = len(specs)
    near = _per_camera("near", near, m, -np.inf)
    far = _per_camera("far", far, m, np.inf)
    margin = _per_camera("margin_px", margin_px, m, 0.0)
    if np.any(near > far):
        raise ValueError(f"near must not exceed far, got near={near}, far={far}")
    if np.any(margin < 0) or not np.all(np.isfinite(margin)):
        raise ValueError(f"margin_px must be finite and non-negative, got {margin}")
    if body is not None and not isinstance(body, Ellipsoid):
        raise TypeError(f"body must be a warpcam Ellipsoid (e.g. wc.WGS84, wc.MOON), got {type(body).__name__}")
    if body is not None:
        body_tol = 1e-7 * float(body.radii.max()) if body_tol is None else float(body_tol)
        if not body_tol >= 0:
            raise ValueError(f"body_tol must be non-negative, got {body_tol}")
    big = float(np.finfo(np.float32).max)
    t = np.zeros(m, dtype=CAMERA_DTYPE)
    if m == 0:
        return t
    K = np.stack([s.K for s in specs])
    C = np.stack([s.C for s in specs])
    t["R"] = np.stack([s.R for s in specs])
    t["C"] = C
    t["fx"], t["fy"], t["skew"], t["cx"], t["cy"] = K[:, 0, 0], K[:, 1, 1], K[:, 0, 1], K[:, 0, 2], K[:, 1, 2]
    t["affine"] = [int(s.affine) for s in specs]
    t["u_lo"], t["v_lo"] = -margin, -margin
    t["u_hi"] = [s.width for s in specs] + margin
    t["v_hi"] = [s.height for s in specs] + margin
    t["near"], t["far"] = np.clip(near, -big, big), np.clip(far, -big, big)
    if body is not None:
        c = (C - body.center) @ body.S.T
        t["has_body"] = 1
        t["body_c"] = c
        t["body_S"] = body.S
        t["body_cc1"] = np.einsum("ij,ij->i", c, c) - 1.0
        t["body_tol"] = body_tol
    return t


#: NumPy layout of :class:`~warpcam.engine.kernels.CameraData` (``wp.array(table, dtype=CameraData)`` takes it)
CAMERA_DTYPE = np.dtype(_k.CameraData.numpy_dtype())


def camera_rows(table: np.ndarray) -> np.ndarray:
    """(M, TABLE_FIELDS) float64 rows of a :func:`camera_data` table, fields in CameraData's order, for
    :data:`~warpcam.engine.kernels.project_table_kernels` (their shared-memory tile)."""
    m = len(table)
    cols = [np.asarray(table[name], np.float64).reshape(m, -1) for name in CAMERA_DTYPE.names]
    rows = np.hstack(cols)
    return np.hstack([rows, np.zeros((m, _k.TABLE_FIELDS - rows.shape[1]))])


def camera_struct(row: np.ndarray):
    """One row of a :func:`camera_data` table as a CameraData value (for kernels that take one camera by value:
    its fields then sit in the GPU's constant bank instead of registers). The row's bytes are copied into the
    struct's ctypes buffer, which is what a launch reads (the instance's Python attributes are not refreshed)."""
    cam = _k.CameraData()
    ctypes.memmove(ctypes.addressof(cam.__ctype__()), np.ascontiguousarray(row).ctypes.data, CAMERA_DTYPE.itemsize)
    return cam


# ---------------------------------------------------------------------------------------------------
# results


@dataclass
class Projection:
    """Dense result of :func:`project`, arrays in the caller's kind (NumPy, Warp, PyTorch, CuPy).

    Attributes
    ----------
    uv : (M, N, 2) float32
        Pixel coordinates (top-left corner origin, centres at +0.5). Finite everywhere; 0 where the
        image is at infinity or the input was invalid.
    depth : (M, N) float32
        Depth along the principal axis (world units); for directions (w = 0) the component of the
        direction along the axis (the geometry core's ``depth_from_P``); 0 for invalid input.
    culled : (M, N) uint8
        Why a point is hidden, bits :data:`CULL_BITS`; 0 means visible.
    depth_images : list of (H, W) float32 NumPy arrays, or None
        With ``zbuffer=True`` and ``return_depth_image=True``: the nearest depth per pixel, +inf where
        no point (or only directions) landed.
    """

    uv: object
    depth: object
    culled: object
    cameras: list[CameraSpec] = field(repr=False)
    depth_images: list | None = None

    @property
    def visible(self):
        """(M, N) bool: ``culled == 0``."""
        if isinstance(self.culled, wp.array):
            return wp.array(self.culled.numpy() == 0, device=self.culled.device) if self.culled.device.is_cpu \
                else _visible_device(self.culled)
        return self.culled == 0


def _visible_device(culled: wp.array) -> wp.array:
    out = wp.empty(culled.shape, dtype=wp.bool, device=culled.device)
    wp.launch(_compact.visible_kernel, dim=culled.shape, inputs=[culled], outputs=[out], device=culled.device)
    return out


@dataclass
class CompactProjection:
    """Visible points only, in ``np.nonzero(visible)`` order (camera-major, then point index).

    Attributes
    ----------
    camera_index : (K,) int32
    point_index : (K,) int64
    uv : (K, 2) float32
    depth : (K,) float32
    counts : (M,) int64 NumPy array
        Visible points per camera.
    offsets : (M + 1,) int64 NumPy array
        Camera m's points are ``[offsets[m], offsets[m + 1])``.
    """

    camera_index: object
    point_index: object
    uv: object
    depth: object
    counts: np.ndarray
    offsets: np.ndarray
    cameras: list[CameraSpec] = field(repr=False)
    depth_images: list | None = None


# ---------------------------------------------------------------------------------------------------
# the pipeline


def _wrap(a: np.ndarray, dtype=None) -> wp.array:
    """Zero-copy CPU Warp view of a NumPy array (strided views included)."""
    if dtype is None:
        return wp.array(a, device="cpu", copy=False)
    return wp.array(a, dtype=dtype, device="cpu", copy=False)


class _Buffers:
    """Where each chunk's points and outputs live on the launch device."""

    def __init__(self, pts: PointsIn, m: int, device: str):
        self.pts, self.m, self.device = pts, m, device
        self.on_device = pts.device_array is not None and device != "cpu"
        self.streamed = device != "cpu" and not self.on_device  # host data through a CUDA device
        if pts.device_array is not None and device == "cpu":
            pts.host = pts.device_array.numpy().reshape(pts.n, pts.width)
        if device == "cpu":
            pts.host = np.ascontiguousarray(pts.host)  # the CPU kernel reads (N, width) rows through a pointer
        n = pts.n
        if self.on_device:
            self.uv = wp.empty((m, n), dtype=wp.vec2, device=device)
            self.depth = wp.empty((m, n), dtype=wp.float32, device=device)
            self.culled = wp.empty((m, n), dtype=wp.uint8, device=device)
        else:
            self.uv = np.empty((m, n, 2), np.float32)
            self.depth = np.empty((m, n), np.float32)
            self.culled = np.empty((m, n), np.uint8)

    def reuse(self, out: Projection) -> None:
        """Write into a previous result's host arrays (saves allocating and first-touching fresh memory)."""
        if not isinstance(out, Projection):
            raise TypeError(f"out must be a Projection from an earlier call, got {type(out).__name__}")
        arrays = (out.uv, out.depth, out.culled)
        want = ((self.m, self.pts.n, 2), (self.m, self.pts.n), (self.m, self.pts.n))
        dtypes = (np.float32, np.float32, np.uint8)
        ok = all(isinstance(a, np.ndarray) and a.shape == w and a.dtype == t and a.flags.c_contiguous
                 and a.flags.writeable for a, w, t in zip(arrays, want, dtypes, strict=True))
        if self.on_device or not ok:
            raise ValueError("out must be a Projection of host NumPy arrays with this call's shapes "
                             f"(M, N) = ({self.m}, {self.pts.n})")
        self.uv, self.depth, self.culled = arrays

    def points(self, s: int, e: int) -> wp.array:
        if self.on_device:
            return self.pts.device_array[s:e]
        host = self.pts.host[s:e]
        if self.streamed:
            return wp.array(host, dtype=self.pts.vec, device=self.device)
        return _wrap(host, self.pts.vec)

    def outputs(self, s: int, e: int, upload: bool = False) -> tuple[wp.array, wp.array, wp.array]:
        if self.on_device:
            return self.uv[:, s:e], self.depth[:, s:e], self.culled[:, s:e]
        views = (self.uv[:, s:e], self.depth[:, s:e], self.culled[:, s:e])
        if not self.streamed:
            return _wrap(views[0], wp.vec2), _wrap(views[1]), _wrap(views[2])
        if upload:
            return (wp.array(np.ascontiguousarray(views[0]), dtype=wp.vec2, device=self.device),
                    wp.array(np.ascontiguousarray(views[1]), device=self.device),
                    wp.array(np.ascontiguousarray(views[2]), device=self.device))
        return (wp.empty((self.m, e - s), dtype=wp.vec2, device=self.device),
                wp.empty((self.m, e - s), dtype=wp.float32, device=self.device),
                wp.empty((self.m, e - s), dtype=wp.uint8, device=self.device))

    def download(self, s: int, e: int, outs, which=(0, 1, 2)) -> None:
        if self.streamed:
            dests = (self.uv, self.depth, self.culled)
            for j in which:
                dests[j][:, s:e] = outs[j].numpy().reshape(dests[j][:, s:e].shape)


def _chunks(n: int, chunk: int):
    return [(s, min(s + chunk, n)) for s in range(0, n, chunk)] or [(0, 0)]


def _progress(items, enabled: bool, desc: str):
    if not enabled:
        return items
    from tqdm.auto import tqdm

    return tqdm(items, desc=desc, unit="chunk")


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
        Return a :class:`CompactProjection` with the visible points only.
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
    stream = _caller_stream(points, pts.kind, dev)
    if stream is not None:  # work on the caller's framework stream: ordered with its producers and consumers
        with wp.ScopedStream(stream):
            return _project(pts, specs, dev, near, far, margin_px, body, body_tol, zbuffer, return_depth_image,
                            compact, chunk_size, threads, progress, out)
    return _project(pts, specs, dev, near, far, margin_px, body, body_tol, zbuffer, return_depth_image,
                    compact, chunk_size, threads, progress, out)


def _caller_stream(points, kind: str, dev: str):
    """The current PyTorch or CuPy stream of a device input, as a Warp stream (None otherwise)."""
    if dev == "cpu" or kind not in ("torch", "cupy"):
        return None
    if kind == "torch":
        import torch

        if points.device.type != "cuda":
            return None
        return wp.stream_from_torch(torch.cuda.current_stream(points.device))
    import cupy

    return wp.Stream(dev, cuda_stream=cupy.cuda.get_current_stream().ptr)


def _project(pts, specs, dev, near, far, margin_px, body, body_tol, zbuffer, return_depth_image, compact,
             chunk_size, threads, progress, out):
    if not isinstance(zbuffer, bool) or not isinstance(compact, bool):
        raise TypeError("zbuffer and compact must be bool")
    if return_depth_image and not zbuffer:
        raise ValueError("return_depth_image needs zbuffer=True")
    cams_host = camera_data(specs, near, far, margin_px, body, body_tol)
    m, n = len(specs), pts.n
    threads = (os.cpu_count() or 1) if threads is None else int(threads)
    if threads < 1:
        raise ValueError(f"threads must be at least 1, got {threads}")
    if chunk_size is None:
        chunk = max(1 << 16, (1 << 30) // (13 * max(m, 1) + 32)) if dev != "cpu" else max(n, 1)
        if progress and dev == "cpu":
            chunk = 1 << 22
    else:
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, (int, np.integer)) or chunk_size < 1:
            raise ValueError(f"chunk_size must be a positive integer, got {chunk_size!r}")
        chunk = int(chunk_size)
    buf = _Buffers(pts, m, dev)
    if out is not None:
        if compact:
            raise ValueError("out is for dense results; compact=True allocates its own")
        buf.reuse(out)
    chunks = _chunks(n, chunk)
    cams = _device_cameras(cams_host, dev) if m else None

    if m and n:
        pool = _pool(threads) if dev == "cpu" and threads > 1 else None
        for s, e in _progress(chunks, progress, "project"):
            _project_chunk(buf, cams, s, e, dev, pool, threads)

    depth_images = None
    if zbuffer and m and n:
        depth_images = _zbuffer(buf, specs, chunks, dev, return_depth_image, progress, threads)
    elif zbuffer and return_depth_image:
        depth_images = [np.full((s.height, s.width), np.inf, np.float32) for s in specs]

    if compact:
        return _compact_result(buf, specs, chunks, dev, pts.kind, depth_images, threads)
    uv, depth, culled = buf.uv, buf.depth, buf.culled
    if isinstance(uv, wp.array):
        uv = wp.array(ptr=uv.ptr, dtype=wp.float32, shape=(m, n, 2), device=dev) if m * n else \
            wp.empty((m, n, 2), dtype=wp.float32, device=dev)
        uv._ref = buf.uv
    return Projection(to_kind(uv, pts.kind), to_kind(depth, pts.kind), to_kind(culled, pts.kind), specs,
                      depth_images)


def _project_chunk(buf: _Buffers, cams, s: int, e: int, dev: str, pool, threads: int) -> None:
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

        k = min(2 * threads, max(1, (e - s) // CPU_BLOCK)) if pool is not None else 1
        k = max(k, -(-(e - s) // MAX_SLICE))  # at most 2^28 points a launch: the kernel's int32 indices stay in range
        bounds = [int(b) for b in np.linspace(s, e, k + 1).astype(np.int64)]
        if pool is None:
            for a, b in itertools.pairwise(bounds):
                run(a, b)
            return
        if kernel not in _WARMED:
            # Warp resolves and loads a kernel on its first launch, and concurrent first loads race inside
            # Warp 1.19: launch one point here first (its result is rewritten below)
            run(s, s + 1)
            _WARMED.add(kernel)
        list(pool.map(run, bounds[:-1], bounds[1:]))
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


def _device_cameras(table: np.ndarray, dev: str):
    """The cameras as the launch device's kernel takes them. CPU: the table as a Warp array. CUDA, one camera:
    a CameraData value (kernel parameters live in the constant bank: 32 registers, full occupancy). CUDA, M
    cameras: [(m0, m1, rows, has_body)] groups of up to TABLE_CAMERAS float64 rows, uploaded once, that
    project_table_kernels stage in shared memory."""
    if dev == "cpu":  # a zero-copy view (wp.array(table, dtype=...) converts field by field: ~80 us a call)
        cams = wp.array(ptr=table.ctypes.data, dtype=_k.CameraData, shape=(len(table),), device="cpu")
        cams._ref = table
        return cams
    if len(table) == 1:
        return camera_struct(table[0])
    rows = camera_rows(table)
    g = _k.TABLE_CAMERAS
    return [(m0, min(m0 + g, len(rows)), wp.array(rows[m0:m0 + g], dtype=wp.float64, device=dev),
             bool(table["has_body"][m0:m0 + g].any())) for m0 in range(0, len(rows), g)]


def _zbuffer(buf: _Buffers, specs, chunks, dev, return_depth_image, progress, threads: int = 1):
    widths = np.array([s.width for s in specs], np.int32)
    heights = np.array([s.height for s in specs], np.int32)
    offsets = np.concatenate([[0], np.cumsum(widths.astype(np.int64) * heights)]).astype(np.int64)
    w_a, h_a = wp.array(widths, device=dev), wp.array(heights, device=dev)
    off_a = wp.array(offsets[:-1], device=dev)
    zdepth = wp.full(int(offsets[-1]), float(np.finfo(np.float32).max), dtype=wp.float32, device=dev)
    zidx = wp.full(int(offsets[-1]), _z.NO_POINT_INDEX, dtype=wp.int64, device=dev)
    m = len(specs)
    if dev == "cpu":
        _zbuffer_cpu(buf, chunks, (w_a, h_a, off_a), int(heights.max()), zdepth, zidx, threads, progress)
    else:
        for s, e in _progress(chunks, progress, "z-buffer depth"):
            uv, depth, culled = buf.outputs(s, e, upload=True)
            wp.launch(_z.zmin_kernel, dim=(m, e - s), inputs=[buf.points(s, e), uv, depth, culled, w_a, h_a, off_a],
                      outputs=[zdepth], device=dev)
        for s, e in _progress(chunks, progress, "z-buffer index"):
            uv, depth, culled = buf.outputs(s, e, upload=True)
            wp.launch(_z.zindex_kernel, dim=(m, e - s),
                      inputs=[buf.points(s, e), uv, depth, culled, w_a, h_a, off_a, zdepth, wp.int64(s)],
                      outputs=[zidx], device=dev)
        for s, e in _progress(chunks, progress, "z-buffer cull"):
            outs = buf.outputs(s, e, upload=True)
            wp.launch(_z.zcull_kernel, dim=(m, e - s), inputs=[outs[0], w_a, h_a, off_a, zidx, wp.int64(s)],
                      outputs=[outs[2]], device=dev)
            buf.download(s, e, outs, which=(2,))
    if not return_depth_image:
        return None
    flat = zdepth.numpy()
    flat = np.where(flat >= np.finfo(np.float32).max, np.float32(np.inf), flat)
    return [flat[offsets[i]:offsets[i + 1]].reshape(specs[i].height, specs[i].width) for i in range(m)]


def _zbuffer_cpu(buf: _Buffers, chunks, sizes, max_height: int, zdepth, zidx, threads: int, progress) -> None:
    """The CPU z-buffer (see zbuffer.py): the ordered first-nearest pass over bands of image rows, one band per
    pool thread, then the cull pass over disjoint point slices."""
    m = buf.m
    bands = np.linspace(0, max_height, max(1, threads) + 1).astype(int)
    for s, e in _progress(chunks, progress, "z-buffer depth"):
        uv, depth, culled = buf.outputs(s, e)
        points = buf.points(s, e)

        def first(lo: int, hi: int, uv=uv, depth=depth, culled=culled, points=points, s=s, n=e - s) -> None:
            wp.launch(_z.zfirst_kernel, dim=(m, n), inputs=[points, uv, depth, culled, *sizes, int(lo), int(hi),
                                                            wp.int64(s)], outputs=[zdepth, zidx], device="cpu")

        # one point, no rows: resolves this point type's overload and loads it, writes nothing
        _warm((_z.zfirst_kernel, buf.pts.vec), lambda first=first: first(0, 0, n=1))
        _on_pool(first, bands, threads)
    for s, e in _progress(chunks, progress, "z-buffer cull"):
        def cull(a: int, b: int) -> None:
            uv, _, culled = buf.outputs(int(a), int(b))
            wp.launch(_z.zcull_kernel, dim=(m, int(b - a)), inputs=[uv, *sizes, zidx, wp.int64(a)], outputs=[culled],
                      device="cpu")

        _warm(_z.zcull_kernel, lambda s=s, cull=cull: cull(s, s + 1))  # idempotent: the slice runs it again
        _on_pool(cull, np.linspace(s, e, max(1, threads) + 1).astype(int), threads)


def _warm(key, launch) -> None:
    """Warp resolves a generic kernel's overload and loads its module on the first launch, and concurrent first
    launches race inside Warp 1.19: the first launch of each CPU kernel (and point type) that the pool runs
    happens here, once."""
    if key not in _WARMED:
        launch()
        _WARMED.add(key)


def _on_pool(fn, bounds, threads: int) -> None:
    """fn(bounds[k], bounds[k + 1]) for every k: on the thread pool, or here with one thread."""
    pairs = list(itertools.pairwise(int(b) for b in bounds))
    if threads < 2 or len(pairs) < 2:
        for a, b in pairs:
            fn(a, b)
        return
    list(_pool(threads).map(fn, *zip(*pairs, strict=True)))


def _launch_blocks(kernel, m: int, nb: int, dev: str, threads: int, before: list, after: list, outputs: list) -> None:
    """Launch a (M, blocks) kernel whose inputs are ``[*before, b0, *after]``; on CPU, disjoint block ranges
    run on the thread pool (the kernels write only their own blocks' outputs, so no atomics are needed)."""
    def run(b0: int, b1: int) -> None:
        wp.launch(kernel, dim=(m, b1 - b0), inputs=[*before, int(b0), *after], outputs=outputs, device=dev)

    if dev != "cpu" or threads < 2 or nb < 2 * threads:
        run(0, nb)
        return
    bounds = np.linspace(0, nb, threads + 1).astype(int)

    run(bounds[0], bounds[1])  # loads the module here first (see _project_chunk)
    list(_pool(threads).map(run, bounds[1:-1], bounds[2:]))


def _compact_result(buf: _Buffers, specs, chunks, dev, kind, depth_images, threads) -> CompactProjection:
    m = len(specs)
    parts = []  # per chunk: (counts per camera (M,), arrays)
    for s, e in chunks if m else []:
        if e == s:
            continue
        uv, depth, culled = buf.outputs(s, e, upload=True)
        nb = (e - s + COMPACT_BLOCK - 1) // COMPACT_BLOCK
        counts = wp.empty(m * nb, dtype=wp.int64, device=dev)
        _launch_blocks(_compact.count_kernel, m, nb, dev, threads, [culled, COMPACT_BLOCK], [], [counts])
        offs = wp.empty_like(counts)
        wp.utils.array_scan(counts, offs, inclusive=False)
        tail = np.concatenate([offs[-1:].numpy(), counts[-1:].numpy()])  # the one host sync: output size
        total = int(tail.sum())
        cam_i = wp.empty(total, dtype=wp.int32, device=dev)
        pt_i = wp.empty(total, dtype=wp.int64, device=dev)
        o_uv = wp.empty(total, dtype=wp.vec2, device=dev)
        o_d = wp.empty(total, dtype=wp.float32, device=dev)
        _launch_blocks(_compact.write_kernel, m, nb, dev, threads, [uv, depth, culled, COMPACT_BLOCK],
                       [offs, wp.int64(s)], [cam_i, pt_i, o_uv, o_d])
        per_cam = offs.numpy()[::nb] if total else np.zeros(m, np.int64)
        per_cam = np.diff(np.append(per_cam, total))
        parts.append((per_cam, (cam_i, pt_i, o_uv, o_d)))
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
    return CompactProjection(*(to_kind(a, kind) for a in arrays), counts, offsets, specs, depth_images)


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
