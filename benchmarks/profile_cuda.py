"""Where a whole CUDA call's time goes beyond its kernel (issue 16's whole-call goal): cProfile of back-to-back
``wc.Projector`` and ``wc.project`` calls on device-resident PyTorch points, beside the kernel timed with CUDA events.

    python benchmarks/profile_cuda.py [--n 1e7] [--calls 200] [--out DIR]

Prints the top functions by own time per call and writes ``profile_cuda.txt`` to ``--out``.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=float, default=1e7)
    ap.add_argument("--calls", type=int, default=200)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    import torch
    from run import scene

    import warpcam as wc

    n = int(args.n)
    X_np, cams = scene(n, 1)
    X = torch.from_numpy(X_np).cuda()
    proj = wc.Projector(cams[0], device="cuda:0", reuse_outputs=True)
    report = io.StringIO()
    for name, fn in (("Projector", lambda: proj(X)), ("wc.project", lambda: wc.project(X, cams[0]))):
        for _ in range(20):
            fn()
        torch.cuda.synchronize()
        t = time.perf_counter()
        for _ in range(args.calls):
            fn()
        torch.cuda.synchronize()
        wall = (time.perf_counter() - t) / args.calls
        prof = cProfile.Profile()
        prof.enable()
        for _ in range(args.calls):
            fn()
        torch.cuda.synchronize()
        prof.disable()
        s = io.StringIO()
        pstats.Stats(prof, stream=s).sort_stats("tottime").print_stats(25)
        report.write(f"== {name}: n={n:,}, {wall * 1e6:.1f} µs per call (wall, back to back, no profiler)\n")
        report.write(s.getvalue())
    print(report.getvalue())
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "profile_cuda.txt").write_text(report.getvalue())
    return 0


if __name__ == "__main__":
    sys.exit(main())
