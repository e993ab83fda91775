"""Occluding bodies (spheres, ellipsoids) and the float64 line-of-sight reference."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._checks import as_float_array, as_points, as_rotation


@dataclass(frozen=True, eq=False)
class Ellipsoid:
    """A triaxial ellipsoid ``|diag(1/radii) R_body (X − center)| = 1``.

    Parameters
    ----------
    center : (3,) array_like
        Centre in world coordinates (metres, or whatever unit the scene uses).
    radii : (3,) array_like
        Semi-axes along the body's x, y, z axes, positive.
    R_body : (3, 3) array_like, optional
        Rotation world → body axes; identity by default (ECEF for the Earth).
    """

    center: np.ndarray
    radii: np.ndarray
    R_body: np.ndarray = field(default_factory=lambda: np.eye(3))
    name: str | None = None

    def __post_init__(self):
        c = as_float_array("center", self.center, (3,))
        r = as_float_array("radii", self.radii, (3,))
        if np.any(r <= 0):
            raise ValueError(f"radii must be positive, got {r}")
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "radii", r)
        object.__setattr__(self, "R_body", as_rotation("R_body", self.R_body))

    @classmethod
    def sphere(cls, center, radius: float, name: str | None = None) -> Ellipsoid:
        return cls(center, [radius] * 3, name=name)

    @property
    def S(self) -> np.ndarray:
        """(3, 3) world vector → unit-sphere frame: ``diag(1/radii) R_body``."""
        return self.R_body / self.radii[:, None]

    def unit_frame(self, X) -> np.ndarray:
        """(N, 3) points in the body's unit-sphere frame."""
        X = as_float_array("X", X, (None, 3))
        return (X - self.center) @ self.S.T


#: WGS-84 Earth (ECEF, metres): a = 6378137, f = 1/298.257223563.
WGS84 = Ellipsoid([0.0, 0.0, 0.0], [6378137.0, 6378137.0, 6378137.0 * (1 - 1 / 298.257223563)], name="WGS-84")
#: The Moon as a sphere of IAU mean radius 1737.4 km (metres).
MOON = Ellipsoid.sphere([0.0, 0.0, 0.0], 1737400.0, name="Moon")


def geodetic_to_ecef(lat_deg, lon_deg, h_m, body: Ellipsoid = WGS84) -> np.ndarray:
    """(N, 3) ECEF points from geodetic latitude, longitude (degrees) and height (metres) on an
    oblate spheroid (radii a, a, b)."""
    lat, lon = np.radians(np.asarray(lat_deg, float)), np.radians(np.asarray(lon_deg, float))
    h = np.asarray(h_m, float)
    a, b = body.radii[0], body.radii[2]
    e2 = 1 - (b / a) ** 2
    N = a / np.sqrt(1 - e2 * np.sin(lat) ** 2)
    x = (N + h) * np.cos(lat) * np.cos(lon)
    y = (N + h) * np.cos(lat) * np.sin(lon)
    z = (N * (1 - e2) + h) * np.sin(lat)
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1).reshape(-1, 3) + body.center


def line_of_sight_blocked(body: Ellipsoid, C, X, tol: float = 0.0) -> np.ndarray:
    """Float64 reference: does the body block the view from C to each point (w = 1) or direction (w = 0)?

    For a point, blocked when the segment C → X enters the body more than ``tol`` (world units) before
    X; for a direction, when the ray from C along it meets the body. A camera inside the body sees
    nothing.

    Parameters
    ----------
    C : (3,) array_like
    X : (N, 3) or (N, 4) array_like

    Returns
    -------
    (N,) bool ndarray
    """
    C = as_float_array("C", C, (3,))
    Xh = as_points("X", X)
    T = Xh[:, 3]
    c = body.S @ (C - body.center)
    cc1 = c @ c - 1.0
    if cc1 <= 0:
        return np.ones(len(Xh), dtype=bool)
    d = Xh[:, :3] - np.outer(T, C)
    e = d @ body.S.T
    point = T != 0
    e[point] /= T[point, None]
    a = np.einsum("ij,ij->i", e, e)
    b = e @ c
    disc = b * b - a * cc1
    hit = (disc > 0) & (b < 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        s_enter = cc1 / (-b + np.sqrt(np.maximum(disc, 0)))
        length = np.linalg.norm(d, axis=1) / np.where(point, np.abs(T), 1.0)
    return np.where(point, hit & ((1.0 - s_enter) * length > tol), hit)
