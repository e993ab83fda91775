"""Plot benchmark JSON (benchmarks/results/*/project_*.json) into benchmarks/results/throughput.png."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

HERE = Path(__file__).parent / "results"


def main() -> int:
    rows = []
    for path in sorted(HERE.glob("*/project_*.json")):
        r = json.loads(path.read_text())
        dev = path.parent.name.replace("NVIDIA_", "").split("_")[0]  # "H100", "cpu-2core"
        if r.get("device") == "cpu":
            rows += [(f"{dev}\nNumPy", r["numpy_Mpts_per_s"]),
                     (f"{dev}\nwarpcam 1 thread", r["warpcam_1thread_Mpts_per_s"]),
                     (f"{dev}\nwarpcam {r['cores']} threads", r[f"warpcam_{r['cores']}thread_Mpts_per_s"]),
                     (f"{dev}\nwarpcam, out=", r["warpcam_reused_out_Mpts_per_s"])]
        else:
            for key in sorted(k for k in r if k.startswith("cams_")):
                m = key.split("_")[1]
                c = r[key]
                n_pts = r["n_points"] * int(m)
                rows += [(f"{dev}\nPyTorch, {m} cams", n_pts / (c["torch_ms"] / 1e3) / 1e6),
                         (f"{dev}\nwarpcam, {m} cams", c["kernel_Mpts_per_s"])]
    if not rows:
        print("no results under", HERE)
        return 1
    fig, ax = plt.subplots(figsize=(max(6, 1.3 * len(rows)), 4.5))
    ax.bar(range(len(rows)), [v for _, v in rows], color="#3b7dd8")
    ax.set_xticks(range(len(rows)), [k for k, _ in rows], fontsize=7)
    ax.set_yscale("log")
    ax.set_ylabel("projected + culled points per second (millions)")
    ax.set_title("wc.project: project + cull, float32 points (benchmarks/run.py)")
    for i, (_, v) in enumerate(rows):
        ax.text(i, v, f"{v:,.0f}", ha="center", va="bottom", fontsize=7)
    fig.tight_layout()
    out = HERE / "throughput.png"
    fig.savefig(out, dpi=120)
    print("wrote", out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
