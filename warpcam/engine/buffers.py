"""Where a call's points and dense outputs live, and the chunks they are processed in.

Three cases: host data on the CPU (zero-copy Warp views of NumPy arrays), device data on its CUDA device
(outputs allocated there), and host data through a CUDA device ("streamed": each chunk is uploaded, projected
and downloaded into host outputs, so inputs larger than device memory fit).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .arrays import ALIGN_MIN_BYTES, PointsIn, empty_aligned
from .results import Projection

#: points per CUDA launch over device-resident points (Warp's launch dims and the kernels' indices are int32)
DEVICE_POINTS = (1 << 31) - (1 << 16)


def chunk_points(chunk_size, m: int, n: int, dev: str, progress: bool, on_device: bool = False) -> int:
    """Points per chunk: ``chunk_size`` validated, or by default: host data through CUDA, as many as fit in ~1 GiB
    of outputs (13 bytes per point and camera, plus the point); points already on the CUDA device (``on_device``:
    their outputs are allocated whole anyway), all of them up to :data:`DEVICE_POINTS` a launch; on the CPU, all
    of them (4 Mi with a progress bar)."""
    if chunk_size is None:
        if dev != "cpu" and on_device:
            return max(1, min(n, DEVICE_POINTS))
        chunk = max(1 << 16, (1 << 30) // (13 * max(m, 1) + 32)) if dev != "cpu" else max(n, 1)
        if progress and dev == "cpu":
            chunk = 1 << 22
        return chunk
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, (int, np.integer)) or chunk_size < 1:
        raise ValueError(f"chunk_size must be a positive integer, got {chunk_size!r}")
    return int(chunk_size)


def host_outputs(m: int, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fresh dense host outputs of M cameras × N points: uv (M, N, 2) float32, depth (M, N) float32, culled
    (M, N) uint8, each starting on a cache line when it has :data:`ALIGN_MIN_BYTES` or more."""
    if 8 * m * n < ALIGN_MIN_BYTES:  # uv, the largest, is small: all three plain
        return np.empty((m, n, 2), np.float32), np.empty((m, n), np.float32), np.empty((m, n), np.uint8)
    return (empty_aligned((m, n, 2), np.float32, ALIGN_MIN_BYTES), empty_aligned((m, n), np.float32, ALIGN_MIN_BYTES),
            empty_aligned((m, n), np.uint8, ALIGN_MIN_BYTES))


def host_outputs_fit(arrays, m: int, n: int) -> bool:
    """Whether ``arrays`` (uv, depth, culled) are what :func:`host_outputs` makes for (M, N) = (m, n): writable
    C-contiguous NumPy arrays of those shapes and dtypes."""
    want = ((m, n, 2), (m, n), (m, n))
    return all(isinstance(a, np.ndarray) and a.shape == w and a.dtype == t and a.flags.c_contiguous
               and a.flags.writeable for a, w, t in zip(arrays, want, (np.float32, np.float32, np.uint8), strict=True))


def wrap(a: np.ndarray, dtype=None) -> wp.array:
    """Zero-copy CPU Warp view of a NumPy array (strided views included)."""
    if dtype is None:
        return wp.array(a, device="cpu", copy=False)
    return wp.array(a, dtype=dtype, device="cpu", copy=False)


def host_points(pts: PointsIn, device: str) -> None:
    """Make ``pts.host`` what a CPU kernel reads (C-contiguous (N, width) rows): device points copied to the
    host for a CPU call."""
    if pts.device_array is not None and device == "cpu":
        pts.host = pts.device_array.numpy().reshape(pts.n, pts.width)
    if device == "cpu" and not pts.host.flags.c_contiguous:
        pts.host = np.ascontiguousarray(pts.host)


def progress_over(items, enabled: bool, desc: str):
    """``items``, under a tqdm progress bar when ``enabled``."""
    if not enabled:
        return items
    from tqdm.auto import tqdm

    return tqdm(items, desc=desc, unit="chunk")


def torch_outputs(m: int, n: int, device: str):
    """Fresh (M, N, 2) uv, (M, N) depth and culled tensors on CUDA ``device`` for device-resident PyTorch points,
    from PyTorch's caching allocator on the current PyTorch stream (the one the call's launches run on): a
    caller's loop gets its blocks back without a device allocation, and the result is these tensors themselves.
    (Warp allocates from CUDA's stream-ordered memory pool, whose default release threshold of 0 hands freed
    memory back at the next synchronisation, so fresh Warp outputs are mapped again on every call.)"""
    import torch

    dev = torch.device(device)
    return (torch.empty((m, n, 2), dtype=torch.float32, device=dev),
            torch.empty((m, n), dtype=torch.float32, device=dev), torch.empty((m, n), dtype=torch.uint8, device=dev))


