"""Terrain through a camera: a z-buffered depth image and a Lambert-shaded image under a sun direction."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.checks import as_float_array
from .placement import TerrainPoints


@dataclass(frozen=True)
class TerrainImages:
    """``depth`` (H, W) float32 planar depth (+inf where no terrain), ``shaded`` (H, W) float32 radiance in
    [0, 1] (Lambert: albedo · max(0, n · s)), ``point_index`` (H, W) int64 of the visible point (−1 where none)."""

    depth: np.ndarray
    shaded: np.ndarray
    point_index: np.ndarray
    visible_points: int


def render_terrain(terrain: TerrainPoints, camera, sun_direction, *, albedo=0.12, body=None, device=None,
                   near=None, far=None, fill_holes: int = 0) -> TerrainImages:
    """Render terrain points with the engine's z-buffer (nearest point per pixel, ties to the lower index).

    Parameters
    ----------
    terrain : TerrainPoints
    camera : Camera
    sun_direction : (3,) array_like
        Direction *towards* the sun, world frame (normalised here).
    albedo : float or (N,) array_like
    body : Ellipsoid, optional
        Occluder for the limb (use a radius a little below the lowest terrain so the surface does not hide
        itself).
    fill_holes : int
        Where points are sparser than pixels (close to the camera), an empty pixel enclosed by samples — one
        within this many pixels in each of its four quadrants — takes the nearest-depth sample of its 3 × 3
        neighbourhood, this many times over (0: the exact z-buffer, no filling). Sky beside a convex silhouette
        (the limb) is not enclosed and stays empty; a notch narrower than ``fill_holes`` in a concave one may be
        filled.
    """
    from ..engine import project

    s = as_float_array("sun_direction", sun_direction, (3,))
    if not np.linalg.norm(s) > 0:
        raise ValueError("sun_direction must be non-zero")
    s = s / np.linalg.norm(s)
    alb = np.broadcast_to(np.asarray(albedo, dtype=np.float64), (len(terrain.points),))
    if isinstance(fill_holes, bool) or not isinstance(fill_holes, (int, np.integer)) or fill_holes < 0:
        raise ValueError(f"fill_holes must be a whole number of pixels ≥ 0, got {fill_holes!r}")
    k = int(fill_holes)
    # with filling, the points up to k px beyond the frame too: the holes at its edge are enclosed by real samples
    r = project(terrain.points, camera, device=device, zbuffer=True, compact=True, body=body, near=near, far=far,
                margin_px=float(k))
    H, W = camera.height, camera.width
    idx = np.full((H + 2 * k) * (W + 2 * k), -1, np.int64)
    depth = np.full((H + 2 * k) * (W + 2 * k), np.inf, np.float32)
    pix = np.floor(np.asarray(r.uv)).astype(np.int64)
    pt, z = np.asarray(r.point_index), np.asarray(r.depth)
    on = (pix[:, 0] >= 0) & (pix[:, 0] < W) & (pix[:, 1] >= 0) & (pix[:, 1] < H)  # the z-buffer's winners
    order = np.flatnonzero(~on)[np.lexsort((pt[~on], z[~on]))][::-1]  # beyond the frame: the nearest, last
    for sel in (order, np.flatnonzero(on)):
        flat = (pix[sel, 1] + k) * (W + 2 * k) + pix[sel, 0] + k
        idx[flat], depth[flat] = pt[sel], z[sel]
    idx, depth = idx.reshape(H + 2 * k, W + 2 * k), depth.reshape(H + 2 * k, W + 2 * k)
    for _ in range(k):  # the samples so far enclose the next ring of holes
        idx, depth = _fill_once(idx, depth, _enclosed(idx >= 0, k))
    idx, depth = idx[k:k + H, k:k + W], depth[k:k + H, k:k + W]
    shaded = np.zeros((H, W), np.float32)
    hit = idx >= 0
    shaded[hit] = (alb[idx[hit]] * np.clip(terrain.normals[idx[hit]] @ s, 0.0, None)).astype(np.float32)
    return TerrainImages(depth, shaded, idx, int(hit.sum()))


def _enclosed(hit: np.ndarray, k: int) -> np.ndarray:
    """(H, W) bool: empty pixels with a hit in each of their four quadrants of ``(k + 1)²`` pixels (rows
    ``y − k … y`` or ``y … y + k`` by columns ``x − k … x`` or ``x … x + k``): inside a lattice of samples, but
    not beside a convex silhouette, whose sky side has no sample in its two upper (or lower, or side)
    quadrants."""
    H, W = hit.shape
    if k <= 0:
        return np.zeros((H, W), bool)
    c = np.zeros((H + 1, W + 1), np.int64)  # summed-area table: c[y, x] = hits in rows < y, columns < x
    c[1:, 1:] = np.cumsum(np.cumsum(hit, axis=0), axis=1)
    y, x = np.mgrid[0:H, 0:W]

    def count(y0, y1, x0, x1):  # hits in rows [y0, y1], columns [x0, x1], clipped to the image
        y0, y1, x0, x1 = np.clip(y0, 0, H), np.clip(y1 + 1, 0, H), np.clip(x0, 0, W), np.clip(x1 + 1, 0, W)
        return c[y1, x1] - c[y0, x1] - c[y1, x0] + c[y0, x0]

    quadrants = [count(y - k, y, x - k, x), count(y - k, y, x, x + k), count(y, y + k, x - k, x),
                 count(y, y + k, x, x + k)]
    return ~hit & np.logical_and.reduce([q > 0 for q in quadrants])


def _fill_once(idx: np.ndarray, depth: np.ndarray, where: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Empty pixels of ``where`` take the nearest-depth sample among their 8 neighbours."""
    H, W = idx.shape
    pd = np.pad(depth, 1, constant_values=np.inf)
    pi = np.pad(idx, 1, constant_values=-1)
    shifts = [(dy, dx) for dy in (0, 1, 2) for dx in (0, 1, 2) if (dy, dx) != (1, 1)]
    cand_d = np.stack([pd[dy:dy + H, dx:dx + W] for dy, dx in shifts])
    cand_i = np.stack([pi[dy:dy + H, dx:dx + W] for dy, dx in shifts])
    best = np.argmin(cand_d, axis=0)
    take = where & (idx < 0) & np.isfinite(np.take_along_axis(cand_d, best[None], 0)[0])
    new_idx, new_depth = idx.copy(), depth.copy()
    new_idx[take] = np.take_along_axis(cand_i, best[None], 0)[0][take]
    new_depth[take] = np.take_along_axis(cand_d, best[None], 0)[0][take]
    return new_idx, new_depth
