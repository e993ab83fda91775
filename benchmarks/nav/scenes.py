"""Star-tracker test images for the navigation benchmarks and tests: Hipparcos-2 through a 20° 1024² camera,
full sensor noise, and a few false stars (planet-like point sources, hot pixels, a cosmic-ray streak)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from warpcam.geometry import radec_roll_from_R, star_tracker_camera
from warpcam.render.starfield import Sensor, apply_sensor, render_starfield, splat_gaussians

FOV_DEG, WIDTH, HEIGHT, PITCH_UM = 20.0, 1024, 1024, 5.5
EPOCH = 2026.0
EXPOSURE_S, PSF_SIGMA_PX = 0.2, 1.1
SENSOR = Sensor(read_noise_e=6.0, dark_current_e_s=20.0, full_well_e=20_000.0, bit_depth=12)


@dataclass
class Scene:
    adu: np.ndarray
    camera: object
    truth_xy: np.ndarray
    truth_ids: np.ndarray
    false_xy: np.ndarray
    ra_dec_roll: tuple


def random_attitude(rng) -> tuple[float, float, float]:
    """A uniformly random boresight on the sphere and roll."""
    v = rng.normal(size=3)
    v /= np.linalg.norm(v)
    return float(np.degrees(np.arctan2(v[1], v[0])) % 360), float(np.degrees(np.arcsin(v[2]))), float(
        rng.uniform(-180, 180))


def render_scene(catalog, seed: int, attitude=None, n_false: int = 3, n_hot: int = 5) -> Scene:
    rng = np.random.default_rng(seed)
    ra, dec, roll = random_attitude(rng) if attitude is None else attitude
    cam = star_tracker_camera(FOV_DEG, WIDTH, HEIGHT, PITCH_UM, ra, dec, roll)
    sf = render_starfield(catalog, cam, epoch_jyear=EPOCH, exposure_s=EXPOSURE_S, psf_sigma_px=PSF_SIGMA_PX,
                          mag_limit=9.0, device="cpu")
    sig = sf.signal_e.copy()
    false_xy = rng.uniform(20, WIDTH - 20, (n_false, 2))
    flux = 2.0e6 * EXPOSURE_S * 10 ** (-0.4 * rng.uniform(0.0, 4.0, n_false))  # planets of mag 0..4
    sig += splat_gaussians(false_xy, flux, WIDTH, HEIGHT, sigma_px=PSF_SIGMA_PX, device="cpu")
    hot = rng.integers(0, WIDTH, (n_hot, 2))
    sig[hot[:, 1], hot[:, 0]] += 5000.0
    x0, y0 = rng.integers(100, WIDTH - 100, 2)  # a cosmic-ray streak, 12 px long
    for k in range(12):
        sig[y0 + k // 3, x0 + k] += 3000.0
    _, adu = apply_sensor(sig.astype(np.float32), SENSOR, exposure_s=EXPOSURE_S, seed=seed, device="cpu")
    return Scene(adu=adu, camera=cam, truth_xy=sf.centroids, truth_ids=sf.ids, false_xy=false_xy,
                 ra_dec_roll=radec_roll_from_R(cam.R))
