"""Where a whole CUDA call's time goes beyond its kernel (issue 16's whole-call goal): cProfile of back-to-back
``wc.Projector`` and ``wc.project`` calls on device-resident PyTorch points, and, at the smallest size, the
Projector's replay taken apart (each step timed on its own: its CUDA graph launch, and the kernel launch it replaces)
beside CuPy's raw-kernel call and a synchronize; a device-side trace (``torch.profiler``) of plain calls at 10⁸.

    python benchmarks/profile_cuda.py [--n 1e3,1e7] [--calls 200] [--out DIR]

Prints the top functions by own time per call and writes ``profile_cuda.txt`` to ``--out``.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", default="1e3,1e7", help="comma-separated sizes")
    ap.add_argument("--calls", type=int, default=200)
    ap.add_argument("--trace-n", default="1e8", help="size of the device-side trace of the plain call (0: none)")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    import torch
    from run import scene

    import warpcam as wc

    report = io.StringIO()
    for n in [int(float(v)) for v in args.n.split(",")]:
        profile_size(torch, wc, scene, n, args.calls, report)
        if n <= 10**4:
            replay_steps(torch, wc, scene, n, report)
    if float(args.trace_n) > 0:
        device_trace(torch, wc, scene, int(float(args.trace_n)), report)
    print(report.getvalue())
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "profile_cuda.txt").write_text(report.getvalue())
    return 0


def profile_size(torch, wc, scene, n: int, calls: int, report) -> None:
    X_np, cams = scene(n, 1)
    X = torch.from_numpy(X_np).cuda()
    proj = wc.Projector(cams[0], device="cuda:0", reuse_outputs=True)
    for name, fn in (("Projector", lambda: proj(X)), ("wc.project", lambda: wc.project(X, cams[0]))):
        for _ in range(20):
            fn()
        torch.cuda.synchronize()
        t = time.perf_counter()
        for _ in range(calls):
            fn()
        torch.cuda.synchronize()
        wall = (time.perf_counter() - t) / calls
        prof = cProfile.Profile()
        prof.enable()
        for _ in range(calls):
            fn()
        torch.cuda.synchronize()
        prof.disable()
        s = io.StringIO()
        pstats.Stats(prof, stream=s).sort_stats("tottime").print_stats(25)
        report.write(f"== {name}: n={n:,}, {wall * 1e6:.1f} µs per call (wall, back to back, no profiler)\n")
        report.write(s.getvalue())


def device_trace(torch, wc, scene, n: int, report, calls: int = 5) -> None:
    """What runs on the device, and for how long, in ``calls`` plain ``wc.project`` calls and as many Projector
    calls on the same points (``torch.profiler`` with CUDA activities): where a plain call's device time beyond
    its kernel goes."""
    from torch.profiler import ProfilerActivity, profile

    X_np, cams = scene(n, 1)
    X = torch.from_numpy(X_np).cuda()
    del X_np
    proj = wc.Projector(cams[0], device="cuda:0", reuse_outputs=True)
    for name, fn in (("Projector", lambda: proj(X)), ("wc.project", lambda: wc.project(X, cams[0]))):
        for _ in range(3):
            fn()
        torch.cuda.synchronize()
        with profile(activities=[ProfilerActivity.CPU, ProfilerActivity.CUDA]) as prof:
            for _ in range(calls):
                fn()
            torch.cuda.synchronize()
        table = prof.key_averages().table(sort_by="self_cuda_time_total", row_limit=14, max_name_column_width=60)
        report.write(f"== device trace, {name}: n={n:,}, {calls} calls\n{table}\n")
    torch.cuda.empty_cache()


def replay_steps(torch, wc, scene, n: int, report, calls: int = 2000) -> None:
    """Median µs per call of each step of a Projector replay, of CuPy's raw-kernel call and of a synchronize."""
    from run import CUPY_KERNEL, cupy_camera

    X_np, cams = scene(n, 1)
    X = torch.from_numpy(X_np).cuda()
    proj = wc.Projector(cams[0], device="cuda:0", reuse_outputs=True)
    proj(X)
    proj(X)
    replay = proj._replay
    handle = replay.handle()
    stream = replay.stream(X)
    launch = replay.launches[0]  # a DirectLaunch where this Warp's launcher is the one it knows
    steps = {"Projector call (replay)": lambda: proj(X), "  _Replay.run": lambda: replay.run(X),
             "  launches_for": lambda: replay.launches_for(X),
             "  handle": replay.handle, f"({type(launch).__name__}, one kernel launch)": lambda: launch(handle),
             "(stream as a Warp stream)": lambda: replay.stream(X),
             "(warp.Launch.launch)": lambda: launch.cmd.launch(stream)}
    if replay.graph:
        steps[f"  {type(replay.graph).__name__}"] = lambda: replay.graph(handle)
    steps["torch.cuda.synchronize"] = torch.cuda.synchronize
    try:
        import cupy
    except ImportError:
        cupy = None
    if cupy is not None:
        kernel = cupy.RawKernel(CUPY_KERNEL, "project")
        Xc, cc = cupy.asarray(X), cupy.asarray(cupy_camera(cams[0]))
        o = cupy.empty((n, 2), cupy.float32), cupy.empty(n, cupy.float32), cupy.empty(n, cupy.uint8)
        blocks = (n + 255) // 256
        steps["CuPy raw kernel call"] = lambda: kernel((blocks,), (256,), (Xc, cc, np.int64(n), *o))
    report.write(f"== replay steps, n={n:,}: median µs per call over {calls} calls (synchronised every 100)\n")
    for name, fn in steps.items():
        times = []
        for k in range(calls):
            t = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t)
            if k % 100 == 99:
                torch.cuda.synchronize()
        torch.cuda.synchronize()
        report.write(f"{name:28s} {statistics.median(times) * 1e6:7.2f}\n")


if __name__ == "__main__":
    sys.exit(main())