class Buffers:
    """Where each chunk's points and outputs live on the launch device; ``chunks`` lists the (start, end) point
    ranges (one empty range for no points). ``tensors``: for device-resident PyTorch points, the fresh outputs as
    the PyTorch tensors they are views of (:func:`torch_outputs`), else None."""

    def __init__(self, pts: PointsIn, m: int, device: str, chunk: int, out: Projection | None = None):
        self.pts, self.m, self.device = pts, m, device
        self.chunks = self.chunk_ranges(pts.n, chunk)
        self.on_device = pts.device_array is not None and device != "cpu"
        self.streamed = device != "cpu" and not self.on_device  # host data through a CUDA device
        host_points(pts, device)
        self.tensors = None
        if out is not None:
            self.reuse(out)
            return
        n = pts.n
        if self.on_device and pts.kind == "torch" and m * n:
            self.tensors = torch_outputs(m, n, device)
            self.uv, self.depth, self.culled = (
                wp.array(ptr=t.data_ptr(), dtype=dtype, shape=(m, n), device=device)
                for t, dtype in zip(self.tensors, (wp.vec2, wp.float32, wp.uint8), strict=True))
            for a, t in zip((self.uv, self.depth, self.culled), self.tensors, strict=True):
                a._ref = t  # the tensor's memory lives while the Warp view does
        elif self.on_device:
            self.uv = wp.empty((m, n), dtype=wp.vec2, device=device)
            self.depth = wp.empty((m, n), dtype=wp.float32, device=device)
            self.culled = wp.empty((m, n), dtype=wp.uint8, device=device)
        else:
            self.uv, self.depth, self.culled = host_outputs(m, n)

    @staticmethod
    def chunk_ranges(n: int, chunk: int) -> list[tuple[int, int]]:
        """(start, end) ranges of ``chunk`` points over ``n`` (one empty range for none)."""
        return [(s, min(s + chunk, n)) for s in range(0, n, chunk)] or [(0, 0)]

    def reuse(self, out: Projection) -> None:
        """Write into a previous result's arrays (saves allocating and first-touching fresh memory): the arrays
        the engine wrote for it (host NumPy, or Warp arrays on this call's device)."""
        if not isinstance(out, Projection):
            raise TypeError(f"out must be a Projection from an earlier call, got {type(out).__name__}")
        m, n = self.m, self.pts.n
        arrays = out._dense if out._dense is not None else (out.uv, out.depth, out.culled)
        if self.on_device:
            ok = all(isinstance(a, wp.array) and str(a.device) == self.device and a.shape == (m, n) and a.dtype == t
                     for a, t in zip(arrays, (wp.vec2, wp.float32, wp.uint8), strict=True))
        else:
            ok = host_outputs_fit(arrays, m, n)
        if not ok:
            where = f"Warp arrays on {self.device}" if self.on_device else "host NumPy arrays"
            raise ValueError(f"out must be a Projection of {where} with this call's shapes (M, N) = ({m}, {n})")
        self.uv, self.depth, self.culled = arrays

    def points(self, s: int, e: int) -> wp.array:
        if self.on_device:  # the whole array for one chunk of all points (a Warp slice costs µs of Python)
            return self.pts.device_array if s == 0 and e == self.pts.n else self.pts.device_array[s:e]
        host = self.pts.host[s:e]
        if self.streamed:
            return wp.array(host, dtype=self.pts.vec, device=self.device)
        return wrap(host, self.pts.vec)

    def outputs(self, s: int, e: int, upload: bool = False) -> tuple[wp.array, wp.array, wp.array]:
        if self.on_device:
            if s == 0 and e == self.pts.n:
                return self.uv, self.depth, self.culled
            return self.uv[:, s:e], self.depth[:, s:e], self.culled[:, s:e]
        views = (self.uv[:, s:e], self.depth[:, s:e], self.culled[:, s:e])
        if not self.streamed:
            return wrap(views[0], wp.vec2), wrap(views[1]), wrap(views[2])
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
