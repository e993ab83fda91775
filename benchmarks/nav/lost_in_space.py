"""Lost-in-space and tracking on warpcam star-tracker images: solve rate, errors and time per image.

    python benchmarks/nav/lost_in_space.py [--n 200] [--out benchmarks/nav/results]

Renders ``--n`` images at random attitudes (benchmarks/nav/scenes.py: 20° × 20°, 1024², Hipparcos-2 to mag 9,
12-bit sensor with shot, read and dark noise and saturation, three planet-like false stars, five hot pixels and
a cosmic-ray streak), detects and centroids the stars, and solves them

- lost in space with warpcam.nav (pattern and verification stars to Hp 6.0, built once, saved
  and loaded),
- in tracking mode from a prior 1° off (random axis),

and writes per-image results to ``<out>/warpcam.json`` and the centroids to ``<out>/centroids.npz`` for the
peers (benchmarks/nav/peers.py, run in its own venv with cedar-solve and tetra3rs). The table and plot come
from benchmarks/nav/report.py.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from scenes import EPOCH, FOV_DEG, HEIGHT, PSF_SIGMA_PX, SENSOR, WIDTH, render_scene
from warpcam.data import load_hipparcos
from warpcam.nav.centroid import detect_stars
from warpcam.nav.starid import PatternDatabase, build_pattern_database, solve_lost_in_space, track
from warpcam.nav.wahba import R_from_quaternion, attitude_error_rad

DB_MAG = 6.0
VERIFY_MAG = 6.0  # 7.0 was tried: 0.47″ either way over 200 images, the covariance less consistent
ARCSEC = np.pi / 180 / 3600


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "results"))
    ap.add_argument("--db", default="/tmp/warpcam_nav_patterns.npz", help="pattern database file (not committed)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cat = load_hipparcos()
    t = time.perf_counter()
    db = build_pattern_database(cat, FOV_DEG, DB_MAG, verification_mag_limit=VERIFY_MAG, epoch_jyear=EPOCH)
    t_build = time.perf_counter() - t
    db.save(args.db)
    t = time.perf_counter()
    db = PatternDatabase.load(args.db)
    t_load = time.perf_counter() - t
    bright = db.star_vectors[db.star_mag <= db.mag_limit]  # tracking: the pattern-magnitude stars
    rng = np.random.default_rng(12345)
    rows, cents = [], {}
    for seed in range(args.n):
        sc = render_scene(cat, seed)
        c0, t0 = time.process_time(), time.perf_counter()
        st = detect_stars(sc.adu, gain_e_per_adu=SENSOR.gain, saturation=2**SENSOR.bit_depth - 1,
                          psf_sigma_px=PSF_SIGMA_PX, max_stars=80)
        c1, t1 = time.process_time(), time.perf_counter()
        sigma = np.nan_to_num(st.sigma_px, nan=0.5)
        sol = solve_lost_in_space(st.xy, sc.camera.K, WIDTH, HEIGHT, db, centroid_sigma_px=sigma)
        c2, t2 = time.process_time(), time.perf_counter()
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        half = np.radians(1.0) / 2  # prior 1° off about a random axis
        R0 = R_from_quaternion(np.append(-np.sin(half) * axis, np.cos(half))) @ sc.camera.R
        c3, t3 = time.process_time(), time.perf_counter()
        tr = track(st.xy, sc.camera.K, WIDTH, HEIGHT, bright, R0, centroid_sigma_px=sigma)
        c4, t4 = time.process_time(), time.perf_counter()
        row = {"seed": seed, "ra_dec_roll_true": sc.ra_dec_roll, "stars_on_image": len(sc.truth_xy),
               "detections": len(st), "detect_s": t1 - t0, "lis_s": t2 - t1, "track_s": t4 - t3,
               "detect_cpu_s": c1 - c0, "lis_cpu_s": c2 - c1, "track_cpu_s": c4 - c3,
               "load_average_1min": os.getloadavg()[0],
               "lis_status": sol.status, "patterns_tried": sol.patterns_tried, "lis_matches": len(sol.matched_image),
               "track_status": tr.status, "track_matches": len(tr.matched_image),
               "prior_error_deg": float(np.degrees(np.linalg.norm(attitude_error_rad(R0, sc.camera.R))))}
        for name, s in (("lis", sol), ("track", tr)):
            if s.R is not None:
                e = attitude_error_rad(s.R, sc.camera.R) / ARCSEC
                row[f"{name}_error_arcsec"] = e.tolist()
                row[f"{name}_sigma_arcsec"] = (np.sqrt(np.diag(s.covariance_rad2)) / ARCSEC).tolist()
        rows.append(row)
        cents[f"xy_{seed}"] = st.xy
        cents[f"flux_{seed}"] = st.flux
        cents[f"R_{seed}"] = sc.camera.R
        print(f"{seed:3d} {sol.status:9s} {row.get('lis_error_arcsec', '-')} detect {t1 - t0:.3f} s "
              f"LIS {t2 - t1:.3f} s track {1e3 * (t4 - t3):.1f} ms", flush=True)
    np.savez_compressed(out / "centroids.npz", K=sc.camera.K, width=WIDTH, height=HEIGHT, fov_deg=FOV_DEG, n=args.n,
                        **cents)
    meta = {"machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores (this 2-core CPU)",
            "db": {"mag_limit": DB_MAG, "verification_mag_limit": VERIFY_MAG, "fov_deg": FOV_DEG,
                   "patterns": len(db), "stars": len(db.star_vectors),
                   "pattern_stars": int(db.pattern_star.sum()), "build_s": t_build, "load_s": t_load,
                   "file_bytes": os.path.getsize(args.db)},
            "images": rows}
    (out / "warpcam.json").write_text(json.dumps(meta, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
