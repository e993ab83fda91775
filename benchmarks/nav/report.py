"""Table and plot of the lost-in-space benchmark: warpcam.nav beside cedar-solve (tetra3) and tetra3rs.

    python benchmarks/nav/report.py [--results benchmarks/nav/results]

Reads ``warpcam.json`` and ``peers.json``, writes ``lost_in_space.md`` (table), ``summary.json`` and
``lost_in_space.png``. Errors are against the renderer's attitude: cross-boresight ``hypot(δθx, δθy)`` and roll
``δθz`` of the camera-frame error rotation; a solution more than 0.1° off counts as **wrong** (a misidentification;
right identifications are within a few arcminutes).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from warpcam.geometry import R_from_radec_roll
from warpcam.nav.wahba import attitude_error_rad

ARCSEC = np.pi / 180 / 3600
WRONG_ARCSEC = 360.0


def _summary(name, errors, times, n, cpu=None):
    e = np.array([x for x in errors if x is not None]) if any(x is not None for x in errors) else np.zeros((0, 3))
    cross = np.hypot(e[:, 0], e[:, 1]) if len(e) else np.zeros(0)
    wrong = int(np.sum(np.linalg.norm(e, axis=1) > WRONG_ARCSEC)) if len(e) else 0
    good = cross[np.linalg.norm(e, axis=1) <= WRONG_ARCSEC] if len(e) else cross
    ge = e[np.linalg.norm(e, axis=1) <= WRONG_ARCSEC] if len(e) else e
    t = np.array(times)
    return {"solver": name, "images": n, "solved": int(len(e) - wrong), "wrong": wrong,
            "solve_rate": (len(e) - wrong) / n,
            "cross_boresight_1sigma_arcsec": float(np.sqrt(np.mean(ge[:, 0] ** 2 + ge[:, 1] ** 2) / 2)) if len(ge)
            else None,
            "cross_boresight_median_arcsec": float(np.median(good)) if len(good) else None,
            "roll_1sigma_arcsec": float(np.sqrt(np.mean(ge[:, 2] ** 2))) if len(ge) else None,
            "time_median_s": float(np.median(t)), "time_p95_s": float(np.percentile(t, 95)),
            "time_max_s": float(t.max()), "cpu_median_s": float(np.median(cpu)) if cpu is not None else None}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default=str(Path(__file__).resolve().parent / "results"))
    args = ap.parse_args(argv)
    res = Path(args.results)
    ours = json.loads((res / "warpcam.json").read_text())
    peers = json.loads((res / "peers.json").read_text()) if (res / "peers.json").exists() else {}
    z = np.load(res / "centroids.npz")
    imgs = ours["images"]
    n = len(imgs)
    R_true = [z[f"R_{k}"] for k in range(n)]
    rows = [
        _summary("warpcam.nav lost-in-space (solve)", [r.get("lis_error_arcsec") for r in imgs],
                 [r["lis_s"] for r in imgs], n, [r["lis_cpu_s"] for r in imgs]),
        _summary("warpcam.nav lost-in-space (detect + solve)", [r.get("lis_error_arcsec") for r in imgs],
                 [r["lis_s"] + r["detect_s"] for r in imgs], n, [r["lis_cpu_s"] + r["detect_cpu_s"] for r in imgs]),
        _summary("warpcam.nav tracking, 1° prior (solve)", [r.get("track_error_arcsec") for r in imgs],
                 [r["track_s"] for r in imgs], n, [r["track_cpu_s"] for r in imgs]),
    ]
    peer_errs = {}
    if peers.get("tetra3"):
        errs = []
        for r in peers["tetra3"]:
            if r["solved"]:
                ra, dec, roll = r["ra_dec_roll"]
                errs.append((attitude_error_rad(R_from_radec_roll(ra, dec, roll), R_true[r["seed"]]) / ARCSEC).tolist())
            else:
                errs.append(None)
        peer_errs["tetra3 (cedar-solve)"] = errs
        rows.append(_summary("cedar-solve (tetra3), same centroids", errs, [r["time_s"] for r in peers["tetra3"]], n,
                             [r["cpu_s"] for r in peers["tetra3"]]))
    if peers.get("tetra3rs"):
        errs = []
        for r in peers["tetra3rs"]:
            if r["solved"] and not r["parity_flip"]:
                errs.append((attitude_error_rad(np.array(r["R"]), R_true[r["seed"]]) / ARCSEC).tolist())
            else:
                errs.append(None)
        peer_errs["tetra3rs"] = errs
        rows.append(_summary("tetra3rs, same centroids", errs, [r["time_s"] for r in peers["tetra3rs"]], n,
                             [r["cpu_s"] for r in peers["tetra3rs"]]))
    summary = {"machine": ours["machine"], "database": ours["db"], "peers": peers.get("versions", {}), "rows": rows}
    (res / "summary.json").write_text(json.dumps(summary, indent=1))

    def f(v, fmt):
        return "–" if v is None else format(v, fmt)

    lines = [f"# Lost in space on {n} warpcam star-tracker images ({ours['machine']})", "",
             "20° × 20°, 1024², Hipparcos-2 to mag 9, 12-bit sensor (shot, 6 e⁻ read, 20 e⁻/s dark, 20 ke⁻ full "
             "well), 0.2 s, PSF σ 1.1 px, 3 planet-like false stars + 5 hot pixels + a cosmic-ray streak per image, "
             "random attitudes. All solvers get the same centroids (warpcam.nav.centroid). Wrong: > 0.1° off.", "",
             f"warpcam pattern database: Hp ≤ {ours['db']['mag_limit']} (verification stars to Hp "
             f"{ours['db'].get('verification_mag_limit', ours['db']['mag_limit'])}), "
             f"{ours['db']['patterns']} patterns, "
             f"{ours['db']['pattern_stars']} pattern stars, built in {ours['db']['build_s']:.1f} s, "
             f"{ours['db']['file_bytes'] / 1e6:.1f} MB .npz, loaded in {ours['db']['load_s']:.2f} s.", "",
             "Times: wall clock per image, and process CPU time (all threads; the detection uses two). Other jobs "
             f"shared the machine (1-minute load average {min(r['load_average_1min'] for r in imgs):.1f}–"
             f"{max(r['load_average_1min'] for r in imgs):.1f} on 2 cores), so wall times are pessimistic; "
             "CPU times are closer to a quiet machine's wall time.", ""]
    for k, v in summary["peers"].items():
        lines.append(f"- {k}: {v}")
    lines += ["", "| solver | solved | wrong | cross-boresight 1σ (″) | median (″) | roll 1σ (″) | median time (s) | "
              "p95 (s) | max (s) | median CPU (s) |", "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| {r['solver']} | {r['solved']}/{r['images']} ({100 * r['solve_rate']:.1f} %) | {r['wrong']} | "
                     f"{f(r['cross_boresight_1sigma_arcsec'], '.2f')} | "
                     f"{f(r['cross_boresight_median_arcsec'], '.2f')} | "
                     f"{f(r['roll_1sigma_arcsec'], '.2f')} | {r['time_median_s']:.4f} | {r['time_p95_s']:.4f} | "
                     f"{r['time_max_s']:.4f} | {f(r['cpu_median_s'], '.4f')} |")
    (res / "lost_in_space.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return 0
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    sets = [("warpcam.nav LIS", [r.get("lis_error_arcsec") for r in imgs], [r["lis_s"] for r in imgs]),
            ("warpcam.nav tracking", None, [r["track_s"] for r in imgs])]
    if peers.get("tetra3"):
        sets.append(("tetra3 (cedar-solve)", peer_errs["tetra3 (cedar-solve)"], [r["time_s"] for r in peers["tetra3"]]))
    if peers.get("tetra3rs"):
        sets.append(("tetra3rs", peer_errs["tetra3rs"], [r["time_s"] for r in peers["tetra3rs"]]))
    for name, errs, times in sets:
        ax[1].hist(np.log10(np.maximum(times, 1e-5)), bins=40, histtype="step", label=name)
        if errs is not None:
            e = np.array([x for x in errs if x is not None])
            ax[0].scatter(e[:, 0], e[:, 1], s=6, label=name)
    ax[0].set_xlabel("δθx (″)")
    ax[0].set_ylabel("δθy (″)")
    ax[0].set_title("cross-boresight error (same centroids)")
    ax[0].set_xlim(-4, 4)
    ax[0].set_ylim(-4, 4)
    ax[0].legend()
    ax[0].set_aspect("equal")
    ax[1].set_xlabel("log10 wall time of the solve (s), loaded machine")
    ax[1].set_ylabel("images")
    ax[1].set_title(f"time per image ({ours['machine']})")
    ax[1].legend()
    fig.tight_layout()
    fig.savefig(res / "lost_in_space.png", dpi=120)
    return 0


if __name__ == "__main__":
    sys.exit(main())
