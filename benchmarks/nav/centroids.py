"""Centroid bias and scatter against the Cramér–Rao bound on warpcam PSF images, beside sep.

    python benchmarks/nav/centroids.py [--out benchmarks/nav/results/centroids.json]

400 stars on a grid at random sub-pixel offsets (pixel-integrated Gaussian PSF σ = 1 px, warpcam's splatter),
50 e⁻ sky, Poisson + 5 e⁻ read noise (warpcam's sensor model), 6 noise seeds per flux. warpcam.nav's Gaussian
fit and intensity-weighted centroids and sep's windowed centroids (``sep.winpos`` after ``sep.extract``) are
compared with the true positions; the CRB is that of the 5-parameter fit (x, y, F, σ, b).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from warpcam.nav.centroid import cramer_rao_xy, detect_stars
from warpcam.render.starfield import Sensor, apply_sensor, splat_gaussians

BKG_E, READ_E, SIZE, STEP = 50.0, 5.0, 512, 24


def _match(xy, uv):
    d = np.linalg.norm(xy[:, None] - uv[None], axis=2)
    j = d.argmin(axis=1)
    return j, d[np.arange(len(xy)), j] < 1.0


def main(argv=None) -> int:
    import sep

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "results" / "centroids.json"))
    args = ap.parse_args(argv)
    rng = np.random.default_rng(1)
    g = np.arange(20, SIZE - 20, STEP, dtype=float)
    X, Y = np.meshgrid(g, g)
    uv = np.column_stack([X.ravel(), Y.ravel()]) + rng.uniform(0, 1, (X.size, 2))
    rows = []
    for flux in (500.0, 1500.0, 8000.0, 50000.0):
        sig = splat_gaussians(uv, np.full(len(uv), flux), SIZE, SIZE, sigma_px=1.0, device="cpu")
        fit, mom, sp, crb, rep, times = [], [], [], [], [], []
        for seed in range(6):
            img, _ = apply_sensor(sig + np.float32(BKG_E), Sensor(read_noise_e=READ_E), exposure_s=1.0, seed=seed,
                                  device="cpu")
            t = time.perf_counter()
            s = detect_stars(img, k_sigma=5.0)
            times.append(time.perf_counter() - t)
            j, ok = _match(s.xy, uv)
            fit.append(s.xy[ok] - uv[j[ok]])
            mom.append(np.column_stack([s.x_moment_px, s.y_moment_px])[ok] - uv[j[ok]])
            c = np.array([cramer_rao_xy(*uv[k], flux, 1.0, np.sqrt(BKG_E + READ_E**2)) for k in j[ok]])
            crb.append(c)
            rep.append(np.column_stack([s.sigma_x_px, s.sigma_y_px])[ok] / c)
            data = img.astype(np.float64)
            b = sep.Background(data)
            objs = sep.extract(data - b, 5.0, err=b.globalrms)
            xw, yw, _ = sep.winpos(data - b, objs["x"], objs["y"], np.full(len(objs), 1.0))
            sxy = np.column_stack([xw, yw]) + 0.5  # sep: pixel centres at integers
            js, oks = _match(sxy, uv)
            sp.append(sxy[oks] - uv[js[oks]])
        fit, mom, sp, crb, rep = map(np.vstack, (fit, mom, sp, crb, rep))
        rms = lambda e: float(np.sqrt(np.mean(e**2)))  # noqa: E731
        rows.append({"flux_e": flux, "stars": len(fit) // 6, "detected_fraction": len(fit) / (6 * len(uv)),
                     "fit_bias_px": fit.mean(axis=0).tolist(), "fit_rms_px": rms(fit),
                     "fit_std_over_crb": (fit / crb).std(axis=0).tolist(), "crb_median_px": float(np.median(crb)),
                     "reported_sigma_over_crb_median": np.median(rep, axis=0).tolist(),
                     "moment_bias_px": mom.mean(axis=0).tolist(), "moment_rms_px": rms(mom),
                     "sep_winpos_bias_px": sp.mean(axis=0).tolist(), "sep_winpos_rms_px": rms(sp),
                     "sep_detected_fraction": len(sp) / (6 * len(uv)),
                     "detect_s_median_512px": float(np.median(times))})
        print(json.dumps(rows[-1]))
    Path(args.out).write_text(json.dumps({"machine": "this 2-core CPU", "psf_sigma_px": 1.0, "sky_e": BKG_E,
                                          "read_noise_e": READ_E, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
