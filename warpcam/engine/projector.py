"""``wc.Projector``: the cameras of :func:`~warpcam.engine.pipeline.project` validated once, for repeated calls.

A tracking loop, a per-frame handler or an optimiser projects new points through the same cameras many times;
for 10³ points one plain call spends most of its time on Python-side work that does not change between calls
(validating the cameras, filling the camera table, packing the launch). A :class:`Projector` does that once: it
holds the camera table, the cameras as the device's kernels take them, recorded CPU launches (``wp.launch(...,
record_cmd=True)``, replayed with new pointers) and, with ``reuse_outputs=True``, the output arrays and the
recorded CUDA launches of the last dense call on device points.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..geometry.bodies import Ellipsoid
from .arrays import data_ptr, points_in
from .blocks import project_block_kernels
from .buffers import chunk_points, host_outputs, host_outputs_fit
from .cameras import camera_data, camera_specs, device_cameras
from .device import caller_stream, cupy_stream_handle, resolve_device, torch_stream, torch_stream_handle
from .launch import DirectLaunch, GraphLaunch, WarpLaunch, cpu_launches, project_cpu
from .pipeline import ProjectRequest, check_flags, run_on_stream
from .pool import call_threads, cpu_threads
from .results import CompactProjection, Projection


class Projector:
    """Cameras prepared once for many :func:`warpcam.project` calls with the same cameras and options.

    ``Projector(cameras, ...)(points)`` returns what ``wc.project(points, cameras, ...)`` returns, bit for bit.

    Parameters
    ----------
    cameras : Camera, OrthographicCamera, a list of them, or (3, 4) / (M, 3, 4) finite P
        As for :func:`warpcam.project` (a stack of P needs ``image_size``).
    image_size, near, far, margin_px, body, body_tol
        As for :func:`warpcam.project`; fixed for this projector.
    device : {"cpu", "cuda", "cuda:N", None}
        Where the cameras are prepared (None: CUDA when present, else CPU). Points of another device are
        refused.
    threads : int, optional
        CPU threads (default as for :func:`warpcam.project`: one below ``SMALL_CALL`` camera × points).
    reuse_outputs : bool
        Write every dense call into the same output arrays (allocated on the first call, again when N
        changes): no allocation per call, but each call's result is overwritten by the next one. Compact
        calls reuse their arrays in the same way while the visible count fits. On CUDA, a dense call on the
        same device tensor as the previous dense call (same pointer, shape and dtype; values may have changed
        in place) replays the recorded launches and returns the same result object.

    Examples
    --------
    >>> proj = wc.Projector(cam, device="cpu")          # doctest: +SKIP
    >>> for X in frames:                                # doctest: +SKIP
    ...     uv = proj(X).uv[0]
    """

    def __init__(self, cameras, image_size=None, *, device: str | None = None, near=None, far=None, margin_px=0.0,
                 body: Ellipsoid | None = None, body_tol: float | None = None, threads: int | None = None,
                 reuse_outputs: bool = False):
        self.cameras = camera_specs(cameras, image_size)
        self.device = resolve_device(device)
        self.table = camera_data(self.cameras, near, far, margin_px, body, body_tol)
        if threads is not None:
            cpu_threads(threads)  # validated now
        if not isinstance(reuse_outputs, bool):
            raise TypeError(f"reuse_outputs must be bool, got {reuse_outputs!r}")
        self.threads = threads
        self.reuse_outputs = reuse_outputs
        self._cams = device_cameras(self.table, self.device) if len(self.table) else None
        self._launches: dict = {}  # recorded CPU launches, by kernel
        self._last: Projection | CompactProjection | None = None  # the reused result (reuse_outputs)
        self._last_compact: CompactProjection | None = None
        self._lean: tuple[Projection, tuple[int, int, int]] | None = None  # the lean path's last result, addresses
        self._replay: _Replay | None = None  # the last dense call on device points

    def __repr__(self) -> str:
        return f"Projector({len(self.cameras)} camera(s), device={self.device!r})"

    def __call__(self, points, *, zbuffer: bool = False, return_depth_image: bool = False, compact: bool = False,
                 chunk_size: int | None = None, progress: bool = False,
                 out: Projection | CompactProjection | None = None) -> Projection | CompactProjection:
        """Project ``points`` ((N, 3) or (N, 4), float32 or float64, any kind) through the cameras.

        The keywords are those of :func:`warpcam.project`; ``out`` overrides ``reuse_outputs`` for this call.
        """
        # the defaults, by identity: anything else (a truthy non-bool included) takes the validated path
        dense = (zbuffer is False and compact is False and progress is False and return_depth_image is False
                 and chunk_size is None)
        replay = self._replay
        if replay is not None and dense and out is None and replay.result is self._last:
            result = replay.run(points)
            if result is not None:  # the same points, cameras and outputs: the recorded launches ran again
                return result
        m = len(self.cameras)
        if (type(points) is np.ndarray and self.device == "cpu" and dense and points.ndim == 2
                and points.dtype.type in (np.float32, np.float64) and points.dtype.isnative
                and points.shape[1] in (3, 4) and m
                and points.shape[0]):
            return self._dense_cpu(points, out)
        dense_replayable = self.reuse_outputs and out is None and self.device != "cpu" and m and dense
        pts = points_in(points)
        if pts.device is not None and self.device != "cpu" and pts.device != self.device:
            raise ValueError(f"points live on {pts.device}, this projector's cameras on {self.device}")
        check_flags(zbuffer, return_depth_image, compact, out)
        if out is None and self.reuse_outputs:
            last = self._last_compact if compact else self._last
            on_device = self.device != "cpu" and pts.device_array is not None  # else host outputs
            out = last if last is not None and (compact or _fits(last, m, pts.n, on_device)) else None
        request = ProjectRequest(
            points=pts, cameras=self.cameras, table=self.table, device=self.device, zbuffer=zbuffer,
            return_depth_image=bool(return_depth_image), compact=compact,
            threads=call_threads(self.threads, m * pts.n, self.device, compact or zbuffer),
            chunk=chunk_points(chunk_size, m, pts.n, self.device, progress, pts.device_array is not None),
            progress=progress, out=out,
            cams=self._cams)
        result = run_on_stream(points, request)
        if self.reuse_outputs:
            if compact:
                self._last_compact = result
            else:
                self._last = result
        if dense_replayable and pts.device_array is not None and pts.n:
            self._record(points, pts, result)
        return result

    def _record(self, points, pts, result: Projection) -> None:
        """Record (without running: ``result`` already holds this call's values) the launches of a dense call on
        device-resident points into ``result``'s outputs, for :meth:`__call__` to replay while the points (same
        pointer, shape and dtype) and outputs stay the same: a replay costs one call of Warp's native launcher per
        launch (:class:`~warpcam.engine.launch.DirectLaunch`) instead of the call's Python-side work."""
        key = _device_key(points)
        self._replay = None
        if key is None:
            return
        from .launch import cuda_launches

        launches = cuda_launches(pts.device_array, self._cams, result._dense, pts.n, self.device, record=True)
        self._replay = _Replay(key, points, [DirectLaunch.make(cmd) or WarpLaunch(cmd) for cmd in launches], result,
                               self.device)

    def _dense_cpu(self, points: np.ndarray, out: Projection | None) -> Projection:
        """The lean path: host NumPy points, dense outputs, CPU."""
        host = points if points.flags.c_contiguous else np.ascontiguousarray(points)
        m, n = len(self.cameras), host.shape[0]
        last, lean, bases = self._last, self._lean, None
        if (out is None and self.reuse_outputs and last is not None and _fits(last, m, n, False)
                and all(a.flags.writeable for a in last._dense)):  # the last outputs again, unless made read-only
            uv, depth, culled = last._dense
            if lean is not None and lean[0] is last:  # made by this path: their addresses are kept
                bases = lean[1]
        elif out is not None:
            if not isinstance(out, Projection):
                raise TypeError(f"out must be a Projection from an earlier call with compact=False, "
                                f"got {type(out).__name__}")
            uv, depth, culled = out._dense if out._dense is not None else (out.uv, out.depth, out.culled)
            if not host_outputs_fit((uv, depth, culled), m, n):
                raise ValueError("out must be a Projection of host NumPy arrays with this call's shapes "
                                 f"(M, N) = ({m}, {n})")
        else:
            uv, depth, culled = host_outputs(m, n)
        if bases is None:
            bases = (data_ptr(uv), data_ptr(depth), data_ptr(culled))
        kernel = project_block_kernels[(host.shape[1], host.dtype)]
        threads = call_threads(self.threads, m * n, "cpu")
        project_cpu(cpu_launches(kernel, self._cams, self._launches), host, 0, n, bases, n, threads)
        result = Projection(uv, depth, culled, self.cameras, None, (uv, depth, culled))
        if self.reuse_outputs:
            self._last = result
            self._lean = (result, bases)
        return result


