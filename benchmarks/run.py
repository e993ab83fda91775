"""The project's benchmark harness: wc.project and wc.Projector against every peer, at every size, in one process.

    python benchmarks/run.py --device cpu  [--sizes 1e3,1e4,...] [--quick]
    python benchmarks/run.py --device cuda [--out DIR]

Cases (each a median after warm-up, the device synchronised, repeats chosen so a case takes ~``--budget`` s):

* project + cull, one camera and 64 cameras, N = 10³ … 10⁸ (CPU) / 10⁹ (GPU, one camera): warpcam's plain call
  (default threads and one thread, fresh outputs and ``out=``), a ``wc.Projector`` (one thread and default,
  ``reuse_outputs=True``), and peers with the same outputs (uv, depth, visibility): NumPy (fresh and ``out=``),
  numba (``parallel=True``, the engine's math: float64 re-centring and rotation, float32 and float64 inputs),
  OpenCV ``projectPoints`` (projection only), PyTorch (eager and ``torch.compile``; CPU and CUDA), CuPy (a raw
  kernel and array code; CUDA). A peer that is not installed is recorded as skipped with the reason, never as 0.
* compaction and z-buffer whole calls (fresh and ``out=``) beside the dense projection of the same run.
* star-field rendering (``wc.render_starfield``) of a synthetic catalog.
* the copy bandwidth of the same process (NumPy ``copyto`` of 256 MB on the CPU, a 1 GiB device copy on CUDA).

Bytes per point for project + cull: 12 read (float32 xyz) + 13 written per camera (uv 8, depth 4, culled 1).
Results: ``benchmarks/results/<cpu-Ncore | card name>/bench_<device>.json``; ``benchmarks/plot.py`` draws
throughput and latency against N, ``benchmarks/tables.py`` writes the docs' tables from the JSON.

The peers that are not project dependencies: ``pip install numba torch`` (numba is in the ``bench`` extra; a CPU
PyTorch wheel: ``pip install torch --index-url https://download.pytorch.org/whl/cpu``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

# OpenMP pools (PyTorch, numba) sleep when idle instead of spinning (that steals the cores from the next case)
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import warpcam as wc

W, H = 1920, 1080


def scene(n: int, m: int, seed: int = 0):
    """``n`` float32 points in a cloud and ``m`` cameras looking at it (about half the points visible)."""
    rng = np.random.default_rng(seed)
    X = (rng.standard_normal((n, 3), dtype=np.float32) * 4).astype(np.float32)
    K = wc.K_from_fov(60.0, W, H)
    cams = [wc.Camera.look_at(rng.normal(size=3) * 3 + [0, -12, 0], [0, 0, 0], [0, 0, 1], K, W, H) for _ in range(m)]
    return X, cams


class Timer:
    """Medians of wall-clock calls; ``sync`` (e.g. ``torch.cuda.synchronize``) runs after each call."""

    def __init__(self, budget: float, sync=None):
        self.budget, self.sync = budget, sync

    def __call__(self, fn, min_repeat: int = 5, max_repeat: int = 5000, warmup: int = 2) -> dict:
        time.sleep(0.2)  # let the previous case's threads go idle
        for _ in range(warmup):
            fn()
        if self.sync:
            self.sync()
        t = time.perf_counter()
        fn()
        if self.sync:
            self.sync()
        first = time.perf_counter() - t
        repeat = int(min(max_repeat, max(min_repeat, self.budget / max(first, 1e-7))))
        times = []
        for _ in range(repeat):
            t = time.perf_counter()
            fn()
            if self.sync:
                self.sync()
            times.append(time.perf_counter() - t)
        q = np.percentile(times, [25, 75])
        return {"median_s": statistics.median(times), "min_s": min(times), "q25_s": float(q[0]),
                "q75_s": float(q[1]), "repeat": repeat}


# --- peers ------------------------------------------------------------------------------------------------------

def numpy_project(X, P, width, height):
    """NumPy: X @ P.T, divide, mask (float32 like the engine's outputs)."""
    P = P.astype(np.float32)
    x = X @ P[:, :3].T + P[:, 3]
    z = x[:, 2]
    uv = x[:, :2] / z[:, None]
    visible = (z > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < width) & (uv[:, 1] >= 0) & (uv[:, 1] < height)
    return uv, z, visible


def numpy_project_into(X, P, width, height, x, uv, visible, tmp):
    """The same with preallocated outputs (``out=`` everywhere)."""
    P = P.astype(np.float32)
    np.matmul(X, P[:, :3].T, out=x)
    x += P[:, 3]
    np.divide(x[:, :2], x[:, 2:], out=uv)
    np.greater(x[:, 2], 0, out=visible)
    for col, hi in ((0, width), (1, height)):
        np.greater_equal(uv[:, col], 0, out=tmp)
        visible &= tmp
        np.less(uv[:, col], hi, out=tmp)
        visible &= tmp
    return uv, x[:, 2], visible


def make_numba():
    """numba ``parallel=True`` kernels with the engine's math (float64 re-centring and rotation, float32 outputs)
    over M cameras, or the reason it is skipped."""
    try:
        import numba
    except ImportError as err:
        return None, f"numba not installed ({err}); pip install numba"

    @numba.njit(parallel=True, fastmath=False, cache=False)
    def project(X, R, C, intr, uv, depth, culled):  # pragma: no cover (compiled)
        n = X.shape[0]
        for m in range(R.shape[0]):
            fx, fy, sk, cx, cy, w, h = intr[m, 0], intr[m, 1], intr[m, 2], intr[m, 3], intr[m, 4], intr[m, 5], \
                intr[m, 6]
            for i in numba.prange(n):
                d0 = np.float64(X[i, 0]) - C[m, 0]
                d1 = np.float64(X[i, 1]) - C[m, 1]
                d2 = np.float64(X[i, 2]) - C[m, 2]
                x0 = np.float32(R[m, 0, 0] * d0 + R[m, 0, 1] * d1 + R[m, 0, 2] * d2)
                x1 = np.float32(R[m, 1, 0] * d0 + R[m, 1, 1] * d1 + R[m, 1, 2] * d2)
                x2 = np.float32(R[m, 2, 0] * d0 + R[m, 2, 1] * d1 + R[m, 2, 2] * d2)
                s = np.float32(1.0) / x2
                xn = x0 * s
                yn = x1 * s
                u = np.float32(fx) * xn + np.float32(sk) * yn + np.float32(cx)
                v = np.float32(fy) * yn + np.float32(cy)
                bits = np.uint8(0)
                if x2 <= 0:
                    bits |= np.uint8(1)
                if not (u >= 0 and u < w and v >= 0 and v < h):
                    bits |= np.uint8(2)
                uv[m, i, 0] = u
                uv[m, i, 1] = v
                depth[m, i] = x2
                culled[m, i] = bits

    return project, None


def numba_args(cams):
    R = np.stack([c.R for c in cams])
    C = np.stack([c.C for c in cams])
    intr = np.array([[c.K[0, 0], c.K[1, 1], c.K[0, 1], c.K[0, 2], c.K[1, 2], c.width, c.height] for c in cams])
    return R, C, intr


def torch_project(torch, X, Ps, widths, heights):
    """PyTorch: per camera X @ P.T, divide, mask (float32)."""
    outs = []
    for P, w, h in zip(Ps, widths, heights, strict=True):
        x = X @ P[:, :3].T + P[:, 3]
        z = x[:, 2]
        uv = x[:, :2] / z[:, None]
        vis = (z > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
        outs.append((uv, z, vis))
    return outs


CUPY_KERNEL = r"""
extern "C" __global__ void project(const float* X, const double* cam, long long n, float2* uv, float* depth,
                                   unsigned char* culled) {
    long long i = (long long)blockDim.x * blockIdx.x + threadIdx.x;
    if (i >= n) return;
    double d0 = (double)X[3 * i] - cam[9], d1 = (double)X[3 * i + 1] - cam[10], d2 = (double)X[3 * i + 2] - cam[11];
    float x0 = (float)(cam[0] * d0 + cam[1] * d1 + cam[2] * d2);
    float x1 = (float)(cam[3] * d0 + cam[4] * d1 + cam[5] * d2);
    float x2 = (float)(cam[6] * d0 + cam[7] * d1 + cam[8] * d2);
    float s = 1.0f / x2, xn = x0 * s, yn = x1 * s;
    float u = (float)cam[12] * xn + (float)cam[14] * yn + (float)cam[15];
    float v = (float)cam[13] * yn + (float)cam[16];
    unsigned char bits = 0;
    if (x2 <= 0.0f) bits |= 1;
    if (!(u >= 0.0f && u < (float)cam[17] && v >= 0.0f && v < (float)cam[18])) bits |= 2;
    uv[i] = make_float2(u, v); depth[i] = x2; culled[i] = bits;
}
"""


def cupy_camera(cam) -> np.ndarray:
    K = cam.K
    return np.concatenate([cam.R.ravel(), cam.C, [K[0, 0], K[1, 1], K[0, 1], K[0, 2], K[1, 2], cam.width,
                                                   cam.height]]).astype(np.float64)


# --- the run ----------------------------------------------------------------------------------------------------

class Bench:
    """The cases of one run; after each case the run so far is written to ``path`` (marked ``"partial"``), so a
    run stopped at a time limit still leaves its results."""

    def __init__(self, device: str, budget: float, sync=None, path: Path | None = None, meta: dict | None = None):
        self.device, self.timer, self.cases = device, Timer(budget, sync), []
        self.path, self.meta = path, meta if meta is not None else {}

    def save(self) -> None:
        if self.path is not None:
            self.path.write_text(json.dumps({**self.meta, "partial": True, "cases": self.cases}, indent=1))

    def add(self, group: str, impl: str, n: int, m: int, fn=None, skipped: str | None = None, bytes_per_pair=None,
            **extra) -> dict | None:
        """Time ``fn`` (or record ``skipped``) as one case; prints a line."""
        case = {"group": group, "impl": impl, "n": int(n), "m": int(m), **extra}
        if skipped is None:
            try:
                case.update(self.timer(fn))
            except Exception as err:  # a peer that fails at this size: recorded, never a zero
                skipped = f"failed: {type(err).__name__}: {str(err)[:200]}"
        if skipped is not None:
            case["skipped"] = skipped
            print(f"{group:10s} {impl:28s} n={n:>11,d} m={m:<3d} skipped: {skipped}", flush=True)
        else:
            t = case["median_s"]
            case["Mpairs_per_s"] = n * m / t / 1e6
            if bytes_per_pair is not None:
                case["GBps"] = (12 * n + bytes_per_pair * n * m) / t / 1e9
            print(f"{group:10s} {impl:28s} n={n:>11,d} m={m:<3d} {t * 1e6:12.1f} us  "
                  f"{case['Mpairs_per_s']:9.1f} M/s  (IQR {case['q25_s'] * 1e6:.1f}-{case['q75_s'] * 1e6:.1f} us,"
                  f" {case['repeat']} runs)", flush=True)
        self.cases.append(case)
        self.save()
        return case


def cpu_copy_bandwidth(timer: Timer) -> float:
    a = np.ones(64_000_000, np.float32)
    b = np.empty_like(a)
    t = timer(lambda: np.copyto(b, a), min_repeat=5, max_repeat=20)["median_s"]
    return 2 * a.nbytes / t / 1e9


def torch_peer():
    try:
        import torch
    except ImportError as err:
        return None, f"PyTorch not installed ({err}); pip install torch --index-url https://download.pytorch.org/whl/cpu"
    return torch, None


def run_cpu(args) -> dict:
    res = {"device": "cpu", "cores": os.cpu_count(), "processor": platform.processor() or platform.machine(),
           "python": platform.python_version(), "numpy": np.__version__, "date": time.strftime("%Y-%m-%d")}
    b = Bench("cpu", args.budget, path=args.partial_path, meta=res)
    import warp as wp

    res["warp"] = wp.__version__
    res["copy_bandwidth_GBps_start"] = cpu_copy_bandwidth(b.timer)
    nb_project, nb_skip = make_numba()
    torch, torch_skip = torch_peer()
    if torch is not None:
        res["torch"] = torch.__version__
        torch.set_num_threads(os.cpu_count() or 1)
        try:
            torch_compiled = torch.compile(lambda X, Ps, widths, heights: torch_project(None, X, Ps, widths, heights),
                                           dynamic=True)
        except Exception as err:  # no compiler toolchain
            torch_compiled, compile_skip = None, f"torch.compile unavailable: {err}"
        else:
            compile_skip = None
    try:
        import cv2
    except ImportError as err:
        cv2, cv_skip = None, f"OpenCV not installed ({err})"
    project = wc.project  # bound once (the package resolves engine names lazily)

    def project_case(n: int, m: int) -> None:
        """One size and camera count: warpcam and every CPU peer."""
        if m == 64 and n > args.max_n_many:
            return
        X, cams = scene(n, m)
        cam = cams[0] if m == 1 else cams
        g = "project"
        # warpcam
        b.add(g, "warpcam plain", n, m, lambda: project(X, cam, device="cpu"), bytes_per_pair=13)
        b.add(g, "warpcam plain 1 thread", n, m, lambda: project(X, cam, device="cpu", threads=1),
              bytes_per_pair=13)
        first = project(X, cam, device="cpu")
        b.add(g, "warpcam out=", n, m, lambda: project(X, cam, device="cpu", out=first), bytes_per_pair=13)
        for label, threads in (("", None), (" 1 thread", 1), (f" {os.cpu_count()} threads", os.cpu_count() or 1)):
            proj = wc.Projector(cam, device="cpu", threads=threads, reuse_outputs=True)  # one at a time (memory)
            b.add(g, "warpcam Projector" + label, n, m, lambda proj=proj: proj(X), bytes_per_pair=13)
            del proj
        # NumPy
        Ps = [c.P for c in cams]
        if n * m <= args.max_numpy:
            b.add(g, "NumPy", n, m, lambda: [numpy_project(X, P, W, H) for P in Ps], bytes_per_pair=13)
            pre = (np.empty((n, 3), np.float32), np.empty((n, 2), np.float32), np.empty(n, bool),
                   np.empty(n, bool))
            b.add(g, "NumPy out=", n, m, lambda: [numpy_project_into(X, P, W, H, *pre) for P in Ps],
                  bytes_per_pair=13)
        else:
            b.add(g, "NumPy", n, m, skipped=f"n × m > {args.max_numpy:.0e} (minutes per case here)")
        # numba
        if nb_project is None:
            b.add(g, "numba float32", n, m, skipped=nb_skip)
            b.add(g, "numba float64", n, m, skipped=nb_skip)
        else:
            R, C, intr = numba_args(cams)
            outs = (np.empty((m, n, 2), np.float32), np.empty((m, n), np.float32), np.empty((m, n), np.uint8))
            b.add(g, "numba float32", n, m, lambda: nb_project(X, R, C, intr, *outs), bytes_per_pair=13)
            if n <= args.max_n_many or m == 1:
                X64 = X.astype(np.float64)
                b.add(g, "numba float64", n, m, lambda: nb_project(X64, R, C, intr, *outs), bytes_per_pair=13)
        # OpenCV (projection only, float64)
        if cv2 is None:
            b.add(g, "OpenCV projectPoints", n, m, skipped=cv_skip)
        elif m == 1 and n <= 1_000_000:
            rvec = cv2.Rodrigues(cams[0].R)[0]
            X64 = X.astype(np.float64)
            b.add(g, "OpenCV projectPoints", n, m,
                  lambda: cv2.projectPoints(X64, rvec, cams[0].t, cams[0].K, None), bytes_per_pair=13)
        # PyTorch
        if torch is None:
            b.add(g, "PyTorch", n, m, skipped=torch_skip)
            b.add(g, "PyTorch compile", n, m, skipped=torch_skip)
        elif n * m <= args.max_numpy:
            Xt = torch.from_numpy(X)
            Pt = [torch.as_tensor(P, dtype=torch.float32) for P in Ps]
            with torch.no_grad():
                b.add(g, "PyTorch", n, m, lambda: torch_project(torch, Xt, Pt, [W] * m, [H] * m),
                      bytes_per_pair=13)
                if torch_compiled is None:
                    b.add(g, "PyTorch compile", n, m, skipped=compile_skip)
                else:
                    b.add(g, "PyTorch compile", n, m, lambda: torch_compiled(Xt, Pt, [W] * m, [H] * m),
                          bytes_per_pair=13)

    for m in (1, 64):
        for n in args.sizes:
            project_case(n, m)
    # compaction and the z-buffer beside the dense projection of the same run
    def whole_case(n: int, m: int) -> None:
        """Compaction and the z-buffer beside the dense call of the same run."""
        X, cams = scene(n, m)
        cam = cams[0] if m == 1 else cams
        proj = wc.Projector(cam, device="cpu", reuse_outputs=True)
        b.add("whole", "dense Projector out", n, m, lambda: proj(X), bytes_per_pair=13)
        dense = project(X, cam, device="cpu")
        b.add("whole", "dense out=", n, m, lambda: project(X, cam, device="cpu", out=dense), bytes_per_pair=13)
        b.add("whole", "compact", n, m, lambda: project(X, cam, device="cpu", compact=True))
        c = project(X, cam, device="cpu", compact=True)
        b.add("whole", "compact out=", n, m, lambda: project(X, cam, device="cpu", compact=True, out=c))
        if m == 1 or n <= 10**5:
            b.add("whole", "zbuffer", n, m, lambda: project(X, cam, device="cpu", zbuffer=True))
            zb = project(X, cam, device="cpu", zbuffer=True)  # out= of a z-buffer result: its pixel buffers too
            b.add("whole", "zbuffer out=", n, m, lambda: project(X, cam, device="cpu", zbuffer=True, out=zb))

    for m, sizes in ((1, [s for s in args.sizes if 10**5 <= s <= 10**7]), (64, [s for s in args.sizes
                                                                            if 10**4 <= s <= 10**6])):
        for n in sizes:
            whole_case(n, m)
    # star-field rendering
    for n_stars in (10_000, 1_000_000):
        cat = wc.synthetic_catalog(n_stars, seed=1)
        K = wc.K_from_fov(20.0, 1024, 1024)
        cam = wc.Camera(K, np.eye(3), np.zeros(3), 1024, 1024)
        b.add("starfield", "render_starfield 1024²", n_stars, 1,
              lambda cat=cat, cam=cam: wc.render_starfield(cat, cam, device="cpu"))
    res["copy_bandwidth_GBps_end"] = cpu_copy_bandwidth(b.timer)
    res["copy_bandwidth_GBps"] = statistics.mean([res["copy_bandwidth_GBps_start"], res["copy_bandwidth_GBps_end"]])
    res["cases"] = b.cases
    return res


def cuda_median_time(torch, fn, repeat: int, warmup: int, inner: int) -> float:
    """Median device seconds per call over ``inner`` back-to-back calls between CUDA events."""
    for _ in range(warmup):
        fn()
    torch.cuda.synchronize()
    times = []
    for _ in range(repeat):
        a, e = torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)
        a.record()
        for _ in range(inner):
            fn()
        e.record()
        torch.cuda.synchronize()
        times.append(a.elapsed_time(e) / 1e3 / inner)
    return statistics.median(times)


def run_cuda(args) -> dict:
    import torch
    import warp as wp

    wp.config.quiet = True
    wp.init()
    dev = "cuda:0"
    sync = torch.cuda.synchronize
    res = {"device": torch.cuda.get_device_name(0), "torch": torch.__version__, "warp": wp.__version__,
           "numpy": np.__version__, "python": platform.python_version(), "date": time.strftime("%Y-%m-%d")}
    b = Bench("cuda", args.budget, sync, path=args.partial_path, meta=res)
    from warpcam.engine import kernels
    from warpcam.engine.cameras import camera_data, camera_rows, camera_specs, camera_struct
    from warpcam.engine.launch import GPU_BLOCK, GPU_CAMERA_BLOCK, GPU_TABLE_POINTS, table_grid

    def events(fn, inner=10, repeat=15):
        return cuda_median_time(torch, fn, repeat, 3, inner)

    def copy_bw(nbytes):
        src = torch.empty(nbytes, dtype=torch.uint8, device="cuda").random_(0, 255)
        dst = torch.empty_like(src)
        t = events(lambda: dst.copy_(src))
        return 2 * nbytes / t / 1e9

    res["copy_bandwidth_GBps"] = copy_bw(1 << 30)
    try:
        import cupy
    except ImportError as err:
        cupy, cupy_skip = None, f"CuPy not installed ({err})"
    else:
        cupy_kernel = cupy.RawKernel(CUPY_KERNEL, "project")
    torch_compiled = torch.compile(lambda X, Ps, widths, heights: torch_project(None, X, Ps, widths, heights),
                                   dynamic=True)
    project = wc.project
    sizes = args.sizes

    def project_case(n: int, m: int) -> None:
        """One size and camera count: the kernel, the whole call, every CUDA peer."""
        if m == 64 and n > args.max_n_many:
            return
        if 12 * n + 13 * n * m > 0.8 * torch.cuda.mem_get_info()[0]:
            b.add("project", "warpcam kernel", n, m, skipped="does not fit in device memory")
            return
        X_np, cams = scene(min(n, 10**8), m)
        X = torch.from_numpy(X_np).cuda()
        if n > X.shape[0]:
            X = X.repeat(n // X.shape[0], 1)
        cam = cams[0] if m == 1 else cams
        specs = camera_specs(cams)
        table = camera_data(specs, None, None, 0.0, None, None)
        pts = wp.from_torch(X, dtype=wp.vec3)
        uv = wp.empty((m, n), dtype=wp.vec2, device=dev)
        depth = wp.empty((m, n), dtype=wp.float32, device=dev)
        culled = wp.empty((m, n), dtype=wp.uint8, device=dev)
        stream = wp.stream_from_torch(torch.cuda.current_stream())
        cam0 = camera_struct(table[0])
        rows, rows32 = (wp.array(r, device=dev) for r in camera_rows(table))

        def kernel(m=m, cam0=cam0, rows=rows, rows32=rows32, pts=pts, uv=uv, depth=depth, culled=culled, n=n):
            if m == 1:
                wp.launch(kernels.project_camera_kernel, dim=n, inputs=[pts, cam0], outputs=[uv, depth, culled],
                          block_dim=GPU_CAMERA_BLOCK, device=dev, stream=stream)
            else:
                wp.launch_tiled(kernels.project_table_kernels[(False, GPU_TABLE_POINTS)], dim=table_grid(n),
                                inputs=[pts, rows, rows32, n], outputs=[uv, depth, culled], block_dim=GPU_BLOCK,
                                device=dev, stream=stream)

        moved = 12 * n + 13 * n * m
        t_k = events(kernel)
        b.cases.append({"group": "project", "impl": "warpcam kernel", "n": n, "m": m, "median_s": t_k,
                        "Mpairs_per_s": n * m / t_k / 1e6, "GBps": moved / t_k / 1e9,
                        "fraction_of_copy": moved / t_k / 1e9 / res["copy_bandwidth_GBps"],
                        "fraction_of_copy_same_bytes": moved / t_k / 1e9 / copy_bw(max(moved // 2, 1 << 16)),
                        "timing": "CUDA events, 10 back-to-back launches"})
        print(f"project    warpcam kernel n={n:,} m={m}: {t_k * 1e3:.4f} ms "
              f"({moved / t_k / 1e9:.0f} GB/s)", flush=True)
        del kernel, uv, depth, culled  # the kernel's own outputs: room for the calls' outputs
        proj = wc.Projector(cam, device=dev, reuse_outputs=True)
        t_p = events(lambda: proj(X))
        t_a = events(lambda: project(X, cam))
        for impl, t in (("warpcam Projector (events)", t_p), ("warpcam plain (events)", t_a)):
            b.cases.append({"group": "project", "impl": impl, "n": n, "m": m, "median_s": t,
                            "Mpairs_per_s": n * m / t / 1e6, "GBps": moved / t / 1e9, "vs_kernel": t / t_k,
                            "timing": "CUDA events, 10 back-to-back calls"})
            print(f"project    {impl} n={n:,} m={m}: {t * 1e3:.4f} ms ({t / t_k:.2f}× the kernel)", flush=True)
        b.add("project", "warpcam Projector", n, m, lambda: proj(X), bytes_per_pair=13)
        b.add("project", "warpcam plain", n, m, lambda: project(X, cam), bytes_per_pair=13)
        # correctness of this very run against the float64 reference, on a sample
        r = proj(X)
        idx = np.random.default_rng(1).integers(0, n, 20_000)
        Xs = X[torch.as_tensor(idx, device="cuda")].cpu().numpy().astype(np.float64)
        err = 0.0
        for j in range(min(m, 4)):
            ref = wc.project_points(cams[j].P, Xs)
            vis = r.culled[j].cpu().numpy()[idx] == 0
            err = max(err, float(np.abs(r.uv[j].cpu().numpy()[idx][vis] - ref[vis]).max(initial=0)))
        b.cases[-1]["max_uv_err_px_vs_float64"] = err
        Ps = [torch.as_tensor(np.array(c.P), dtype=torch.float32, device="cuda") for c in cams]
        del r
        if 13 * n * m + 12 * n * 6 < 0.5 * torch.cuda.mem_get_info()[0]:  # its outputs and one camera's temporaries
            with torch.no_grad():
                b.add("project", "PyTorch", n, m, lambda: torch_project(torch, X, Ps, [W] * m, [H] * m),
                      bytes_per_pair=13)
                b.add("project", "PyTorch compile", n, m, lambda: torch_compiled(X, Ps, [W] * m, [H] * m),
                      bytes_per_pair=13)
        else:
            b.add("project", "PyTorch", n, m, skipped="temporaries do not fit in device memory")
        if cupy is None:
            b.add("project", "CuPy raw kernel", n, m, skipped=cupy_skip)
            b.add("project", "CuPy arrays", n, m, skipped=cupy_skip)
        elif m == 1:
            Xc = cupy.asarray(X)
            cc = cupy.asarray(cupy_camera(cams[0]))
            o_uv, o_d, o_c = cupy.empty((n, 2), cupy.float32), cupy.empty(n, cupy.float32), \
                cupy.empty(n, cupy.uint8)
            blocks = (n + 255) // 256
            b.add("project", "CuPy raw kernel", n, m,
                  lambda: cupy_kernel((blocks,), (256,), (Xc, cc, np.int64(n), o_uv, o_d, o_c)), bytes_per_pair=13)
            if 12 * n * 6 < 0.5 * torch.cuda.mem_get_info()[0]:
                Pc = cupy.asarray(cams[0].P.astype(np.float32))
                b.add("project", "CuPy arrays", n, m, lambda: numpy_like_cupy(cupy, Xc, Pc), bytes_per_pair=13)

    for m in (1, 64):
        for n in sizes:
            project_case(n, m)
            torch.cuda.empty_cache()
    # compaction and z-buffer whole calls beside the dense call
    def whole_case(n: int, m: int) -> None:
        """Compaction and the z-buffer beside the dense call of the same run."""
        X_np, cams = scene(n, m)
        X = torch.from_numpy(X_np).cuda()
        cam = cams[0] if m == 1 else cams
        proj = wc.Projector(cam, device=dev, reuse_outputs=True)
        b.add("whole", "dense Projector out", n, m, lambda: proj(X), bytes_per_pair=13)
        b.add("whole", "compact", n, m, lambda: project(X, cam, compact=True))
        c = project(X, cam, compact=True)
        b.add("whole", "compact out=", n, m, lambda: project(X, cam, compact=True, out=c))
        if m == 1:
            zb = project(X, cam, zbuffer=True)  # out= of a z-buffer result: its pixel buffers too
            b.add("whole", "zbuffer", n, m, lambda: project(X, cam, zbuffer=True))
            b.add("whole", "zbuffer out=", n, m, lambda: project(X, cam, zbuffer=True, out=zb))

    for m, n in ((1, 10**7), (1, 10**8), (64, 10**6)):
        whole_case(n, m)
        torch.cuda.empty_cache()
    for n_stars in (10_000, 1_000_000):
        cat = wc.synthetic_catalog(n_stars, seed=1)
        cam = wc.Camera(wc.K_from_fov(20.0, 1024, 1024), np.eye(3), np.zeros(3), 1024, 1024)
        b.add("starfield", "render_starfield 1024²", n_stars, 1,
              lambda cat=cat, cam=cam: wc.render_starfield(cat, cam, device=dev))
    res["cases"] = b.cases
    return res


def numpy_like_cupy(cupy, X, P):
    x = X @ P[:, :3].T + P[:, 3]
    z = x[:, 2]
    uv = x[:, :2] / z[:, None]
    return uv, z, (z > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < W) & (uv[:, 1] >= 0) & (uv[:, 1] < H)


def run_ratios(args) -> dict:
    """Ratios that survive a noisy machine: in each of ``--rounds`` rounds every implementation is timed once
    (the median of a few calls) back to back, so a load spike hits all of them alike; the ratio of each round is
    kept and the median and range over the rounds reported (CPU)."""
    res = {"device": "cpu", "cores": os.cpu_count(), "processor": platform.processor() or platform.machine(),
           "numpy": np.__version__, "date": time.strftime("%Y-%m-%d"), "rounds": args.rounds}
    nb_project, nb_skip = make_numba()
    torch, torch_skip = torch_peer()
    res["skipped"] = {k: v for k, v in (("numba", nb_skip), ("PyTorch", torch_skip)) if v}
    project = wc.project

    def once(fn, budget=0.05, lo=3, hi=400):
        fn()
        t = time.perf_counter()
        fn()
        first = time.perf_counter() - t
        k = int(min(hi, max(lo, budget / max(first, 1e-7))))
        ts = []
        for _ in range(k):
            t = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t)
        return statistics.median(ts)

    def size_row(n: int) -> dict:
        X, cams = scene(n, 1)
        cam = cams[0]
        proj = wc.Projector(cam, device="cpu", reuse_outputs=True)
        proj1 = wc.Projector(cam, device="cpu", threads=1, reuse_outputs=True)
        impls = {"warpcam Projector": lambda: proj(X), "warpcam Projector 1 thread": lambda: proj1(X),
                 "warpcam plain": lambda: project(X, cam, device="cpu"),
                 "NumPy": lambda: numpy_project(X, cam.P, W, H)}
        if nb_project is not None:
            R, C, intr = numba_args(cams)
            outs = (np.empty((1, n, 2), np.float32), np.empty((1, n), np.float32), np.empty((1, n), np.uint8))
            impls["numba float32"] = lambda: nb_project(X, R, C, intr, *outs)
        if torch is not None:
            Xt, Pt = torch.from_numpy(X), [torch.as_tensor(np.array(cam.P), dtype=torch.float32)]
            impls["PyTorch"] = lambda: torch_project(torch, Xt, Pt, [W], [H])
        if n >= 10**6:
            c = project(X, cam, device="cpu", compact=True)
            impls["compact"] = lambda: project(X, cam, device="cpu", compact=True)
            impls["compact out="] = lambda: project(X, cam, device="cpu", compact=True, out=c)
            zb = project(X, cam, device="cpu", zbuffer=True)
            impls["zbuffer out="] = lambda: project(X, cam, device="cpu", zbuffer=True, out=zb)
        if n == 10**7:
            from warp_ceiling import DataOnly

            a = np.ones(64_000_000, np.float32)
            bb = np.empty_like(a)
            impls["copy 512 MB"] = lambda: np.copyto(bb, a)
            impls["Warp data-only kernel"] = DataOnly(X, 1)
            impls["Warp data-only kernel 2 threads"] = DataOnly(X, 2)
        times = {k: [] for k in impls}
        names = list(impls)
        for r in range(args.rounds):  # each round starts one implementation later (no fixed first place)
            for k in names[r % len(names):] + names[:r % len(names)]:
                times[k].append(once(impls[k]))
        row = {"n": n, "times_s": times}
        base = times["warpcam Projector"]
        row["ratios"] = {k: [t / b for t, b in zip(v, base, strict=True)] for k, v in times.items()}
        if "copy 512 MB" in times:
            row["fraction_of_copy"] = [25 * n / tb / (2 * a.nbytes / tc)
                                       for tb, tc in zip(base, times["copy 512 MB"], strict=True)]
        for k, v in row["ratios"].items():
            print(f"ratios n={n:>10,d} {k:28s} t/t_Projector median {statistics.median(v):7.2f} "
                  f"range {min(v):.2f}-{max(v):.2f}", flush=True)
        return row

    res["rows"] = [size_row(n) for n in args.sizes if n <= 10**7]
    return res


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--device", choices=["cpu", "cuda"], default="cpu")
    ap.add_argument("--sizes", default=None, help="comma-separated N (default 1e3..1e8 on CPU, 1e3..1e9 on CUDA)")
    ap.add_argument("--max-n-many", type=float, default=None, help="largest N with 64 cameras")
    ap.add_argument("--max-numpy", type=float, default=1e7, help="largest N × M for NumPy and PyTorch on the CPU")
    ap.add_argument("--budget", type=float, default=0.3, help="seconds of timed repeats per case")
    ap.add_argument("--quick", action="store_true", help="sizes 1e3..1e6, 0.1 s per case (a smoke run)")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--ratios", action="store_true", help="CPU: interleaved rounds, ratios to the Projector")
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args()
    top = 8 if args.device == "cpu" else 9
    args.sizes = [int(float(s)) for s in args.sizes.split(",")] if args.sizes else [10**k for k in range(3, top + 1)]
    if args.quick:
        args.sizes, args.budget = [s for s in args.sizes if s <= 10**6], 0.1
    if args.max_n_many is None:
        args.max_n_many = 10**6 if args.device == "cpu" else 10**7
    t0 = time.time()
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
    args.partial_path = None if args.out is None else args.out / f"bench_{args.device}.json"
    if args.ratios:
        res = run_ratios(args)
        res["command"] = " ".join(["python", "benchmarks/run.py", *sys.argv[1:]])
        out = args.out or Path(__file__).parent / "results" / f"cpu-{os.cpu_count() or 1}core"
        out.mkdir(parents=True, exist_ok=True)
        (out / "ratios_cpu.json").write_text(json.dumps(res, indent=1))
        print(f"wrote {out / 'ratios_cpu.json'}")
        return 0
    res = run_cpu(args) if args.device == "cpu" else run_cuda(args)
    res["seconds"] = round(time.time() - t0, 1)
    res["command"] = " ".join(["python", "benchmarks/run.py", *sys.argv[1:]])
    name = f"cpu-{os.cpu_count() or 1}core" if args.device == "cpu" else res["device"].replace(" ", "_")
    out = args.out or Path(__file__).parent / "results" / name
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"bench_{args.device}.json"
    path.write_text(json.dumps(res, indent=1))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
