"""A short CUDA check of compaction on device-resident points (one camera, compact=True, reused outputs): the
whole call beside the dense Projector call, medians of CUDA-synchronised wall times. Writes compact_check.json.

    python benchmarks/gpu_compact_check.py [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, default=Path("."))
    args = ap.parse_args()
    import numpy as np
    import torch
    from run import scene

    import warpcam as wc

    rows = []
    for n in (10**7, 10**8):
        X_np, cams = scene(n, 1)
        X = torch.from_numpy(X_np).cuda()
        proj = wc.Projector(cams[0], device="cuda:0", reuse_outputs=True)

        def timed(fn, k=20):
            for _ in range(3):
                fn()
            ts = []
            for _ in range(k):
                torch.cuda.synchronize()
                t = time.perf_counter()
                fn()
                torch.cuda.synchronize()
                ts.append(time.perf_counter() - t)
            return statistics.median(ts)

        dense = timed(lambda proj=proj, X=X: proj(X))
        compact = timed(lambda proj=proj, X=X: proj(X, compact=True))
        c = proj(X, compact=True)
        ref = np.flatnonzero(proj(X).culled[0].cpu().numpy() == 0)
        same = bool(np.array_equal(c.point_index.cpu().numpy(), ref))
        rows.append({"n": n, "dense_s": dense, "compact_out_s": compact, "ratio": compact / dense,
                     "indices_equal_dense_nonzero": same, "visible": len(ref)})
        print(json.dumps(rows[-1]), flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "compact_check.json").write_text(json.dumps({"device": torch.cuda.get_device_name(), "rows": rows},
                                                            indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
