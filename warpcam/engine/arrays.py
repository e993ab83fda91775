"""Array kinds in and out: NumPy, Warp, PyTorch and CuPy, zero-copy where the memory allows.

Inputs become Warp arrays on the chosen device; outputs are allocated as Warp arrays and handed back
as the caller's kind (``torch`` via ``wp.to_torch``, CuPy via ``__cuda_array_interface__``, NumPy via
the CPU array's buffer), so device arrays never leave the device. The fresh dense outputs of device-resident
PyTorch points are PyTorch tensors from the start (:func:`~warpcam.engine.buffers.torch_outputs`), viewed by
Warp arrays for the launches.
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from ..io.points import points_dtype
from .device import _init


def kind_of(a) -> str:
    """'numpy', 'warp', 'torch' or 'cupy' — by type, without importing torch or cupy."""
    if isinstance(a, wp.array):
        return "warp"
    mod = type(a).__module__.split(".")[0]
    if mod == "torch":
        return "torch"
    if mod == "cupy":
        return "cupy"
    return "numpy"


def device_of(a, kind: str) -> str | None:
    """Warp device name the array lives on, or None for host memory that NumPy can view."""
    if kind == "warp":
        return str(a.device)
    if kind == "torch":
        return None if a.device.type == "cpu" else f"cuda:{a.device.index or 0}"
    if kind == "cupy":
        return f"cuda:{a.device.id}"
    return None


_VEC = {(3, np.float32): wp.vec3, (3, np.float64): wp.vec3d, (4, np.float32): wp.vec4, (4, np.float64): wp.vec4d}


@dataclass
class PointsIn:
    """Validated points: a host NumPy array or a device Warp array, with its vector dtype."""

    host: np.ndarray | None
    device_array: wp.array | None
    n: int
    width: int  # 3 or 4
    dtype: type  # np.float32 or np.float64
    kind: str
    device: str | None  # where the caller's array lives

    @property
    def vec(self):
        return _VEC[(self.width, self.dtype)]


def _check_shape_dtype(shape, dtype) -> tuple[int, int, type]:
    if len(shape) != 2 or shape[1] not in (3, 4):
        raise ValueError(f"points must have shape (N, 3) or (N, 4), got {tuple(shape)}")
    dt = np.dtype(dtype)
    if dt not in (np.float32, np.float64):
        raise TypeError(f"points must be float32 or float64, got {dt}")
    return int(shape[0]), int(shape[1]), dt.type


def points_in(points) -> PointsIn:
    """Validate points of any supported kind (shape, dtype); NaN/inf are left to the kernel to flag."""
    kind = kind_of(points)
    dev = device_of(points, kind)
    if kind in ("torch", "cupy") and dev is not None:
        _init()  # wp.from_torch and Warp arrays on a CUDA device need the runtime, even in a process's first call
    if kind == "warp":
        vec_dtypes = {wp.vec3: (3, np.float32), wp.vec3d: (3, np.float64), wp.vec4: (4, np.float32),
                      wp.vec4d: (4, np.float64)}
        if points.ndim == 1 and points.dtype in vec_dtypes:
            width, dt = vec_dtypes[points.dtype]
            shape = (points.shape[0], width)
        elif points.dtype in (wp.float32, wp.float64):
            shape, dt = points.shape, np.float32 if points.dtype == wp.float32 else np.float64
        else:
            raise TypeError(f"points must be float32 or float64, got warp dtype {points.dtype.__name__}")
        n, width, dt = _check_shape_dtype(shape, dt)
        if not points.is_contiguous:
            points = points.contiguous()
        arr = points if points.ndim == 1 else wp.array(ptr=points.ptr, dtype=_VEC[(width, dt)], shape=(n,),
                                                       device=points.device)
        if points.ndim != 1:
            arr._ref = points  # keep the owner alive
        if dev == "cpu":
            return PointsIn(arr.numpy().reshape(n, width), None, n, width, dt, kind, None)
        return PointsIn(None, arr, n, width, dt, kind, dev)
    if kind == "torch":
        n, width, dt = _check_shape_dtype(points.shape, str(points.dtype).replace("torch.", ""))
        if dev is None:
            return PointsIn(np.ascontiguousarray(points.detach().numpy()), None, n, width, dt, kind, None)
        t = points.detach().contiguous()
        if n == 0:
            return PointsIn(None, wp.from_torch(t, dtype=_VEC[(width, dt)]), n, width, dt, kind, dev)
        arr = wp.array(ptr=t.data_ptr(), dtype=_VEC[(width, dt)], shape=(n,), device=dev)  # wp.from_torch's view
        arr._ref = t  # keep the tensor alive
        return PointsIn(None, arr, n, width, dt, kind, dev)
    if kind == "cupy":
        n, width, dt = _check_shape_dtype(points.shape, points.dtype)
        c = points if points.flags.c_contiguous else points.copy()
        arr = wp.array(ptr=c.data.ptr, dtype=_VEC[(width, dt)], shape=(n,), device=dev)
        arr._ref = c  # keep the CuPy buffer alive
        return PointsIn(None, arr, n, width, dt, kind, dev)
    if isinstance(points, (str, bytes)):
        raise TypeError(f"points must be a numeric array, got {type(points).__name__}")
    a = np.asarray(points)
    want = points_dtype(a.dtype)
    if want is None:
        raise TypeError(f"points must be float32 or float64 (float16 and integers are converted), got {a.dtype}")
    n, width, dt = _check_shape_dtype(a.shape, want)
    if a.dtype != want:  # integers, float16, another byte order: converted (exactly)
        a = a.astype(want)
    return PointsIn(np.ascontiguousarray(a), None, n, width, dt, kind, None)


def to_kind(a: wp.array | np.ndarray, kind: str):
    """Hand a result back as the caller's array kind (zero-copy)."""
    if isinstance(a, np.ndarray):
        if kind == "torch":
            import torch

            return torch.from_numpy(a)
        if kind == "warp":
            return wp.array(a, device="cpu", copy=False)
        return a
    if kind == "warp":
        return a
    if kind == "torch":
        return wp.to_torch(a)
    if kind == "cupy":
        import cupy

        return cupy.asarray(a)
    return a.numpy()