def _fits(result: Projection | CompactProjection, m: int, n: int, on_device: bool) -> bool:
    """Whether an earlier dense result has this call's (M, N) and side (Warp arrays on the device for device
    points, host NumPy arrays for host points)."""
    return (isinstance(result, Projection) and result._dense is not None and result._dense[1].shape == (m, n)
            and isinstance(result._dense[1], wp.array) == on_device)


class _Replay:
    """The recorded launches of a Projector's last dense call on device points (callables taking the raw stream
    handle: :class:`~warpcam.engine.launch.DirectLaunch`, else :class:`~warpcam.engine.launch.WarpLaunch`), from
    the first replay on also captured as one CUDA graph (:class:`~warpcam.engine.launch.GraphLaunch`, launched
    instead of them wherever no capture is active), and what they depend on.

    The common case of a loop — the very same tensor object again — is checked with a few attribute reads
    (pointer, shape, dtype, contiguity); any other object through the full :func:`_device_key`. The caller's
    current stream is read each call (a PyTorch raw stream handle needs one C call), so a replay runs ordered
    with the caller's work on whatever stream is current."""

    __slots__ = ("device", "dtype", "graph", "key", "launches", "obj", "raw_stream", "result", "wp_device")

    def __init__(self, key: tuple, points, launches: list, result: Projection, device: str):
        self.key, self.obj, self.launches, self.result, self.device = key, points, launches, result, device
        self.dtype = points.dtype  # PyTorch's dtypes are singletons: an identity test for the same object
        self.wp_device = wp.get_device(device)
        self.graph: GraphLaunch | bool | None = None  # the launches as one CUDA graph, captured on the first replay
        self.raw_stream = None  # PyTorch's current raw stream handle by device index, one C call (where it has it)
        if key[0] == "torch":
            import torch

            self.raw_stream = getattr(torch._C, "_cuda_getCurrentRawStream", None)

    def run(self, points) -> Projection | None:
        """The launches again on the caller's current stream, and the result they write, when ``points`` is what
        they were recorded for (else None, nothing launched). The loop's case — the same PyTorch tensor again —
        is checked inline (each method call costs a fraction of a µs, and a replay's Python side is a few µs)."""
        key = self.key
        raw = self.raw_stream
        if points is self.obj and raw is not None:
            if not (points.data_ptr() == key[1] and points.dtype is self.dtype and points.shape == key[2]
                    and points.is_contiguous() and not points.requires_grad):
                return None
            handle = raw(key[4])
        elif self.launches_for(points) is None:
            return None
        else:
            handle = self.handle()
        graph = self.graph
        if graph is None:  # the first replay: capture the launches (False: no graph; None: not during a capture)
            graph = self.graph = GraphLaunch.make([launch.cmd for launch in self.launches], self.device, handle)
        if graph and graph(handle):
            return self.result
        for launch in self.launches:
            if not launch(handle):  # under a Warp capture, or after a launch error: Warp's own launch
                launch.cmd.launch(self.stream(points))
        return self.result

    def launches_for(self, points) -> list | None:
        """The launches when ``points`` is what they were recorded for (else None)."""
        key = self.key
        if points is self.obj:
            kind = key[0]
            if kind == "torch":
                same = (points.data_ptr() == key[1] and points.dtype is self.dtype and points.shape == key[2]
                        and points.is_contiguous() and not points.requires_grad)
            elif kind == "warp":
                same = points.ptr == key[1] and points.shape == key[2] and points.is_contiguous
            else:
                same = points.data.ptr == key[1] and points.shape == key[2] and points.flags.c_contiguous
            return self.launches if same else None
        return self.launches if _device_key(points) == key else None

    def handle(self) -> int:
        """The raw handle of the caller's current stream: PyTorch's or CuPy's, or for Warp arrays the device's
        current Warp stream (a ``wp.ScopedStream`` included)."""
        kind = self.key[0]
        if kind == "torch":
            return torch_stream_handle(self.key[4])
        if kind == "cupy":
            return cupy_stream_handle()
        return self.wp_device.stream.cuda_stream

    def stream(self, points):
        """The caller's current stream as a Warp stream (None for Warp arrays: the device's stream)."""
        kind = self.key[0]
        if kind == "torch":
            return torch_stream(self.key[4], self.device)
        return caller_stream(points, kind, self.device)


def _device_key(points) -> tuple | None:
    """(kind, device pointer, shape, dtype) of contiguous PyTorch / Warp / CuPy points on a CUDA device, else None:
    what a recorded launch depends on."""
    kind = type(points).__module__.split(".")[0]
    if kind == "torch":
        if not points.is_cuda or not points.is_contiguous() or points.requires_grad:
            return None
        return ("torch", points.data_ptr(), tuple(points.shape), str(points.dtype), points.device.index)
    if kind == "warp":
        if not points.device.is_cuda or not points.is_contiguous:
            return None
        return ("warp", points.ptr, tuple(points.shape), str(points.dtype), str(points.device))
    if kind == "cupy":
        if not points.flags.c_contiguous:
            return None
        return ("cupy", points.data.ptr, tuple(points.shape), str(points.dtype), points.device.id)
    return None

