"""Procedural height maps (fractal noise with craters); images are read by :mod:`warpcam.io.heightmaps`."""

from __future__ import annotations

import numpy as np


def _fractal_noise(size: int, beta: float, rng: np.random.Generator) -> np.ndarray:
    """Periodic fractal (1/f^β power spectrum) noise of shape (size, size), zero mean, unit std."""
    f = np.fft.fftfreq(size)
    fr = np.hypot(*np.meshgrid(f, f, indexing="ij"))
    fr[0, 0] = np.inf
    spectrum = (rng.normal(size=(size, size)) + 1j * rng.normal(size=(size, size))) * fr ** (-beta / 2)
    noise = np.fft.ifft2(spectrum).real
    return (noise - noise.mean()) / noise.std()


def lunar_heightmap(size: int = 1024, *, seed: int = 0, craters: int = 400, roughness: float = 0.08,
                    beta: float = 3.2, min_radius_px: float = 2.0, max_radius_px: float | None = None,
                    progress: bool = False) -> np.ndarray:
    """(size, size) procedural lunar height map, heights in pixel units: multiply by the grid spacing
    (metres per pixel) for metres, so that crater shapes keep their proportions.

    Fractal noise (power spectrum 1/f^β) plus craters with a power-law size–frequency distribution
    (N(>r) ∝ r⁻²): each a parabolic bowl of depth 0.2 r with a raised rim falling off outside (a simple
    fresh-crater profile), later craters overprinting earlier ones.
    """
    if not isinstance(size, (int, np.integer)) or size < 8:
        raise ValueError(f"size must be an integer ≥ 8, got {size!r}")
    if craters < 0:
        raise ValueError(f"craters must be non-negative, got {craters}")
    rng = np.random.default_rng(seed)
    r_max = max_radius_px or size / 8
    h = roughness * r_max * _fractal_noise(size, beta, rng) * 0.1
    # radii from N(>r) ∝ r^-2 between min and max: inverse CDF
    u = rng.uniform(size=craters)
    radii = min_radius_px / np.sqrt(1 - u * (1 - (min_radius_px / r_max) ** 2))
    centers = rng.uniform(0, size, (craters, 2))
    yy, xx = np.mgrid[0:size, 0:size]
    order = zip(centers, radii[np.argsort(-radii)], strict=True)
    if progress:
        from tqdm.auto import tqdm

        order = tqdm(order, total=craters, desc="craters", unit="crater")
    for (cy, cx), r in order:
        lo_y, hi_y = int(max(cy - 2 * r, 0)), int(min(cy + 2 * r + 1, size))
        lo_x, hi_x = int(max(cx - 2 * r, 0)), int(min(cx + 2 * r + 1, size))
        if lo_y >= hi_y or lo_x >= hi_x:
            continue
        d = np.hypot(yy[lo_y:hi_y, lo_x:hi_x] - cy, xx[lo_y:hi_y, lo_x:hi_x] - cx) / r
        bowl = 0.2 * r * (d ** 2 - 1)  # floor at −0.2 r, rim at d = 1
        rim = 0.04 * r * np.exp(-((d - 1) / 0.35) ** 2)
        profile = np.where(d < 1, bowl + 0.04 * r * np.exp(-((d - 1) / 0.15) ** 2), rim)
        inside = d < 2
        patch = h[lo_y:hi_y, lo_x:hi_x]
        # inside the rim the crater replaces the old surface (blended toward the rim); outside it adds ejecta
        w = np.clip(1.5 - d, 0, 1)
        patch[inside] = (1 - w[inside]) * patch[inside] + w[inside] * patch[inside].mean() + profile[inside]
    return h
