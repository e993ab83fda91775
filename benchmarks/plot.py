"""Plot the benchmark JSON (benchmarks/results/*/bench_*.json from benchmarks/run.py): throughput and latency against
N, one camera, every implementation that ran (skipped peers are left out, never drawn as zero).

    python benchmarks/plot.py   → benchmarks/results/throughput.png (one row of two panels per device)
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

HERE = Path(__file__).parent / "results"


def series(cases: list[dict], m: int = 1) -> dict[str, list[tuple[int, float]]]:
    """(N, median seconds) per implementation of the "project" group with ``m`` cameras."""
    out: dict[str, list[tuple[int, float]]] = {}
    for c in cases:
        if c.get("group") == "project" and c.get("m") == m and "median_s" in c:
            out.setdefault(c["impl"], []).append((c["n"], c["median_s"]))
    return {k: sorted(v) for k, v in out.items()}


def main() -> int:
    runs = [(p.parent.name, json.loads(p.read_text())) for p in sorted(HERE.glob("*/bench_*.json"))]
    if not runs:
        print("no results under", HERE)
        return 1
    fig, axes = plt.subplots(len(runs), 2, figsize=(13, 4.8 * len(runs)), squeeze=False)
    colors = plt.get_cmap("tab20").colors
    for (name, r), (ax_t, ax_l) in zip(runs, axes, strict=True):
        for k, (impl, pts) in enumerate(series(r["cases"]).items()):
            n = [p[0] for p in pts]
            t = [p[1] for p in pts]
            style = "-" if impl.startswith("warpcam") else "--"
            color = colors[k % len(colors)]
            ax_t.plot(n, [a / b / 1e6 for a, b in zip(n, t, strict=True)], style, marker="o", ms=3, label=impl,
                      color=color)
            ax_l.plot(n, [b * 1e6 for b in t], style, marker="o", ms=3, label=impl, color=color)
        for ax, ylabel in ((ax_t, "points per second (millions)"), (ax_l, "time per call (µs)")):
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("points N (one camera)")
            ax.set_ylabel(ylabel)
            ax.grid(True, which="both", alpha=0.3)
        ax_t.set_title(f"{name} ({r.get('date', '')}): throughput, project + cull")
        ax_l.set_title(f"{name}: latency (median, device synchronised)")
        ax_t.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    out = HERE / "throughput.png"
    fig.savefig(out, dpi=110)
    print("wrote", out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
