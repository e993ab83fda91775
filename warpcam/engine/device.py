"""Which Warp device a call runs on, and the caller's CUDA stream it runs on."""

from __future__ import annotations

import platform

import warp as wp

_initialised = False


def cpu_module_options() -> dict:
    """Warp module options of the engine's kernel modules: no adjoints, and on x86-64 the CPU compiler's loop
    vectoriser allowed 512-bit vectors (``-mprefer-vector-width=512``; LLVM's default for AVX-512 CPUs is 256-bit
    vectors, and the float64 part of the projection ran 1.4× faster at 512 on this project's AVX-512 machine;
    without AVX-512 the preference does nothing). ``wp.config.cpu_compiler_flags`` is kept when set."""
    options: dict = {"enable_backward": False}
    if platform.machine().lower() in ("x86_64", "amd64"):
        options["cpu_compiler_flags"] = f"{wp.config.cpu_compiler_flags or '-march=native'} -mprefer-vector-width=512"
    return options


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


def caller_stream(points, kind: str, dev: str):
    """The current PyTorch or CuPy stream of a device input, as a Warp stream (None otherwise): the engine's
    launches then run ordered with the caller's producers and consumers."""
    if dev == "cpu" or kind not in ("torch", "cupy"):
        return None
    if kind == "torch":
        if not points.is_cuda:
            return None
        return torch_stream(points.get_device(), dev)
    handle = cupy_stream_handle()
    return _wrapped_stream((dev, handle), lambda: wp.Stream(dev, cuda_stream=handle))


def torch_stream(index: int, dev: str):
    """PyTorch's current stream on CUDA device ``index`` as a Warp stream on ``dev``."""
    import torch

    handle = torch_stream_handle(index)
    return _wrapped_stream((dev, handle), lambda: wp.stream_from_torch(torch.cuda.current_stream(index)))


def torch_stream_handle(index: int) -> int:
    """The raw handle of PyTorch's current stream on CUDA device ``index``: ``torch._C._cuda_getCurrentRawStream``
    where PyTorch has it (one C call; ``torch.cuda.current_stream`` builds a Stream object each time, a few µs)."""
    import torch

    raw = getattr(torch._C, "_cuda_getCurrentRawStream", None)
    return raw(index) if raw is not None else torch.cuda.current_stream(index).cuda_stream


def cupy_stream_handle() -> int:
    """The raw handle of CuPy's current stream (on CuPy's current device)."""
    import cupy

    return cupy.cuda.get_current_stream().ptr


#: Warp streams wrapping the callers' PyTorch / CuPy streams, by (device, handle); each keeps its source alive
_STREAMS: dict = {}


def _wrapped_stream(key: tuple, make):
    """The Warp stream of a caller's stream ``key``, made once (a Warp stream registers its handle: once per
    caller stream, not per call; at most 64 kept)."""
    stream = _STREAMS.get(key)
    if stream is None:
        if len(_STREAMS) >= 64:
            _STREAMS.clear()
        stream = _STREAMS[key] = make()
    return stream