CACHE_LINE = 64  # bytes
ALIGN_MIN_BYTES = 1 << 20  # fresh outputs of at least this many bytes start on a cache line (smaller: np.empty)


def empty_aligned(shape, dtype, min_bytes: int = 0) -> np.ndarray:
    """``np.empty(shape, dtype)`` whose data starts on a cache line (NumPy's large allocations start 16 bytes
    into a page): a vectorised kernel's stores then fill whole lines instead of straddling two (the dense
    projection at 10⁷ points: 3–6 % faster, interleaved in one process). Below ``min_bytes`` a plain
    ``np.empty`` (the alignment's few µs are then more than it saves)."""
    dtype = np.dtype(dtype)
    shape = (int(shape),) if isinstance(shape, (int, np.integer)) else tuple(shape)
    nbytes = math.prod(shape) * dtype.itemsize
    if nbytes < min_bytes:
        return np.empty(shape, dtype)
    raw = np.empty(nbytes + CACHE_LINE, np.uint8)
    start = -raw.ctypes.data % CACHE_LINE
    return raw[start:start + nbytes].view(dtype).reshape(shape)


def data_ptr(a: np.ndarray) -> int:
    """The address of ``a``'s first element (``a.ctypes.data``): by ``ctypes.c_char.from_buffer`` for a writable,
    contiguous, non-empty array (0.4 µs, a third of ``a.ctypes.data``), else ``a.ctypes.data``."""
    try:
        return ctypes.addressof(ctypes.c_char.from_buffer(a))
    except (TypeError, ValueError, BufferError):
        return a.ctypes.data


#: bytes between rows that Warp's array strides (int32) hold: a (M, N) output's camera rows lie 8·N bytes apart
ROW_STRIDE_LIMIT = 1 << 31


def camera_spans(uv) -> list[tuple[int, int]]:
    """The camera ranges [c0, c1) a kernel over (M, rows) outputs is launched for, ``uv`` the largest of them
    ((M, rows) vec2, a Warp or NumPy array): all M cameras in one launch, or one camera a launch where a row
    stride does not fit an int32 (2²⁸ rows or more: Warp would wrap the stride and the kernels would read and
    write other rows' memory). A one-camera launch takes the (1, rows) views ``a[c0:c1]``, whose addresses Python
    computes, and its camera index is ``c0 +`` the kernel's."""
    m = uv.shape[0]
    if m <= 1 or uv.strides[0] < ROW_STRIDE_LIMIT:
        return [(0, m)]
    return [(c, c + 1) for c in range(m)]


def camera_views(arrays, c0: int, c1: int) -> list:
    """``arrays`` (each (M, …): outputs, or per-camera tables) as they are for all M cameras, else their rows
    [c0, c1) (see :func:`camera_spans`)."""
    return list(arrays) if c0 == 0 and c1 == arrays[0].shape[0] else [a[c0:c1] for a in arrays]
