"""Report pictures drawn in NumPy alone, for a Python without matplotlib (a stock Blender).

The same content as the matplotlib figures of :mod:`.report`, without axes or text: the error heat map in
viridis (grey where there is nothing to compare) with a colour bar on the right, and the marker overlay
(tone-mapped render, red crosses at the analytic positions, cyan rings at the blob centroids), each image
pixel drawn as a square of ``scale`` output pixels.
"""

from __future__ import annotations

import numpy as np

#: viridis at 0, 1/8, ..., 1 (matplotlib's table, sampled); linear interpolation in between.
VIRIDIS = np.array([[68, 1, 84], [71, 44, 122], [59, 81, 139], [44, 113, 142], [33, 144, 141],
                    [39, 173, 129], [92, 200, 99], [170, 220, 50], [253, 231, 37]], dtype=np.float64)
BACKGROUND_GREY = 153
RED, CYAN = (255, 40, 40), (0, 255, 255)


def _scale_for(W: int, H: int) -> int:
    """Integer magnification that brings the long side to about 640 px (at least 1)."""
    return max(1, round(640 / max(W, H)))


def viridis(values) -> np.ndarray:
    """(…,) values in [0, 1] → (…, 3) uint8 viridis colours (values outside are clipped)."""
    t = np.clip(np.asarray(values, dtype=np.float64), 0.0, 1.0) * (len(VIRIDIS) - 1)
    i = np.minimum(t.astype(int), len(VIRIDIS) - 2)
    f = (t - i)[..., None]
    return np.round(VIRIDIS[i] * (1 - f) + VIRIDIS[i + 1] * f).astype(np.uint8)


def heatmap_rgb(error_px, vmax: float | None = None) -> np.ndarray:
    """(H·s, W·s + bar, 3) uint8 heat map of an (H, W) error image; NaN pixels grey; bar: 0 (bottom) to vmax."""
    err = np.asarray(error_px, dtype=np.float64)
    if err.ndim != 2:
        raise ValueError(f"error_px must be 2-D (H, W), got shape {err.shape}")
    finite = np.isfinite(err)
    top = vmax if vmax is not None else (float(err[finite].max()) if finite.any() else 1.0)
    rgb = viridis(np.where(finite, err, 0.0) / max(top, 1e-12))
    rgb[~finite] = BACKGROUND_GREY
    H, W = err.shape
    s = _scale_for(W, H)
    big = np.repeat(np.repeat(rgb, s, axis=0), s, axis=1)
    bar_w = max(8, big.shape[1] // 20)
    ramp = viridis(np.linspace(1.0, 0.0, big.shape[0]))[:, None, :]
    gap = np.full((big.shape[0], bar_w // 2, 3), 255, np.uint8)
    return np.concatenate([big, gap, np.repeat(ramp, bar_w, axis=1)], axis=1)


def _stamp(img: np.ndarray, mask: np.ndarray, u: float, v: float, s: int, colour) -> None:
    """Draw boolean ``mask`` (odd-sized, centered) at image position (u, v) (pixels, scaled by s)."""
    r = mask.shape[0] // 2
    cu, cv = int(np.floor(u * s)), int(np.floor(v * s))
    H, W = img.shape[:2]
    rows, cols = np.nonzero(mask)
    rows, cols = rows + cv - r, cols + cu - r
    keep = (rows >= 0) & (rows < H) & (cols >= 0) & (cols < W)
    img[rows[keep], cols[keep]] = colour


def overlay_rgb(image, expected_px, detected_px=None) -> np.ndarray:
    """(H·s, W·s, 3) uint8: the render tone-mapped (``x / (1 + x)``, gamma 1/2.2), crosses and rings on it."""
    a = np.asarray(image, dtype=np.float64)
    if a.ndim == 3:
        a = a[:, :, :3].mean(axis=2)
    elif a.ndim != 2:
        raise ValueError(f"image must be (H, W) or (H, W, 3|4), got shape {a.shape}")
    a = np.clip(np.nan_to_num(a, nan=0.0, posinf=0.0, neginf=0.0), 0, None)
    grey = np.round(255 * (a / (1 + a)) ** (1 / 2.2)).astype(np.uint8)
    H, W = grey.shape
    s = _scale_for(W, H)
    img = np.repeat(np.repeat(np.repeat(grey[:, :, None], 3, axis=2), s, axis=0), s, axis=1)
    r = 7
    y, x = np.mgrid[-r:r + 1, -r:r + 1]
    cross = (np.abs(x) <= 0) | (np.abs(y) <= 0)
    ring = np.abs(np.hypot(x, y) - (r - 2)) < 0.8
    for u, v in np.asarray(expected_px, dtype=np.float64).reshape(-1, 2):
        if np.isfinite(u) and np.isfinite(v):
            _stamp(img, cross, u, v, s, RED)
    if detected_px is not None:
        for u, v in np.asarray(detected_px, dtype=np.float64).reshape(-1, 2):
            if np.isfinite(u) and np.isfinite(v):
                _stamp(img, ring, u, v, s, CYAN)
    return img
