"""Placing a height map as 3-D points with normals: on a plane, or on a sphere (Moon, Earth)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry._checks import as_float_array


@dataclass(frozen=True)
class TerrainPoints:
    """(N, 3) points and unit outward normals, float64 world coordinates; ``shape`` is the grid's (rows, cols)."""

    points: np.ndarray
    normals: np.ndarray
    shape: tuple[int, int]


def _check_height(height) -> np.ndarray:
    h = as_float_array("height", height)
    if h.ndim != 2 or min(h.shape) < 2:
        raise ValueError(f"height must be a 2-D grid of at least 2 × 2, got shape {h.shape}")
    return h


def terrain_on_plane(height, spacing_m: float, height_scale_m: float = 1.0, origin=(0.0, 0.0, 0.0)) -> TerrainPoints:
    """Grid on the world x–y plane, z up: ``X = origin + (col·s, −row·s, h·scale)`` (rows run south).

    Normals from central differences of the scaled heights.
    """
    h = _check_height(height) * float(height_scale_m)
    s = float(spacing_m)
    if not s > 0:
        raise ValueError(f"spacing_m must be positive, got {spacing_m}")
    rows, cols = h.shape
    r, c = np.mgrid[0:rows, 0:cols]
    pts = np.stack([c * s, -r * s, h], axis=-1).reshape(-1, 3) + as_float_array("origin", origin, (3,))
    dh_dr, dh_dc = np.gradient(h, s)
    n = np.stack([-dh_dc, dh_dr, np.ones_like(h)], axis=-1).reshape(-1, 3)  # d/dy = −d/drow
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return TerrainPoints(pts, n, h.shape)


def terrain_on_sphere(height, radius_m: float, *, center=(0.0, 0.0, 0.0), lat_deg=(-1.0, 1.0),
                      lon_deg=(-1.0, 1.0), height_scale_m: float = 1.0) -> TerrainPoints:
    """Height map draped on a sphere between latitude and longitude bounds (degrees).

    Row 0 is the northern edge, column 0 the western edge. Point = centre + (R + h·scale)·û(lat, lon);
    normals from the cross product of the surface's row and column tangents (outward).
    """
    h = _check_height(height) * float(height_scale_m)
    R = float(radius_m)
    if not R > 0:
        raise ValueError(f"radius_m must be positive, got {radius_m}")
    rows, cols = h.shape
    lat = np.radians(np.linspace(lat_deg[1], lat_deg[0], rows))[:, None]
    lon = np.radians(np.linspace(lon_deg[0], lon_deg[1], cols))[None, :]
    up = np.stack(np.broadcast_arrays(np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)), axis=-1)
    e_lat = np.stack(np.broadcast_arrays(-np.sin(lat) * np.cos(lon), -np.sin(lat) * np.sin(lon), np.cos(lat)),
                     axis=-1)
    e_lon = np.stack(np.broadcast_arrays(-np.sin(lon), np.cos(lon), 0.0 * lat), axis=-1)
    P = (R + h)[..., None] * up
    # tangents analytic in the sphere, finite differences only in the heights: exact normals for h = const
    dlat = np.gradient(lat[:, 0]) if rows > 1 else np.ones(1)
    dlon = np.gradient(lon[0]) if cols > 1 else np.ones(1)
    dh_dlat = np.gradient(h, axis=0) / dlat[:, None]
    dh_dlon = np.gradient(h, axis=1) / dlon[None, :]
    t_lat = (R + h)[..., None] * e_lat + dh_dlat[..., None] * up
    t_lon = (R + h)[..., None] * np.cos(lat)[..., None] * e_lon + dh_dlon[..., None] * up
    n = np.cross(t_lon, t_lat)  # east × north = up
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    pts = P.reshape(-1, 3) + as_float_array("center", center, (3,))
    return TerrainPoints(pts, n.reshape(-1, 3), h.shape)
