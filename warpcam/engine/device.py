"""Which Warp device a call runs on, and the caller's CUDA stream it runs on."""

from __future__ import annotations

import platform
import threading

import warp as wp

_initialised = False
_MODULE_LOAD_LOCK = threading.RLock()


def serialise_module_loads() -> bool:
    """Make Warp's ``Module.load`` (which every ``wp.launch`` calls) hold one process-wide lock.

    Warp builds a module's hashes and options lazily, and two threads loading one module at once can fail
    inside Warp (``KeyError`` in ``Module.load``, NVIDIA/warp#1532 and #1705): seen here with eight threads
    making their first calls together, about one process in five. A generic kernel's first launch for a new
    dtype adds an overload (clearing the module's hashes) before it loads, so
    ``Kernel._add_normalized_overload`` holds the lock too. The lock costs a few hundred ns a launch (the
    engine's replays launch recorded commands, which do not load). Returns whether the hook is in place (False
    where Warp's internals have moved: then nothing is changed)."""
    try:
        from warp._src.context import Kernel, Module
    except ImportError:
        return False
    # a generic kernel's first launch for a new dtype adds an overload (which marks the module modified, clearing
    # the hashes) before it loads: both under the lock
    for cls, name in ((Module, "load"), (Kernel, "_add_normalized_overload")):
        method = getattr(cls, name, None)
        if method is None or getattr(method, "_warpcam_serialised", False):
            continue

        def locked(self, *args, _method=method, **kwargs):
            with _MODULE_LOAD_LOCK:
                return _method(self, *args, **kwargs)

        locked._warpcam_serialised = True  # type: ignore[attr-defined]
        setattr(cls, name, locked)
    return True


def cpu_module_options() -> dict:
    """Warp module options of the engine's kernel modules: no adjoints, and on x86-64 the CPU compiler's loop
    vectoriser allowed 512-bit vectors (``-mprefer-vector-width=512``; LLVM's default for AVX-512 CPUs is 256-bit
    vectors, and the float64 part of the projection ran 1.4× faster at 512 on this project's AVX-512 machine;
    without AVX-512 the preference does nothing). ``wp.config.cpu_compiler_flags`` is kept when set."""
    options: dict = {"enable_backward": False}
    if platform.machine().lower() in ("x86_64", "amd64"):
        options["cpu_compiler_flags"] = f"{wp.config.cpu_compiler_flags or '-march=native'} -mprefer-vector-width=512"
    return options


#: The package's modules that define Warp kernels, functions, structs or module options: all imported at the
#: first use of Warp (a module defined while another thread loads a kernel changes the hashes that load reads).
WARP_MODULES = ("warpcam.engine.cameras", "warpcam.engine.kernels", "warpcam.engine.blocks", "warpcam.engine.chain",
                "warpcam.engine.compact", "warpcam.engine.zbands", "warpcam.engine.zbuffer",
                "warpcam.render.splat_kernels", "warpcam.nav.centroid_kernels")


def _init() -> None:
    """Warp initialised once per process, thread-safe: its module loads serialised
    (:func:`serialise_module_loads`) and every module of :data:`WARP_MODULES` defined before any kernel runs."""
    global _initialised
    if _initialised:
        return
    with _MODULE_LOAD_LOCK:
        if not _initialised:
            import importlib

            wp.config.quiet = True
            wp.init()
            serialise_module_loads()
            for name in WARP_MODULES:
                importlib.import_module(name)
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
