"""Warp kernels for the per-pixel work of star detection: tiled background statistics and thresholding.

Kernels never raise; :mod:`warpcam.nav.centroid` validates, allocates and launches them, and does the
per-star work (connected regions, moments, PSF fits) on the few pixels above threshold in float64 NumPy.
"""

from __future__ import annotations

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def tile_background_kernel(
    image: wp.array2d(dtype=wp.float32),
    tile: int,
    iterations: int,
    kappa: wp.float64,
    ty0: int,
    mean: wp.array2d(dtype=wp.float64),
    std: wp.array2d(dtype=wp.float64),
):
    """Launch dim = (rows of tiles, tiles across), starting at tile row ``ty0``: κσ-clipped mean and standard
    deviation of one tile.

    Each pass keeps the pixels within ``kappa`` standard deviations of the previous pass's mean (the first
    keeps all), so star light is clipped away after a few passes."""
    t, tx = wp.tid()
    ty = ty0 + t
    H = image.shape[0]
    W = image.shape[1]
    y0 = ty * tile
    x0 = tx * tile
    y1 = wp.min(y0 + tile, H)
    x1 = wp.min(x0 + tile, W)
    lo = wp.float64(-1.0e300)
    hi = wp.float64(1.0e300)
    m = wp.float64(0.0)
    sd = wp.float64(0.0)
    for _it in range(iterations):
        s = wp.float64(0.0)
        s2 = wp.float64(0.0)
        n = wp.float64(0.0)
        for j in range(y0, y1):
            for i in range(x0, x1):
                v = wp.float64(image[j, i])
                if v >= lo and v <= hi:
                    s += v
                    s2 += v * v
                    n += wp.float64(1.0)
        if n > wp.float64(1.0):
            m = s / n
            sd = wp.sqrt(wp.max(s2 / n - m * m, wp.float64(0.0)))
            lo = m - kappa * sd
            hi = m + kappa * sd
    mean[ty, tx] = m
    std[ty, tx] = sd


@wp.func
def bilinear(grid: wp.array2d(dtype=wp.float64), gy: wp.float64, gx: wp.float64) -> wp.float64:
    """Bilinear interpolation of a grid at fractional grid coordinates, clamped to its edges."""
    ny = grid.shape[0]
    nx = grid.shape[1]
    fy = wp.clamp(gy, wp.float64(0.0), wp.float64(ny - 1))
    fx = wp.clamp(gx, wp.float64(0.0), wp.float64(nx - 1))
    j0 = wp.min(int(fy), ny - 1)
    i0 = wp.min(int(fx), nx - 1)
    j1 = wp.min(j0 + 1, ny - 1)
    i1 = wp.min(i0 + 1, nx - 1)
    ty = fy - wp.float64(j0)
    tx = fx - wp.float64(i0)
    top = grid[j0, i0] * (wp.float64(1.0) - tx) + grid[j0, i1] * tx
    bot = grid[j1, i0] * (wp.float64(1.0) - tx) + grid[j1, i1] * tx
    return top * (wp.float64(1.0) - ty) + bot * ty


@wp.kernel
def threshold_kernel(
    image: wp.array2d(dtype=wp.float32),
    bkg_mean: wp.array2d(dtype=wp.float64),
    bkg_std: wp.array2d(dtype=wp.float64),
    tile: int,
    k_sigma: wp.float64,
    row0: int,
    signal: wp.array2d(dtype=wp.float32),
    noise: wp.array2d(dtype=wp.float32),
    mask: wp.array2d(dtype=wp.uint8),
):
    """Launch dim = rows, task t does row ``row0 + t``: background (bilinear between tile centers) subtracted,
    its σ interpolated alike, and ``mask = signal > k_sigma · σ``."""
    j = row0 + wp.tid()
    W = image.shape[1]
    gy = (wp.float64(j) + wp.float64(0.5)) / wp.float64(tile) - wp.float64(0.5)
    for i in range(W):
        gx = (wp.float64(i) + wp.float64(0.5)) / wp.float64(tile) - wp.float64(0.5)
        b = bilinear(bkg_mean, gy, gx)
        sd = bilinear(bkg_std, gy, gx)
        s = wp.float64(image[j, i]) - b
        signal[j, i] = wp.float32(s)
        noise[j, i] = wp.float32(sd)
        mask[j, i] = wp.uint8(wp.where(s > k_sigma * sd, 1, 0))
