"""Benchmarks: wc.project against NumPy, OpenCV and PyTorch, as ratios in the same run and as a fraction of
the measured memory bandwidth. Writes JSON to benchmarks/results/<device>/ (plot with benchmarks/plot.py).

    python benchmarks/run.py --device cpu  [--n 10000000]
    python benchmarks/run.py --device cuda [--n 10000000] [--cams 64] [--out DIR]

Bytes per point and camera for project + cull: 12 read (float32 xyz) + 13 written (uv 8, depth 4, culled 1);
with M cameras the points are read once: 12 + 13 M.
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

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import warpcam as wc


def median_time(fn, repeat: int = 7, warmup: int = 2) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def scene(n: int, m: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 3)).astype(np.float32) * 4
    K = wc.K_from_fov(60.0, 1920, 1080)
    cams = [wc.Camera.look_at(rng.normal(size=3) * 3 + [0, -12, 0], [0, 0, 0], [0, 0, 1], K, 1920, 1080)
            for _ in range(m)]
    return X, cams


def numpy_project_cull(X, cam):
    """The straightforward NumPy version: X @ P.T, divide, mask (float32, like the engine's outputs)."""
    P = cam.P.astype(np.float32)
    x = X @ P[:, :3].T + P[:, 3]
    z = x[:, 2]
    uv = x[:, :2] / z[:, None]
    visible = (z > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < cam.width) & (uv[:, 1] >= 0) & (uv[:, 1] < cam.height)
    return uv, z, visible


def numpy_project_cull_into(X, cam, x, uv, visible, tmp):
    """The same with preallocated outputs (``out=`` everywhere)."""
    P = cam.P.astype(np.float32)
    np.matmul(X, P[:, :3].T, out=x)
    x += P[:, 3]
    np.divide(x[:, :2], x[:, 2:], out=uv)
    np.greater(x[:, 2], 0, out=visible)
    for col, hi in ((0, cam.width), (1, cam.height)):
        np.greater_equal(uv[:, col], 0, out=tmp)
        visible &= tmp
        np.less(uv[:, col], hi, out=tmp)
        visible &= tmp
    return uv, x[:, 2], visible


def cpu_copy_bandwidth() -> float:
    a = np.ones(64_000_000, np.float32)
    b = np.empty_like(a)
    t = median_time(lambda: np.copyto(b, a), repeat=5)
    return 2 * a.nbytes / t


def bench_cpu(n: int, out: Path) -> dict:
    X, cams = scene(n, 1)
    cam = cams[0]
    res = {"device": "cpu", "cores": os.cpu_count(), "processor": platform.processor() or platform.machine(),
           "n_points": n, "bytes_per_point": 25}
    res["copy_bandwidth_GBps"] = cpu_copy_bandwidth() / 1e9
    wc.project(X[:1000], cam, device="cpu")  # compile / load
    t_np = median_time(lambda: numpy_project_cull(X, cam))
    res["numpy_Mpts_per_s"] = n / t_np / 1e6
    for threads in sorted({1, os.cpu_count() or 1}):
        t = median_time(lambda threads=threads: wc.project(X, cam, device="cpu", threads=threads))
        res[f"warpcam_{threads}thread_Mpts_per_s"] = n / t / 1e6
    threads = os.cpu_count() or 1
    t_wc = n / (res[f"warpcam_{threads}thread_Mpts_per_s"] * 1e6)
    res["warpcam_vs_numpy"] = t_np / t_wc
    res["warpcam_thread_speedup"] = res[f"warpcam_{threads}thread_Mpts_per_s"] / res["warpcam_1thread_Mpts_per_s"]
    res["warpcam_fraction_of_copy_bandwidth"] = 25 * n / t_wc / (res["copy_bandwidth_GBps"] * 1e9)
    try:
        import cv2

        rvec = cv2.Rodrigues(cam.R)[0]
        t_cv = median_time(lambda: cv2.projectPoints(X, rvec, cam.t, cam.K, None), repeat=3)
        res["opencv_projectPoints_Mpts_per_s"] = n / t_cv / 1e6  # projection only, no culling
        res["warpcam_vs_opencv"] = t_cv / t_wc
    except ImportError:
        res["opencv_projectPoints_Mpts_per_s"] = None
    # steady state, as in a loop over frames: both sides write into preallocated outputs
    buffers = wc.project(X, cam, device="cpu")
    t_wc_out = median_time(lambda: wc.project(X, cam, device="cpu", out=buffers))
    res["warpcam_reused_out_Mpts_per_s"] = n / t_wc_out / 1e6
    t_wc_out1 = median_time(lambda: wc.project(X, cam, device="cpu", out=buffers, threads=1))
    res["warpcam_reused_out_1thread_Mpts_per_s"] = n / t_wc_out1 / 1e6
    res["warpcam_reused_out_thread_speedup"] = t_wc_out1 / t_wc_out
    res["warpcam_reused_out_fraction_of_copy_bandwidth"] = 25 * n / t_wc_out / (res["copy_bandwidth_GBps"] * 1e9)
    pre = (np.empty((n, 3), np.float32), np.empty((n, 2), np.float32), np.empty(n, bool), np.empty(n, bool))
    t_np_out = median_time(lambda: numpy_project_cull_into(X, cam, *pre))
    res["numpy_reused_out_Mpts_per_s"] = n / t_np_out / 1e6
    res["warpcam_vs_numpy_reused_out"] = t_np_out / t_wc_out
    compact = median_time(lambda: wc.project(X, cam, device="cpu", compact=True), repeat=3)
    res["warpcam_compact_Mpts_per_s"] = n / compact / 1e6
    z = median_time(lambda: wc.project(X, cam, device="cpu", zbuffer=True), repeat=3)
    res["warpcam_zbuffer_Mpts_per_s"] = n / z / 1e6
    return res


def cuda_median_time(torch, fn, repeat: int = 20, warmup: int = 3, inner: int = 10) -> float:
    """Median seconds per call of fn on the current CUDA stream, from device events around ``inner``
    back-to-back calls (so the host's launch overhead overlaps the device work instead of being timed as idle
    device time)."""
    for _ in range(warmup):
        fn()
    torch.cuda.synchronize()
    times = []
    for _ in range(repeat):
        a, b = torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)
        a.record()
        for _ in range(inner):
            fn()
        b.record()
        torch.cuda.synchronize()
        times.append(a.elapsed_time(b) / 1e3 / inner)
    return statistics.median(times)


