"""Write the performance tables of docs/performance.md and README.md from the benchmark JSON, so they cannot drift.

    python benchmarks/tables.py          rewrite the generated blocks in place
    python benchmarks/tables.py --check  exit 1 when a generated block differs from the JSON

The blocks sit between ``<!-- tables:NAME begin -->`` and ``<!-- tables:NAME end -->`` markers; everything else in
the two files is left alone. Every ratio is taken within one run (one JSON file).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"


def load(pattern: str) -> tuple[str, dict] | None:
    paths = sorted(RESULTS.glob(pattern))
    return (paths[0].parent.name, json.loads(paths[0].read_text())) if paths else None


def index(cases: list[dict]) -> dict:
    return {(c["group"], c["impl"], c["n"], c["m"]): c for c in cases}


def t_of(ix, group, impl, n, m):
    c = ix.get((group, impl, n, m))
    return None if c is None or "median_s" not in c else c["median_s"]


def fmt_time(t: float | None) -> str:
    if t is None:
        return "–"
    if t < 1e-3:
        return f"{t * 1e6:.1f} µs"
    if t < 1:
        return f"{t * 1e3:.2f} ms"
    return f"{t:.2f} s"


def fmt_rate(n: int, m: int, t: float | None) -> str:
    if t is None:
        return "–"
    r = n * m / t / 1e6
    return f"{r:,.0f}" if r >= 10 else f"{r:.2g}"


def exp(n: int) -> str:
    k = len(str(n)) - 1
    return f"10^{k}" if n == 10**k else f"{n:,}"


def skipped_note(cases, impls) -> str:
    notes = {}
    for c in cases:
        if c["impl"] in impls and "skipped" in c:
            notes.setdefault(c["impl"], c["skipped"])
    return "; ".join(f"{k}: skipped ({v})" for k, v in sorted(notes.items()))


CPU_IMPLS = ["warpcam Projector", "warpcam Projector 1 thread", "warpcam plain", "warpcam plain 1 thread",
             "warpcam out=", "numba float32", "numba float64", "NumPy", "NumPy out=", "PyTorch", "PyTorch compile",
             "OpenCV projectPoints"]


def cpu_tables(name: str, r: dict) -> dict[str, str]:
    ix = index(r["cases"])
    sizes = sorted({c["n"] for c in r["cases"] if c["group"] == "project" and c["m"] == 1})
    head = (f"Measured {r['date']} on `{name}` ({r['cores']} cores, {r['processor']}, NumPy {r['numpy']}, Warp "
            f"{r['warp']}{', PyTorch ' + r['torch'] if 'torch' in r else ''}; `{r.get('command', 'a partial run')}`, "
            f"`benchmarks/results/{name}/bench_cpu.json`). Copy bandwidth in the same process: "
            f"{r['copy_bandwidth_GBps_start']:.1f} GB/s before, {r['copy_bandwidth_GBps_end']:.1f} GB/s after. "
            "Medians after warm-up; the machine is shared and noisy, so compare within a column.")
    rows = ["| one camera, M points/s | " + " | ".join(exp(n) for n in sizes) + " |",
            "| --- |" + " --- |" * len(sizes)]
    for impl in CPU_IMPLS:
        cells = [fmt_rate(n, 1, t_of(ix, "project", impl, n, 1)) for n in sizes]
        if any(c != "–" for c in cells):
            rows.append(f"| {impl} | " + " | ".join(cells) + " |")
    for peer in ("numba float32", "NumPy", "PyTorch"):
        cells = []
        for n in sizes:
            a, b = t_of(ix, "project", "warpcam Projector", n, 1), t_of(ix, "project", peer, n, 1)
            cells.append("–" if a is None or b is None else f"{b / a:.2f} ×")
        if any(c != "–" for c in cells):
            rows.append(f"| warpcam Projector vs {peer} (speed ratio) | " + " | ".join(cells) + " |")
    lat = ["| latency at 10^3 points, one camera | median |", "| --- | --- |"]
    for impl in CPU_IMPLS:
        t = t_of(ix, "project", impl, 1000, 1)
        if t is not None:
            lat.append(f"| {impl} | {fmt_time(t)} |")
    bw = []
    for impl in ("warpcam Projector", "warpcam out=", "warpcam plain"):
        c = ix.get(("project", impl, 10**7, 1))
        if c and "GBps" in c:
            bw.append(f"{impl} {c['GBps']:.1f} GB/s = {c['GBps'] / r['copy_bandwidth_GBps']:.0%}")
    bw_text = ("At 10^7 points (25 bytes a point) against the copy bandwidth of the same process: "
               + "; ".join(bw) + ".") if bw else ""
    m64 = sorted({c["n"] for c in r["cases"] if c["group"] == "project" and c["m"] == 64})
    many = ["| 64 cameras, M camera·points/s | " + " | ".join(exp(n) for n in m64) + " |",
            "| --- |" + " --- |" * len(m64)]
    for impl in CPU_IMPLS:
        cells = [fmt_rate(n, 64, t_of(ix, "project", impl, n, 64)) for n in m64]
        if any(c != "–" for c in cells):
            many.append(f"| {impl} | " + " | ".join(cells) + " |")
    whole = ["| whole call | cameras | N | time | vs the dense Projector call (reused outputs) |",
             "| --- | --- | --- | --- | --- |"]
    for c in r["cases"]:
        if c["group"] == "whole" and "median_s" in c and c["impl"] != "dense Projector out":
            base = t_of(ix, "whole", "dense Projector out", c["n"], c["m"])
            ratio = "–" if base is None else f"{c['median_s'] / base:.2f} ×"
            whole.append(f"| {c['impl']} | {c['m']} | {exp(c['n'])} | {fmt_time(c['median_s'])} | {ratio} |")
    for c in r["cases"]:
        if c["group"] == "whole" and c["impl"] == "dense Projector out":
            whole.append(f"| dense Projector out (the base) | {c['m']} | {exp(c['n'])} | {fmt_time(c['median_s'])}"
                         " | 1 |")
    star = [f"`wc.render_starfield` 1024², {c['n']:,} catalog stars: {fmt_time(c['median_s'])}"
            for c in r["cases"] if c["group"] == "starfield" and "median_s" in c]
    notes = skipped_note(r["cases"], CPU_IMPLS)
    body = "\n".join([head, "", *rows, "", *lat, "", bw_text, "", *many, "", *whole, "", "; ".join(star) + ".",
                      "", notes and f"Skipped: {notes}."]).strip() + "\n"
    summary = cpu_summary(name, r, ix, sizes)
    return {"cpu": body, "cpu-summary": summary}


def cpu_summary(name: str, r: dict, ix: dict, sizes: list[int]) -> str:
    def ratio(impl, peer, n):
        a, b = t_of(ix, "project", impl, n, 1), t_of(ix, "project", peer, n, 1)
        return None if a is None or b is None else b / a

    lines = [f"On `{name}` ({r['date']}, one run, `benchmarks/results/{name}/bench_cpu.json`):"]
    t = {impl: t_of(ix, "project", impl, 1000, 1) for impl in ("warpcam Projector 1 thread", "warpcam plain",
                                                                "NumPy", "numba float32", "PyTorch")}
    lines.append("- 10^3 points, one camera: " + ", ".join(f"{k} {fmt_time(v)}" for k, v in t.items() if v) + ".")
    nb = [f"{exp(n)}: {ratio('warpcam Projector', 'numba float32', n):.2f} ×" for n in sizes
          if ratio("warpcam Projector", "numba float32", n)]
    lines.append("- warpcam Projector vs numba (parallel, float32) throughput: " + ", ".join(nb) + ".")
    npr = [f"{exp(n)}: {ratio('warpcam Projector', 'NumPy', n):.1f} ×" for n in sizes
           if ratio("warpcam Projector", "NumPy", n)]
    lines.append("- vs NumPy: " + ", ".join(npr) + ".")
    c = ix.get(("project", "warpcam Projector", 10**7, 1))
    if c and "GBps" in c:
        lines.append(f"- 10^7 points with reused outputs: {c['GBps']:.1f} GB/s, "
                     f"{c['GBps'] / r['copy_bandwidth_GBps']:.0%} of the copy bandwidth measured in the run.")
    for impl in ("compact", "compact out=", "zbuffer", "zbuffer out="):
        parts = []
        for n in (10**6, 10**7):
            a, b = t_of(ix, "whole", impl, n, 1), t_of(ix, "whole", "dense Projector out", n, 1)
            if a and b:
                parts.append(f"{exp(n)}: {a / b:.2f} ×")
        if parts:
            lines.append(f"- `{impl}` whole call vs the dense call, one camera: " + ", ".join(parts) + ".")
    return "\n".join(lines) + "\n"


def gpu_tables(name: str, r: dict) -> dict[str, str]:
    ix = index(r["cases"])
    cmd = r.get("command", "a partial run")
    head = (f"Measured {r['date']} on the lent **{r['device']}** (Warp {r['warp']}, PyTorch {r['torch']}, NumPy "
            f"{r['numpy']}; `{cmd}`, `benchmarks/results/{name}/bench_cuda.json`), device-to-device copy "
            f"of 1 GiB at {r['copy_bandwidth_GBps']:,.0f} GB/s in the same run, float32 points already on the GPU. "
            "Kernel and 'events' rows: median over repeats of 10 back-to-back calls between CUDA events; the others "
            "wall-clock per call with the device synchronised.")
    out = [head, ""]
    for m in (1, 64):
        sizes = sorted({c["n"] for c in r["cases"] if c["group"] == "project" and c["m"] == m and "median_s" in c})
        if not sizes:
            continue
        out += [f"| {m} camera{'s' if m > 1 else ''} | " + " | ".join(exp(n) for n in sizes) + " |",
                "| --- |" + " --- |" * len(sizes)]
        for impl in ("warpcam kernel", "warpcam Projector (events)", "warpcam plain (events)", "warpcam Projector",
                     "warpcam plain", "PyTorch", "PyTorch compile", "CuPy raw kernel", "CuPy arrays"):
            cells = [fmt_time(t_of(ix, "project", impl, n, m)) for n in sizes]
            if any(c != "–" for c in cells):
                out.append(f"| {impl} | " + " | ".join(cells) + " |")
        frac = [(lambda c: "–" if c is None else f"{c['fraction_of_copy']:.0%}")(ix.get(("project", "warpcam kernel",
                                                                                     n, m))) for n in sizes]
        out.append("| kernel, of the copy bandwidth | " + " | ".join(frac) + " |")
        for impl in ("warpcam Projector (events)", "warpcam plain (events)"):
            cells = []
            for n in sizes:
                c = ix.get(("project", impl, n, m))
                cells.append("–" if c is None else f"{c['vs_kernel']:.2f} ×")
            out.append(f"| {impl} / kernel | " + " | ".join(cells) + " |")
        for peer in ("PyTorch", "PyTorch compile", "CuPy raw kernel"):
            cells = []
            for n in sizes:
                a, b = t_of(ix, "project", "warpcam kernel", n, m), t_of(ix, "project", peer, n, m)
                cells.append("–" if a is None or b is None else f"{b / a:.1f} ×")
            if any(c != "–" for c in cells):
                out.append(f"| kernel vs {peer} (speed ratio) | " + " | ".join(cells) + " |")
        out.append("")
    whole = [c for c in r["cases"] if c["group"] == "whole" and "median_s" in c]
    if whole:
        out += ["| whole call | cameras | N | time | vs the dense Projector call |", "| --- | --- | --- | --- | --- |"]
        for c in whole:
            base = t_of(ix, "whole", "dense Projector out", c["n"], c["m"])
            out.append(f"| {c['impl']} | {c['m']} | {exp(c['n'])} | {fmt_time(c['median_s'])} | "
                       f"{'–' if not base else format(c['median_s'] / base, '.2f') + ' ×'} |")
        out.append("")
    errs = [c["max_uv_err_px_vs_float64"] for c in r["cases"] if "max_uv_err_px_vs_float64" in c]
    if errs:
        out.append(f"Max uv error of that run against the float64 reference (samples of every size): "
                   f"{max(errs):.1e} px.")
    notes = skipped_note(r["cases"], {c["impl"] for c in r["cases"]})
    if notes:
        out.append(f"Skipped: {notes}.")
    return {"gpu": "\n".join(out).strip() + "\n"}


def ratio_table(name: str, r: dict) -> str:
    """The interleaved-rounds ratios (benchmarks/run.py --ratios): median and range over the rounds."""
    import statistics

    def cell(v):
        return f"{statistics.median(v):.2f} ({min(v):.2f}–{max(v):.2f})"

    rows = r["rows"]
    impls = [k for k in rows[0]["ratios"] if k != "warpcam Projector"]
    for row in rows[1:]:
        impls += [k for k in row["ratios"] if k not in impls and k != "warpcam Projector"]
    out = [f"Interleaved rounds ({r['date']}, `{name}`, {r['rounds']} rounds, `{r.get('command', '')}`, "
           f"`benchmarks/results/{name}/ratios_cpu.json`): in each round every implementation is timed back to "
           "back, so a load spike from other jobs hits them alike. Each cell: the time of the implementation over "
           "the time of `wc.Projector` (default threads, reused outputs) in the same round — median (range) over "
           "the rounds; above 1 means warpcam is faster.", "",
           "| time / time of warpcam Projector | " + " | ".join(exp(row["n"]) for row in rows) + " |",
           "| --- |" + " --- |" * len(rows)]
    for k in impls:
        out.append(f"| {k} | " + " | ".join(cell(row["ratios"][k]) if k in row["ratios"] else "–" for row in rows)
                   + " |")
    out.append("| warpcam Projector, median time | " + " | ".join(
        fmt_time(statistics.median(row["times_s"]["warpcam Projector"])) for row in rows) + " |")
    for row in rows:
        if "fraction_of_copy" in row:
            f = row["fraction_of_copy"]
            out.append("")
            out.append(f"At {exp(row['n'])} points the Projector moves {statistics.median(f):.0%} "
                       f"({min(f):.0%}–{max(f):.0%}) of the copy bandwidth measured in the same rounds (25 bytes a "
                       "point; the row 'copy 512 MB': a NumPy copy of 256 MB, 512 MB read and written).")
            ratios = row["ratios"]
            for k in ("Warp data-only kernel", "Warp data-only kernel 2 threads"):
                if k in ratios:
                    v = ratios[k]
                    out.append(f"{k} (the same 25 bytes a point in four streams, no arithmetic: "
                               "`benchmarks/warp_ceiling.py`): its time over the Projector's "
                               f"{statistics.median(v):.2f} ({min(v):.2f}–{max(v):.2f}).")
    if r.get("skipped"):
        out.append("Skipped: " + "; ".join(f"{k}: {v}" for k, v in r["skipped"].items()) + ".")
    return "\n".join(out) + "\n"


def blocks() -> dict[str, str]:
    out = {}
    ratios = load("cpu-*/ratios_cpu.json")
    if ratios:
        out["ratios"] = ratio_table(*ratios)
    cpu = load("cpu-*/bench_cpu.json")
    if cpu:
        out.update(cpu_tables(*cpu))
    gpu = [(json.loads(p.read_text()), p.parent.name) for p in sorted(RESULTS.glob("*/bench_cuda.json"))]
    if gpu:  # the newest run (by its date, then the card's name)
        r, name = max(gpu, key=lambda g: (g[0].get("date", ""), g[1]))
        out.update(gpu_tables(name, r))
    return out


def apply(text: str, generated: dict[str, str]) -> str:
    for name, body in generated.items():
        pat = re.compile(rf"(<!-- tables:{re.escape(name)} begin -->\n).*?(<!-- tables:{re.escape(name)} end -->)",
                         re.S)
        text = pat.sub(lambda m, body=body: m.group(1) + body + m.group(2), text)
    return text


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true")
    args = ap.parse_args()
    generated = blocks()
    stale = []
    for path in (ROOT / "docs" / "performance.md", ROOT / "README.md"):
        text = path.read_text()
        new = apply(text, generated)
        if new != text:
            stale.append(path)
            if not args.check:
                path.write_text(new)
                print("updated", path.relative_to(ROOT))
    if args.check and stale:
        print("stale generated tables:", ", ".join(str(p.relative_to(ROOT)) for p in stale))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
