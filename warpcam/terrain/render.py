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
        Where points are sparser than pixels (close to the camera), empty pixels take the nearest-depth
        sample of their 3 × 3 neighbourhood, this many times (0: the exact z-buffer, no filling; a filled
        pixel can also bleed up to this many pixels past a silhouette).
    """
    from ..engine import project

    s = as_float_array("sun_direction", sun_direction, (3,))
    if not np.linalg.norm(s) > 0:
        raise ValueError("sun_direction must be non-zero")
    s = s / np.linalg.norm(s)
    alb = np.broadcast_to(np.asarray(albedo, dtype=np.float64), (len(terrain.points),))
    r = project(terrain.points, camera, device=device, zbuffer=True, return_depth_image=True, compact=True,
                body=body, near=near, far=far)
    H, W = camera.height, camera.width
    idx = np.full(H * W, -1, np.int64)
    pix = np.floor(np.asarray(r.uv)).astype(np.int64)
    on = (pix[:, 0] >= 0) & (pix[:, 0] < W) & (pix[:, 1] >= 0) & (pix[:, 1] < H)
    pt = np.asarray(r.point_index)[on]
    idx[pix[on, 1] * W + pix[on, 0]] = pt
    idx = idx.reshape(H, W)
    depth = r.depth_images[0]
    for _ in range(int(fill_holes)):
        idx, depth = _fill_once(idx, depth)
    shaded = np.zeros((H, W), np.float32)
    hit = idx >= 0
    shaded[hit] = (alb[idx[hit]] * np.clip(terrain.normals[idx[hit]] @ s, 0.0, None)).astype(np.float32)
    return TerrainImages(depth, shaded, idx, int(hit.sum()))


def _fill_once(idx: np.ndarray, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Empty pixels take the nearest-depth sample among their 8 neighbours."""
    H, W = idx.shape
    pd = np.pad(depth, 1, constant_values=np.inf)
    pi = np.pad(idx, 1, constant_values=-1)
    shifts = [(dy, dx) for dy in (0, 1, 2) for dx in (0, 1, 2) if (dy, dx) != (1, 1)]
    cand_d = np.stack([pd[dy:dy + H, dx:dx + W] for dy, dx in shifts])
    cand_i = np.stack([pi[dy:dy + H, dx:dx + W] for dy, dx in shifts])
    best = np.argmin(cand_d, axis=0)
    take = (idx < 0) & np.isfinite(np.take_along_axis(cand_d, best[None], 0)[0])
    new_idx, new_depth = idx.copy(), depth.copy()
    new_idx[take] = np.take_along_axis(cand_i, best[None], 0)[0][take]
    new_depth[take] = np.take_along_axis(cand_d, best[None], 0)[0][take]
    return new_idx, new_depth
