"""Peers on the same centroids: cedar-solve (tetra3) and tetra3rs. Run in their own venv, never the project's:

    python3 -m venv /tmp/cedar_venv && /tmp/cedar_venv/bin/pip install cedar-solve tetra3rs
    /tmp/cedar_venv/bin/python benchmarks/nav/peers.py [--results benchmarks/nav/results]

Reads ``centroids.npz`` (benchmarks/nav/lost_in_space.py) and writes ``peers.json``: per image and solver, the
status, the wall time of the solve call, and the attitude as (RA, Dec, roll) or a rotation matrix. Imports
neither warpcam nor anything of the project's.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default=str(Path(__file__).resolve().parent / "results"))
    args = ap.parse_args(argv)
    res = Path(args.results)
    z = np.load(res / "centroids.npz")
    n, W, H, fov = int(z["n"]), int(z["width"]), int(z["height"]), float(z["fov_deg"])
    out = {"tetra3": [], "tetra3rs": []}
    versions = {}
    try:
        import tetra3

        t3 = tetra3.Tetra3("default_database")
        from importlib.metadata import version

        versions["tetra3"] = f"cedar-solve {version('cedar-solve')}, default_database (FOV 10-30°, hip_main ≤ 8.0)"
    except ImportError:
        t3 = None
    try:
        import tetra3rs

        t = time.perf_counter()
        db = tetra3rs.SolverDatabase.generate_from_gaia(max_fov_deg=fov, epoch_proper_motion_year=2026.0)
        versions["tetra3rs"] = (f"tetra3rs {tetra3rs.__version__}, bundled Gaia database for a {fov}° FOV "
                                f"({db.num_patterns} patterns, built in {time.perf_counter() - t:.2f} s)")
    except ImportError:
        db = None
    for k in range(n):
        xy = z[f"xy_{k}"]
        if t3 is not None:
            c, t = time.process_time(), time.perf_counter()
            r = t3.solve_from_centroids(xy[:, ::-1], (H, W), fov_estimate=fov, fov_max_error=0.5)
            dt, dc = time.perf_counter() - t, time.process_time() - c
            out["tetra3"].append({"seed": k, "time_s": dt, "cpu_s": dc, "solved": r.get("RA") is not None,
                                  "ra_dec_roll": [r.get("RA"), r.get("Dec"), r.get("Roll")],
                                  "matches": r.get("Matches")})
        if db is not None:
            c, t = time.process_time(), time.perf_counter()
            r = db.solve_from_centroids(xy - np.array([W / 2, H / 2]), fov_estimate_deg=fov, image_width=W,
                                        image_height=H)
            dt, dc = time.perf_counter() - t, time.process_time() - c
            ok = bool(r)
            out["tetra3rs"].append({"seed": k, "time_s": dt, "cpu_s": dc, "solved": ok,
                                    "R": np.asarray(r.rotation_matrix_icrs_to_camera).tolist() if ok else None,
                                    "parity_flip": bool(r.parity_flip) if ok else None,
                                    "matches": int(r.num_matches) if ok else 0})
        print(k, {s: v[-1]["solved"] for s, v in out.items() if v}, flush=True)
    (res / "peers.json").write_text(json.dumps({"versions": versions, **out}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
