"""Occluding bodies (spheres, ellipsoids) and the float64 line-of-sight reference."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .attitude import unit_vector_from_radec
from .checks import as_float_array, as_points, as_rotation


@dataclass(frozen=True, eq=False)
class Ellipsoid:
    """A triaxial ellipsoid ``|diag(1/radii) R_body (X − center)| = 1``.

    Parameters
    ----------
    center : (3,) array_like
        Center in world coordinates (metres, or whatever unit the scene uses).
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
        return cls(np.asarray(center, dtype=np.float64), np.full(3, float(radius)), name=name)

    @property
    def S(self) -> np.ndarray:
        """(3, 3) world vector → unit-sphere frame: ``diag(1/radii) R_body``."""
        return self.R_body / self.radii[:, None]

    def unit_frame(self, X) -> np.ndarray:
        """(N, 3) points in the body's unit-sphere frame."""
        X = as_float_array("X", X, (None, 3))
        return (X - self.center) @ self.S.T


#: WGS-84 Earth (ECEF, metres): a = 6378137, f = 1/298.257223563.
WGS84 = Ellipsoid(np.zeros(3), np.array([6378137.0, 6378137.0, 6378137.0 * (1 - 1 / 298.257223563)]), name="WGS-84")
#: The Moon as a sphere of IAU mean radius 1737.4 km (metres).
MOON = Ellipsoid.sphere([0.0, 0.0, 0.0], 1737400.0, name="Moon")


def _revolution_axes(body: Ellipsoid) -> tuple[float, float]:
    """(a, b) of an ellipsoid of revolution (radii a, a, b); ValueError for a triaxial one."""
    if not isinstance(body, Ellipsoid):
        raise TypeError(f"body must be an Ellipsoid, got {type(body).__name__}")
    a, b = float(body.radii[0]), float(body.radii[2])
    if not np.isclose(body.radii[1], a, rtol=1e-12):
        raise ValueError(f"geodetic coordinates need an ellipsoid of revolution (radii a, a, b), got {body.radii}")
    return a, b


def radii_of_curvature(lat_rad, body: Ellipsoid = WGS84) -> tuple[np.ndarray, np.ndarray]:
    """Meridian and prime-vertical radii of curvature ``(M, N)`` at geodetic latitude ``lat_rad``.

    .. math::
        N = \\frac{a}{\\sqrt{1 - e^2 \\sin^2\\varphi}},\\qquad
        M = \\frac{a (1 - e^2)}{(1 - e^2 \\sin^2\\varphi)^{3/2}},\\qquad e^2 = 1 - b^2/a^2

    Parameters
    ----------
    lat_rad : float or array_like
        Geodetic latitude, radians.
    body : Ellipsoid
        An ellipsoid of revolution (radii a, a, b), in its own length unit.
    """
    a, b = _revolution_axes(body)
    e2 = 1.0 - (b / a) ** 2
    w = np.sqrt(1.0 - e2 * np.sin(np.asarray(lat_rad, dtype=np.float64)) ** 2)
    return a * (1.0 - e2) / w**3, a / w


def ecef_from_geodetic(lat_deg, lon_deg, h_m, body: Ellipsoid = WGS84) -> np.ndarray:
    """(N, 3) points from geodetic latitude, longitude (degrees) and height along the normal (metres).

    In the body frame (ECEF for the Earth) ``x = ((N + h) cos φ cos λ, (N + h) cos φ sin λ, (N (1 − e²) + h) sin φ)``
    with the prime-vertical radius N (:func:`radii_of_curvature`); returned in world coordinates,
    ``X = center + R_bodyᵀ x`` (for :data:`WGS84`, centered and unrotated, X = x).

    Parameters
    ----------
    lat_deg, lon_deg, h_m : float or array_like
        Broadcast against each other; the result is flattened to (N, 3).
    body : Ellipsoid
        An ellipsoid of revolution (radii a, a, b).

    Examples
    --------
    >>> ecef_from_geodetic(0.0, 90.0, 0.0).round(6) + 0.0
    array([[      0., 6378137.,       0.]])
    """
    lat, lon = np.radians(as_float_array("lat_deg", lat_deg)), np.radians(as_float_array("lon_deg", lon_deg))
    h = as_float_array("h_m", h_m)
    a, b = _revolution_axes(body)
    _, N = radii_of_curvature(lat, body)
    up = unit_vector_from_radec(lon, lat)  # the geodetic normal: the same formula as (RA, Dec) → unit vector
    x = np.array((N + h)[..., None] * up)
    x[..., 2] = (N * (b / a) ** 2 + h) * up[..., 2]  # (1 − e²) = b²/a²
    return x.reshape(-1, 3) @ body.R_body + body.center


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
