"""Where a whole CUDA call's time goes beyond its kernel (issue 16's whole-call goal): cProfile of back-to-back
``wc.Projector`` and ``wc.project`` calls on device-resident PyTorch points, and, at the smallest size, the
Projector's replay taken apart (each step timed on its own) beside CuPy's raw-kernel call and a synchronize.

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


def replay_steps(torch, wc, scene, n: int, report, calls: int = 2000) -> None:
    """Median µs per call of each step of a Projector replay, of CuPy's raw-kernel call and of a synchronize."""
    from run import CUPY_KERNEL, cupy_camera

    X_np, cams = scene(n, 1)
    X = torch.from_numpy(X_np).cuda()
    proj = wc.Projector(cams[0], device="cuda:0", reuse_outputs=True)
    proj(X)
    proj(X)
    replay = proj._replay
    stream = replay.stream(X)
    launch = replay.launches[0]  # a DirectLaunch where this Warp's launcher is the one it knows
    steps = {"Projector call (replay)": lambda: proj(X), "  launches_for": lambda: replay.launches_for(X),
             "  stream": lambda: replay.stream(X), f"  {type(launch).__name__}": lambda: launch(stream)}
    if hasattr(launch, "cmd"):
        steps["  (warp.Launch.launch)"] = lambda: launch.cmd.launch(stream)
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
