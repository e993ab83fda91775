"""Placing a height map as 3-D points with normals: on a plane, or on a sphere (Moon, Earth)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.attitude import tangent_frame_from_radec
from ..geometry.bodies import Ellipsoid, ecef_from_geodetic, radii_of_curvature
from ..geometry.checks import as_float_array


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


def terrain_on_body(height, body, *, lat_deg=(-1.0, 1.0), lon_deg=(-1.0, 1.0),
                    height_scale_m: float = 1.0) -> TerrainPoints:
    """Height map draped on a sphere or an ellipsoid of revolution (WGS-84, the Moon) in geodetic coordinates.

    Row 0 is the northern edge, column 0 the western edge; heights are along the geodetic normal (the
    ellipsoid's normal), ``X = ecef_from_geodetic(lat, lon, h, body)``. Normals come from the
    tangents ∂X/∂lat = (M + h) ê_lat + ∂h/∂lat n̂ and ∂X/∂lon = (N + h) cos(lat) ê_lon + ∂h/∂lon n̂, with the
    meridian and prime-vertical radii M and N: exact for constant h, finite differences only in h.

    Parameters
    ----------
    height : (rows, cols) array_like
    body : Ellipsoid
        With equal x and y radii (a, a, b).
    """
    h = _check_height(height) * float(height_scale_m)
    rows, cols = h.shape
    lat_grid_deg = np.linspace(lat_deg[1], lat_deg[0], rows)[:, None]
    lon_grid_deg = np.linspace(lon_deg[0], lon_deg[1], cols)[None, :]
    pts = ecef_from_geodetic(lat_grid_deg, lon_grid_deg, h, body)  # checks body (a, a, b)
    lat, lon = np.radians(lat_grid_deg), np.radians(lon_grid_deg)
    M, N = radii_of_curvature(lat, body)
    up, e_lon, e_lat = tangent_frame_from_radec(lon, lat)  # normal, east, north: (RA, Dec) ↔ (lon, lat)
    dlat = np.gradient(lat[:, 0]) if rows > 1 else np.ones(1)
    dlon = np.gradient(lon[0]) if cols > 1 else np.ones(1)
    dh_dlat = np.gradient(h, axis=0) / dlat[:, None]
    dh_dlon = np.gradient(h, axis=1) / dlon[None, :]
    t_lat = (M + h)[..., None] * e_lat + dh_dlat[..., None] * up
    t_lon = ((N + h) * np.cos(lat))[..., None] * e_lon + dh_dlon[..., None] * up
    n = np.cross(t_lon, t_lat)  # east × north = up
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    # body frame → world: normals turn with R_bodyᵀ (the points come back in world coordinates already)
    return TerrainPoints(pts, n.reshape(-1, 3) @ body.R_body, h.shape)


def terrain_on_sphere(height, radius_m: float, *, center=(0.0, 0.0, 0.0), lat_deg=(-1.0, 1.0),
                      lon_deg=(-1.0, 1.0), height_scale_m: float = 1.0) -> TerrainPoints:
    """Height map draped on a sphere of ``radius_m`` (see :func:`terrain_on_body`)."""
    R = float(radius_m)
    if not R > 0:
        raise ValueError(f"radius_m must be positive, got {radius_m}")
    return terrain_on_body(height, Ellipsoid.sphere(center, R), lat_deg=lat_deg, lon_deg=lon_deg,
                           height_scale_m=height_scale_m)
