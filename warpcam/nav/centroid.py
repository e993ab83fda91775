"""Star detection and centroiding: background, thresholded connected regions, intensity-weighted and
Gaussian-fit centroids with their uncertainty, saturated and edge stars flagged.

Pipeline (:func:`detect_stars`):

1. **Background** (Warp, :func:`estimate_background`): the image is cut into square tiles; each tile's
   κσ-clipped mean and standard deviation (star light is clipped away) give a coarse map, interpolated
   bilinearly between tile centers for every pixel.
2. **Threshold** (Warp): ``signal = image − background``, candidate pixels where ``signal > k_sigma · σ``.
3. **Connected regions** (NumPy, on the candidate pixels only): 8-connected labelling by min-label
   propagation with pointer jumping over the sparse candidate set; regions smaller than ``min_pixels`` are
   dropped (single hot pixels, cosmic-ray hits of a pixel or two).
4. **Centroids** (float64 NumPy, vectorised over stars) in a ``(2r+1)²`` window around each region's peak:

   - *intensity-weighted*: ``x̄ = Σ s_i x_i / Σ s_i`` over the window (pixel centers at +0.5), with
     ``σ_x̄² = Σ (x_i − x̄)² var_i / (Σ s_i)²``;
   - *Gaussian fit*: the pixel-integrated Gaussian the renderer draws,
     ``μ_ij = F g_i(x, s) g_j(y, s) + b``, ``g_i(x, s) = ½[erf((i+1−x)/(√2 s)) − erf((i−x)/(√2 s))]``,
     fitted by Gauss–Newton with weights ``1/var`` (``var = μ_star/gain + σ_bkg²``, re-evaluated from the
     model each step, which approximates the Poisson maximum-likelihood fit); the covariance is
     ``(Jᵀ W J)⁻¹``, the Cramér–Rao bound at the solution.

Pixel coordinates follow warpcam's convention: pixel (i, j) spans [i, i+1) × [j, j+1), so its center is
(i + 0.5, j + 0.5). Image values are in any linear unit ("ADU"); ``gain_e_per_adu`` converts them to
electrons for the shot-noise variance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from ..engine.pool import cpu_threads, on_pool
from ..geometry.checks import as_float_array
from . import centroid_kernels as _k

BANDS_PER_THREAD = 2

FLAG_SATURATED = 1
FLAG_EDGE = 2
FLAG_SHAPE = 4
#: Smallest pixel variance used in the weights (image units²).
VAR_FLOOR = 1e-6
#: Fitted PSF σ outside this range × ``psf_sigma_px``, or a reduced χ² above :data:`SHAPE_CHI2`: FLAG_SHAPE.
SHAPE_SIGMA_RANGE = (0.6, 1.6)
SHAPE_CHI2 = 4.0
_erf = np.vectorize(math.erf, otypes=[np.float64])
_INV_SQRT2PI = 1.0 / math.sqrt(2.0 * math.pi)


@dataclass(frozen=True)
class Background:
    """Tiled background: ``mean`` and ``std`` of shape (ceil(H/tile), ceil(W/tile)), image units."""

    mean: np.ndarray
    std: np.ndarray
    tile: int


@dataclass(frozen=True)
class Stars:
    """Detected stars, brightest first (by fitted flux).

    Attributes
    ----------
    x_px, y_px : (N,) float64
        Centroids (Gaussian fit, or the intensity-weighted ones with ``method="moments"``).
    sigma_x_px, sigma_y_px : (N,) float64
        1σ uncertainty of each coordinate.
    x_moment_px, y_moment_px : (N,) float64
        Intensity-weighted centroids over the window.
    flux : (N,) float64
        Total signal above background (image units).
    psf_sigma_px : (N,) float64
        Fitted Gaussian σ (NaN with ``method="moments"``).
    peak : (N,) float64
        Highest raw pixel value of the region.
    n_pixels : (N,) int64
        Pixels above threshold.
    flags : (N,) uint8
        Bit 0 (:data:`FLAG_SATURATED`): a pixel at or above ``saturation``; bit 1 (:data:`FLAG_EDGE`): the
        fit window reaches outside the image; bit 2 (:data:`FLAG_SHAPE`): not a point source — the fitted σ
        outside :data:`SHAPE_SIGMA_RANGE` × ``psf_sigma_px`` or the fit's reduced χ² above :data:`SHAPE_CHI2`
        (cosmic-ray streaks, hot-pixel clusters, blends, extended objects).
    """

    x_px: np.ndarray
    y_px: np.ndarray
    sigma_x_px: np.ndarray
    sigma_y_px: np.ndarray
    x_moment_px: np.ndarray
    y_moment_px: np.ndarray
    flux: np.ndarray
    psf_sigma_px: np.ndarray
    peak: np.ndarray
    n_pixels: np.ndarray
    flags: np.ndarray

    def __len__(self) -> int:
        return len(self.x_px)

    @property
    def xy(self) -> np.ndarray:
        """(N, 2) centroids."""
        return np.stack([self.x_px, self.y_px], axis=1)

    @property
    def sigma_px(self) -> np.ndarray:
        """(N,) isotropic centroid 1σ, ``√((σ_x² + σ_y²)/2)`` (NaN where the fit has none)."""
        return np.sqrt(0.5 * (self.sigma_x_px**2 + self.sigma_y_px**2))

    def select(self, index) -> Stars:
        """The stars that ``index`` (mask or indices) selects."""
        return Stars(**{k: getattr(self, k)[index] for k in self.__dataclass_fields__})


def _image(image) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim != 2 or img.size == 0:
        raise ValueError(f"image must be a non-empty (H, W) array, got shape {img.shape}")
    if not (np.issubdtype(img.dtype, np.integer) or np.issubdtype(img.dtype, np.floating)) or img.dtype == bool:
        raise TypeError(f"image must be numeric, got dtype {img.dtype}")
    img = np.ascontiguousarray(img, dtype=np.float32)
    if not np.all(np.isfinite(img)):
        raise ValueError("image must be finite, got NaN or inf pixels")
    return img


def _device(device: str | None) -> str:
    from ..engine import resolve_device

    return resolve_device(device)


def _warp(a: np.ndarray, dtype, dev: str):
    """A Warp view of a NumPy array on CPU (zero copy), a device copy elsewhere."""
    return wp.array(a, dtype=dtype, device=dev, copy=dev != "cpu")


def _launch_rows(key: str, kernel, rows: int, cols: int | None, inputs: list, outputs: list, dev: str,
                 threads: int) -> None:
    """Launch ``kernel`` over ``rows`` (row index passed as the last input), in bands on the CPU pool."""
    def run(r0: int, r1: int):
        dim = (r1 - r0,) if cols is None else (r1 - r0, cols)
        wp.launch(kernel, dim=dim, inputs=[*inputs, r0], outputs=outputs, device=dev)

    if dev != "cpu":
        run(0, rows)
        return
    on_pool(key, run, np.linspace(0, rows, min(rows, BANDS_PER_THREAD * threads) + 1), threads)


def estimate_background(image, *, tile: int = 64, kappa: float = 3.0, iterations: int = 4,
                        device: str | None = "cpu", threads: int | None = None) -> Background:
    """Tiled κσ-clipped background mean and standard deviation (Warp kernel, one thread per tile).

    Parameters
    ----------
    image : (H, W) array_like
    tile : int
        Tile side, pixels (≥ 8).
    kappa, iterations : float, int
        Clipping threshold (σ) and passes.
    """
    img = _image(image)
    if isinstance(tile, bool) or not isinstance(tile, (int, np.integer)) or tile < 8:
        raise ValueError(f"tile must be an integer ≥ 8 pixels, got {tile!r}")
    dev = _device(device)
    H, W = img.shape
    shape = (-(-H // tile), -(-W // tile))
    mean, std = np.zeros(shape), np.zeros(shape)
    mean_w, std_w = _warp(mean, wp.float64, dev), _warp(std, wp.float64, dev)
    _launch_rows("nav.tile_background", _k.tile_background_kernel, shape[0], shape[1],
                 [_warp(img, wp.float32, dev), int(tile), int(iterations), float(kappa)], [mean_w, std_w], dev,
                 cpu_threads(threads))
    if dev != "cpu":
        mean, std = mean_w.numpy(), std_w.numpy()
    return Background(mean=mean, std=std, tile=int(tile))


def _threshold(img: np.ndarray, bkg: Background, k_sigma: float, dev: str, threads: int):
    H, W = img.shape
    out = [np.empty((H, W), np.float32), np.empty((H, W), np.float32), np.empty((H, W), np.uint8)]
    out_w = [_warp(out[0], wp.float32, dev), _warp(out[1], wp.float32, dev), _warp(out[2], wp.uint8, dev)]
    _launch_rows("nav.threshold", _k.threshold_kernel, H, None,
                 [_warp(img, wp.float32, dev), _warp(np.ascontiguousarray(bkg.mean), wp.float64, dev),
                  _warp(np.ascontiguousarray(bkg.std), wp.float64, dev), bkg.tile, float(k_sigma)], out_w, dev,
                 threads)
    if dev != "cpu":
        out = [a.numpy() for a in out_w]
    return out


def label_pixels(idx: np.ndarray, width: int) -> np.ndarray:
    """8-connected component labels of the pixels at sorted flat indices ``idx`` of an image ``width`` wide.

    Returns (len(idx),) int64: the smallest member position of each pixel's component.
    """
    n = len(idx)
    lab = np.arange(n)
    if n == 0:
        return lab
    col = idx % width
    src, dst = [], []
    for dy, dx in ((0, 1), (1, -1), (1, 0), (1, 1)):
        nb = idx + dy * width + dx
        ok = (col + dx >= 0) & (col + dx < width)
        pos = np.searchsorted(idx, nb)
        pos_c = np.minimum(pos, n - 1)
        ok &= (pos < n) & (idx[pos_c] == nb)
        src.append(np.flatnonzero(ok))
        dst.append(pos_c[ok])
    a = np.concatenate(src + dst)
    b = np.concatenate(dst + src)
    while True:
        new = lab.copy()
        np.minimum.at(new, a, lab[b])
        new = new[new]  # pointer jumping
        new = new[new]
        if np.array_equal(new, lab):
            return lab
        lab = new


def _gauss_1d(edges: np.ndarray, c: np.ndarray, s: np.ndarray):
    """Pixel-integrated unit Gaussian along one axis and its derivatives w.r.t. the center and σ.

    edges : (S, n+1) pixel edges; c, s : (S,). Returns g, dg/dc, dg/ds, each (S, n).
    """
    t = (edges - c[:, None]) / s[:, None]
    cdf = 0.5 * (1.0 + _erf(t / math.sqrt(2.0)))
    pdf = _INV_SQRT2PI * np.exp(-0.5 * t * t)
    g = np.diff(cdf, axis=1)
    dg_dc = -np.diff(pdf, axis=1) / s[:, None]
    dg_ds = -np.diff(pdf * t, axis=1) / s[:, None]
    return g, dg_dc, dg_ds


def detect_stars(image, *, k_sigma: float = 5.0, min_pixels: int = 3, tile: int = 64, window_radius_px: int = 3,
                 gain_e_per_adu: float = 1.0, saturation: float | None = None, psf_sigma_px: float = 1.0,
                 method: str = "gaussian", max_stars: int | None = None, iterations: int = 12,
                 background: Background | None = None, device: str | None = "cpu",
                 threads: int | None = None) -> Stars:
    """Detect stars in an image and centroid them (see the module docstring for the steps and formulas).

    Parameters
    ----------
    image : (H, W) array_like
        Linear image (electrons, or ADU with ``gain_e_per_adu``).
    k_sigma : float
        Detection threshold in background σ.
    min_pixels : int
        Smallest region kept (hot pixels and most cosmic-ray hits are 1–2 pixels).
    tile : int
        Background tile side, pixels.
    window_radius_px : int
        Centroid window is ``(2r+1)²`` pixels around the peak pixel (r ≈ 3 σ_PSF).
    gain_e_per_adu : float
        Electrons per image unit, for the shot-noise variance.
    saturation : float, optional
        Raw value at or above which a pixel is saturated: flagged, and left out of the fit.
    psf_sigma_px : float
        Starting PSF σ for the fit.
    method : {"gaussian", "moments"}
    max_stars : int, optional
        Keep only the brightest regions (by summed signal) before fitting.
    iterations : int
        Gauss–Newton steps of the fit.
    background : Background, optional
        Precomputed background (default: :func:`estimate_background` with ``tile``).
    """
    if method not in ("gaussian", "moments"):
        raise ValueError(f"method must be 'gaussian' or 'moments', got {method!r}")
    if not k_sigma > 0 or not gain_e_per_adu > 0 or not psf_sigma_px > 0:
        raise ValueError(f"k_sigma, gain_e_per_adu and psf_sigma_px must be positive, got {k_sigma}, "
                         f"{gain_e_per_adu}, {psf_sigma_px}")
    r = int(window_radius_px)
    if r < 1:
        raise ValueError(f"window_radius_px must be ≥ 1, got {window_radius_px}")
    img = _image(image)
    dev = _device(device)
    threads = cpu_threads(threads)
    bkg = background if background is not None else estimate_background(img, tile=tile, device=dev,
                                                                         threads=threads)
    signal, noise, mask = _threshold(img, bkg, k_sigma, dev, threads)
    H, W = img.shape
    idx = np.flatnonzero(mask.ravel())
    lab = label_pixels(idx, W)
    roots, inv, npix = np.unique(lab, return_inverse=True, return_counts=True)
    sval = signal.ravel()[idx].astype(np.float64)
    tot = np.bincount(inv, weights=np.maximum(sval, 0.0), minlength=len(roots))
    keep = np.flatnonzero(npix >= int(min_pixels))
    keep = keep[np.argsort(-tot[keep], kind="stable")]
    if max_stars is not None:
        keep = keep[: int(max_stars)]
    if len(keep) == 0:
        f0, i0 = np.zeros(0), np.zeros(0, np.int64)
        return Stars(x_px=f0, y_px=f0, sigma_x_px=f0, sigma_y_px=f0, x_moment_px=f0, y_moment_px=f0, flux=f0,
                     psf_sigma_px=f0, peak=f0, n_pixels=i0, flags=np.zeros(0, np.uint8))
    # peak pixel of each kept region (largest signal)
    order = np.lexsort((-sval, inv))
    first = np.searchsorted(inv[order], np.arange(len(roots)))
    peak_flat = idx[order[first[keep]]]
    raw_peak = np.full(len(roots), -np.inf)
    np.maximum.at(raw_peak, inv, img.ravel()[idx].astype(np.float64))
    S = len(keep)
    py, px = peak_flat // W, peak_flat % W
    # windows (S, w, w) with out-of-image pixels masked
    off = np.arange(-r, r + 1)
    jj = py[:, None] + off[None, :]
    ii = px[:, None] + off[None, :]
    inside = ((jj >= 0) & (jj < H))[:, :, None] & ((ii >= 0) & (ii < W))[:, None, :]
    jc, ic = np.clip(jj, 0, H - 1), np.clip(ii, 0, W - 1)
    win = signal[jc[:, :, None], ic[:, None, :]].astype(np.float64)
    # background variance, floored: a noiseless background (σ = 0) must not make a weight 0/0
    sig_b = np.maximum(noise[jc[:, :, None], ic[:, None, :]].astype(np.float64), VAR_FLOOR**0.5)
    rawv = img[jc[:, :, None], ic[:, None, :]].astype(np.float64)
    use = inside.copy()
    flags = np.zeros(S, np.uint8)
    flags[~inside.reshape(S, -1).all(axis=1)] |= FLAG_EDGE
    if saturation is not None:
        sat = rawv >= float(saturation)
        flags[(sat & inside).reshape(S, -1).any(axis=1)] |= FLAG_SATURATED
        use &= ~sat
    xc = ii + 0.5  # (S, w) pixel-center coordinates
    yc = jj + 0.5
    wpos = np.where(inside, np.maximum(win, 0.0), 0.0)
    F = wpos.sum(axis=(1, 2))
    Fs = np.where(F > 0, F, 1.0)
    xm = (wpos.sum(axis=1) * xc).sum(axis=1) / Fs
    ym = (wpos.sum(axis=2) * yc).sum(axis=1) / Fs
    var = np.maximum(win, 0.0) / gain_e_per_adu + sig_b**2
    dx2 = (xc[:, None, :] - xm[:, None, None]) ** 2
    dy2 = (yc[:, :, None] - ym[:, None, None]) ** 2
    sxm = np.sqrt(np.where(inside, dx2 * var, 0.0).sum(axis=(1, 2))) / Fs
    sym = np.sqrt(np.where(inside, dy2 * var, 0.0).sum(axis=(1, 2))) / Fs
    if method == "moments":
        x, y, sx, sy, flux, psf = xm, ym, sxm, sym, F, np.full(S, np.nan)
    else:
        x, y, sx, sy, flux, psf, chi2 = _fit_gaussians(win, sig_b, use, ii, jj, xm, ym, F, float(psf_sigma_px),
                                                       float(gain_e_per_adu), int(iterations))
        lo, hi = SHAPE_SIGMA_RANGE
        dof = np.maximum(use.reshape(S, -1).sum(axis=1) - 5, 1)
        odd = (psf < lo * psf_sigma_px) | (psf > hi * psf_sigma_px) | (chi2 / dof > SHAPE_CHI2)
        flags[odd & ((flags & FLAG_SATURATED) == 0)] |= FLAG_SHAPE
    return Stars(x_px=x, y_px=y, sigma_x_px=sx, sigma_y_px=sy, x_moment_px=xm, y_moment_px=ym, flux=flux,
                 psf_sigma_px=psf, peak=raw_peak[keep], n_pixels=npix[keep].astype(np.int64), flags=flags)


def _fit_gaussians(win, sig_b, use, ii, jj, x0, y0, F0, s0, gain, iterations):
    """Batched weighted Gauss–Newton for (x, y, F, s, b) per window; returns x, y, σx, σy, F, s, χ²."""
    S = len(win)
    p = np.column_stack([x0, y0, np.maximum(F0, 1e-6), np.full(S, s0), np.zeros(S)])
    ex = np.concatenate([ii, ii[:, -1:] + 1], axis=1).astype(np.float64)  # pixel edges
    ey = np.concatenate([jj, jj[:, -1:] + 1], axis=1).astype(np.float64)
    wmask = use.astype(np.float64)
    cov = np.full((S, 5, 5), np.nan)
    lam = np.full(S, 1e-3)

    def model(p):
        gx, dgx, sgx = _gauss_1d(ex, p[:, 0], p[:, 3])
        gy, dgy, sgy = _gauss_1d(ey, p[:, 1], p[:, 3])
        star = p[:, 2, None, None] * gy[:, :, None] * gx[:, None, :]
        mu = star + p[:, 4, None, None]
        J = np.empty((S, 5) + win.shape[1:])
        J[:, 0] = p[:, 2, None, None] * gy[:, :, None] * dgx[:, None, :]
        J[:, 1] = p[:, 2, None, None] * dgy[:, :, None] * gx[:, None, :]
        J[:, 2] = gy[:, :, None] * gx[:, None, :]
        J[:, 3] = p[:, 2, None, None] * (sgy[:, :, None] * gx[:, None, :] + gy[:, :, None] * sgx[:, None, :])
        J[:, 4] = 1.0
        return star, mu, J

    def cost_of(p):
        star, mu, J = model(p)
        w = wmask / (np.maximum(star, 0.0) / gain + sig_b**2)
        res = win - mu
        return np.sum(w * res * res, axis=(1, 2)), w, res, J

    cost, w, res, J = cost_of(p)
    for _ in range(iterations):
        Jf = J.reshape(S, 5, -1)
        wf = w.reshape(S, -1)
        A = np.einsum("sik,sk,sjk->sij", Jf, wf, Jf)
        g = np.einsum("sik,sk,sk->si", Jf, wf, res.reshape(S, -1))
        D = A[:, np.arange(5), np.arange(5)]
        Ad = A + lam[:, None, None] * np.eye(5)[None] * D[:, :, None]
        ok = np.isfinite(Ad).all(axis=(1, 2)) & (np.abs(np.linalg.det(Ad)) > 0)
        step = np.zeros((S, 5))
        step[ok] = np.linalg.solve(Ad[ok], g[ok][..., None])[..., 0]
        pn = p + step
        pn[:, 3] = np.clip(pn[:, 3], 0.2, 10.0)
        pn[:, 2] = np.maximum(pn[:, 2], 1e-9)
        cn, wn, rn, Jn = cost_of(pn)
        better = cn <= cost
        p = np.where(better[:, None], pn, p)
        cost = np.where(better, cn, cost)
        w = np.where(better[:, None, None], wn, w)
        res = np.where(better[:, None, None], rn, res)
        J = np.where(better[:, None, None, None], Jn, J)
        lam = np.where(better, lam * 0.1, lam * 10.0).clip(1e-9, 1e9)
    Jf = J.reshape(S, 5, -1)
    A = np.einsum("sik,sk,sjk->sij", Jf, w.reshape(S, -1), Jf)
    good = np.abs(np.linalg.det(A)) > 0
    cov[good] = np.linalg.inv(A[good])
    return (p[:, 0], p[:, 1], np.sqrt(cov[:, 0, 0]), np.sqrt(cov[:, 1, 1]), p[:, 2], p[:, 3], cost)


def cramer_rao_xy(x_px: float, y_px: float, flux: float, psf_sigma_px: float, background_sigma: float,
                  gain_e_per_adu: float = 1.0, window_radius_px: int = 3) -> tuple[float, float]:
    """Cramér–Rao lower bounds (σ_x, σ_y) for the 5-parameter pixel-integrated Gaussian (x, y, F, s, b) over
    the ``(2r+1)²`` window around the pixel containing (x, y), Gaussian noise of variance
    ``μ_star/gain + background_sigma²``: ``sqrt(diag(F⁻¹))`` with the Fisher matrix ``F = Σ ∇μ ∇μᵀ / var``."""
    v = as_float_array("(x_px, y_px, flux, psf_sigma_px, background_sigma)",
                       [x_px, y_px, flux, psf_sigma_px, background_sigma], (5,))
    r = int(window_radius_px)
    ii = (np.floor(v[0]) + np.arange(-r, r + 1))[None]
    jj = (np.floor(v[1]) + np.arange(-r, r + 1))[None]
    ex = np.concatenate([ii, ii[:, -1:] + 1], axis=1)
    ey = np.concatenate([jj, jj[:, -1:] + 1], axis=1)
    gx, dgx, sgx = _gauss_1d(ex, v[0:1], v[3:4])
    gy, dgy, sgy = _gauss_1d(ey, v[1:2], v[3:4])
    Fl = v[2]
    J = np.stack([Fl * gy[0][:, None] * dgx[0][None], Fl * dgy[0][:, None] * gx[0][None],
                  gy[0][:, None] * gx[0][None], Fl * (sgy[0][:, None] * gx[0][None] + gy[0][:, None] * sgx[0][None]),
                  np.ones((2 * r + 1, 2 * r + 1))]).reshape(5, -1)
    var = (Fl * gy[0][:, None] * gx[0][None]).ravel() / gain_e_per_adu + v[4] ** 2
    C = np.linalg.inv((J / var) @ J.T)
    return math.sqrt(C[0, 0]), math.sqrt(C[1, 1])