def device_copy_bandwidth(torch, cuda_median, nbytes: int = 1 << 30) -> float:
    """Device-to-device copy of ``nbytes`` (default 1 GiB), bytes read plus written per second."""
    src = torch.empty(nbytes, dtype=torch.uint8, device="cuda").random_(0, 255)
    dst = torch.empty_like(src)
    return 2 * src.numel() / cuda_median(lambda: dst.copy_(src)) / 1e9


def bench_cuda(n: int, m_many: int, out: Path) -> dict:
    import torch
    import warp as wp

    from warpcam.engine import kernels
    from warpcam.engine.cameras import camera_data, camera_rows, camera_specs, camera_struct
    from warpcam.engine.launch import GPU_BLOCK, GPU_CAMERA_BLOCK

    wp.config.quiet = True
    wp.init()
    dev = "cuda:0"
    res = {"device": torch.cuda.get_device_name(0), "n_points": n, "cameras_many": m_many,
           "torch": torch.__version__, "warp": wp.__version__}

    def cuda_median(fn, repeat=20, warmup=3, inner=10):
        return cuda_median_time(torch, fn, repeat, warmup, inner)

    res["copy_bandwidth_GBps"] = device_copy_bandwidth(torch, cuda_median)

    for m in (1, m_many):
        X_np, cams = scene(n, m)
        X = torch.from_numpy(X_np).cuda()
        specs = camera_specs(cams)
        table = camera_data(specs, None, None, 0.0, None, None)
        pts = wp.from_torch(X, dtype=wp.vec3)
        uv = wp.empty((m, n), dtype=wp.vec2, device=dev)
        depth = wp.empty((m, n), dtype=wp.float32, device=dev)
        culled = wp.empty((m, n), dtype=wp.uint8, device=dev)
        stream = wp.stream_from_torch(torch.cuda.current_stream())
        # the kernel wc.project launches: one camera by value, or (M <= 64) the camera rows in shared memory
        cam0 = camera_struct(table[0])
        rows = wp.array(camera_rows(table), dtype=wp.float64, device=dev)
        assert m <= kernels.TABLE_CAMERAS

        one = [uv[0], depth[0], culled[0]]

        def kernel(m=m, cam0=cam0, rows=rows, pts=pts, uv=uv, depth=depth, culled=culled, stream=stream, one=one):
            if m == 1:
                wp.launch(kernels.project_camera_kernel, dim=n, inputs=[pts, cam0], outputs=one,
                          block_dim=GPU_CAMERA_BLOCK, device=dev, stream=stream)
            else:
                wp.launch_tiled(kernels.project_table_kernels[False], dim=[-(-n // GPU_BLOCK)], inputs=[pts, rows, n],
                                outputs=[uv, depth, culled], block_dim=GPU_BLOCK, device=dev, stream=stream)

        t_k = cuda_median(kernel)
        bytes_moved = 12 * n + 13 * n * m
        r = {"kernel_ms": t_k * 1e3, "kernel_Mpts_per_s": n * m / t_k / 1e6,
             "kernel_GBps": bytes_moved / t_k / 1e9,
             "fraction_of_copy_bandwidth": bytes_moved / t_k / 1e9 / res["copy_bandwidth_GBps"]}
        # the same number of bytes through a plain copy (small transfers pay ramp-up and tail like the kernel)
        r["copy_same_bytes_GBps"] = device_copy_bandwidth(torch, cuda_median, bytes_moved // 2)
        r["fraction_of_copy_same_bytes"] = bytes_moved / t_k / 1e9 / r["copy_same_bytes_GBps"]
        t_api = cuda_median(lambda X=X, cams=cams: wc.project(X, cams), repeat=10)
        r["api_ms"] = t_api * 1e3
        # correctness of this very run against the float64 reference on a sample
        out_api = wc.project(X, cams)
        idx = np.random.default_rng(1).integers(0, n, 20000)
        for j in range(min(m, 4)):
            ref_uv = wc.project_points(cams[j].P, X_np[idx].astype(np.float64))
            vis = (out_api.culled[j].cpu().numpy()[idx] == 0)
            r.setdefault("max_uv_err_px_vs_float64", 0.0)
            err = float(np.abs(out_api.uv[j].cpu().numpy()[idx][vis] - ref_uv[vis]).max(initial=0))
            r["max_uv_err_px_vs_float64"] = max(r["max_uv_err_px_vs_float64"], err)

        def torch_version(X=X, cams=cams):
            outs = []
            for c in cams:
                P = torch.as_tensor(c.P, dtype=torch.float32, device="cuda")
                x = X @ P[:, :3].T + P[:, 3]
                z = x[:, 2]
                uvt = x[:, :2] / z[:, None]
                vis = (z > 0) & (uvt[:, 0] >= 0) & (uvt[:, 0] < c.width) & (uvt[:, 1] >= 0) & (uvt[:, 1] < c.height)
                outs.append((uvt, z, vis))
            return outs

        t_t = cuda_median(torch_version, repeat=10)
        r["torch_ms"] = t_t * 1e3
        r["kernel_vs_torch"] = t_t / t_k
        r["api_vs_torch"] = t_t / t_api
        res[f"cams_{m}"] = r
        del uv, depth, culled, out_api
        torch.cuda.empty_cache()
    return res


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--device", choices=["cpu", "cuda"], default="cpu")
    ap.add_argument("--n", type=int, default=10_000_000)
    ap.add_argument("--cams", type=int, default=64)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    res = bench_cpu(args.n, args.out) if args.device == "cpu" else bench_cuda(args.n, args.cams, args.out)
    res["date"] = time.strftime("%Y-%m-%d")
    name = f"cpu-{os.cpu_count() or 1}core" if args.device == "cpu" else res["device"].replace(" ", "_")
    out = args.out or Path(__file__).parent / "results" / name
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"project_{args.device}.json"
    path.write_text(json.dumps(res, indent=2))
    print(json.dumps(res, indent=2))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
