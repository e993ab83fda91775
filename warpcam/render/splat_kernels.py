"""Warp kernels: splat pixel-integrated Gaussian PSFs into an image, and apply a sensor model.

Kernels never raise; the wrappers in :mod:`warpcam.render.starfield` validate, sort, allocate and launch.

PSF: a star at sub-pixel position (u, v) (pixel (i, j) spans [i, i+1) × [j, j+1)) with flux F deposits

    F · wx[i] · wy[j],   wx[i] = Φ((i + 1 − u)/σ) − Φ((i − u)/σ)   (Φ the normal CDF, via erf)

over the window of pixels within h = ``radius_sigma`` · σ of its center, the Gaussian truncated at u ± h (the
window's outer pixels integrate only up to the truncation: symmetric about the center wherever it falls in
its pixel); wx and wy are renormalised to sum to 1, so a star deposits exactly F (less what falls off the
image edge) and its intensity centroid stays at (u, v) whatever ``radius_sigma``.

Determinism: on CPU, ``splat_rows_kernel`` adds every star touching a band of image rows sequentially, in the
order of the (stably sorted) input, so each pixel sums its contributions in one fixed order whatever the
number of bands or threads: the image is bitwise reproducible. On CUDA, ``splat_atomic_kernel`` uses
``wp.atomic_add``, whose order varies between runs: pixel values agree to float32 rounding (~1e-7 relative).
"""

from __future__ import annotations

import warp as wp

wp.set_module_options({"enable_backward": False})

MAX_WINDOW = 32  # pixels per axis of one PSF window: radius_sigma · σ ≤ 15
WindowWeights = wp.types.vector(length=MAX_WINDOW, dtype=wp.float32)
INV_SQRT2 = wp.constant(0.70710678118654752)
#: Mean electrons up to which shot noise is drawn by wp.poisson (measured: variance/λ within 0.1 % there; 0.6 %
#: off at 1e5 and 14 % at 1e7), above which by the rounded normal approximation.
POISSON_EXACT_MAX_E = wp.constant(1.0e4)


@wp.func
def window_weights(c: wp.float64, sigma: wp.float32, half_px: wp.float32):
    """First pixel, pixel count and normalised pixel-integrated Gaussian weights along one axis, for a PSF
    centered at ``c`` truncated at ``c ± half_px`` (every pixel within ``half_px`` of it, the outer ones
    integrated up to the truncation only)."""
    lo = int(wp.floor(c - wp.float64(half_px)))
    hi = int(wp.floor(c + wp.float64(half_px)))
    n = wp.min(hi - lo + 1, MAX_WINDOW)
    w = WindowWeights()
    scale = INV_SQRT2 / sigma
    # offset of the window's left edge from the center, exact in float64 before rounding to float32
    x0 = wp.float32(wp.float64(lo) - c)
    e_prev = wp.erf(wp.max(x0, -half_px) * scale)
    total = wp.float32(0.0)
    for k in range(n):
        e_next = wp.erf(wp.min(x0 + float(k + 1), half_px) * scale)
        w[k] = 0.5 * (e_next - e_prev)
        total += w[k]
        e_prev = e_next
    inv = wp.where(total > 0.0, 1.0 / total, 0.0)
    for k in range(n):
        w[k] = w[k] * inv
    return lo, n, w


@wp.kernel
def splat_rows_kernel(
    uv: wp.array(dtype=wp.vec2d),
    flux: wp.array(dtype=wp.float32),
    bands: wp.array2d(dtype=wp.int32),
    band0: int,
    sigma: wp.float32,
    half_px: wp.float32,
    image: wp.array2d(dtype=wp.float32),
):
    """CPU layout, launch dim = bands: task t owns band b = band0 + t, ``bands[b] = (first star, end star,
    first row, end row)``, and adds those stars' light in that band's rows, in star order."""
    tid = wp.tid()
    b = band0 + tid
    row_lo = bands[b, 2]
    row_hi = bands[b, 3]
    width = image.shape[1]
    for s in range(bands[b, 0], bands[b, 1]):
        p = uv[s]
        f = flux[s]
        xlo, nx, wx = window_weights(p[0], sigma, half_px)
        ylo, ny, wy = window_weights(p[1], sigma, half_px)
        j0 = wp.max(ylo, row_lo)
        j1 = wp.min(ylo + ny, row_hi)
        i0 = wp.max(xlo, 0)
        i1 = wp.min(xlo + nx, width)
        for j in range(j0, j1):
            fy = f * wy[j - ylo]
            for i in range(i0, i1):
                image[j, i] = image[j, i] + fy * wx[i - xlo]


@wp.kernel
def splat_atomic_kernel(
    uv: wp.array(dtype=wp.vec2d),
    flux: wp.array(dtype=wp.float32),
    sigma: wp.float32,
    half_px: wp.float32,
    image: wp.array2d(dtype=wp.float32),
):
    """GPU layout, launch dim N: thread s adds star s with atomic adds (order-dependent at float rounding)."""
    s = wp.tid()
    p = uv[s]
    f = flux[s]
    xlo, nx, wx = window_weights(p[0], sigma, half_px)
    ylo, ny, wy = window_weights(p[1], sigma, half_px)
    i0 = wp.max(xlo, 0)
    i1 = wp.min(xlo + nx, image.shape[1])
    j0 = wp.max(ylo, 0)
    j1 = wp.min(ylo + ny, image.shape[0])
    for j in range(j0, j1):
        fy = f * wy[j - ylo]
        for i in range(i0, i1):
            wp.atomic_add(image, j, i, fy * wx[i - xlo])


@wp.kernel
def sensor_kernel(
    electrons: wp.array2d(dtype=wp.float32),
    row0: int,
    dark_e: wp.float32,
    shot_noise: int,
    read_noise_e: wp.float32,
    full_well_e: wp.float32,
    inv_gain: wp.float32,
    max_adu: wp.float32,
    seed: int,
    out_e: wp.array2d(dtype=wp.float32),
    out_adu: wp.array2d(dtype=wp.uint16),
):
    """Launch dim = rows, task t does row ``row0 + t``: dark signal, Poisson shot noise, Gaussian read noise,
    full-well clipping and quantisation ``round(e / gain)`` clipped to [0, max_adu] (skipped when
    max_adu < 0; out_adu may then be any 2-D array).

    Random numbers come from ``rand_init(seed, pixel index)``: the noise is a function of (seed, pixel) only,
    whatever the threads or device."""
    tid = wp.tid()
    j = row0 + tid
    width = electrons.shape[1]
    for i in range(width):
        lam = electrons[j, i] + dark_e
        state = wp.rand_init(seed, j * width + i)
        e = lam
        if shot_noise != 0 and lam > 0.0:
            if lam < POISSON_EXACT_MAX_E:
                e = float(wp.poisson(state, lam))
            else:  # Warp's sampler loses the variance above ~1e4 (float32 acceptance test: +14 % near 1e7); the
                # normal approximation, rounded to whole electrons: variance λ + 1/12, skewness 1/√λ ≤ 0.01
                e = wp.max(wp.floor(lam + wp.sqrt(lam) * wp.randn(state) + 0.5), 0.0)
        if read_noise_e > 0.0:
            e = e + read_noise_e * wp.randn(state)
        e = wp.clamp(e, 0.0, full_well_e)
        out_e[j, i] = e
        if max_adu >= 0.0:
            out_adu[j, i] = wp.uint16(wp.min(wp.floor(e * inv_gain + 0.5), max_adu))
