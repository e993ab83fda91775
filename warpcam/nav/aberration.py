"""Apparent star directions: stellar parallax for the observer's position and relativistic aberration for its
velocity (annual, from the Earth's motion, plus the spacecraft's orbital velocity).

Pure float64 NumPy. Directions are ICRS/BCRS unit vectors. Light deflection by the Sun (< 0.4 µas in the
aberration formula here, ≤ 1.75″ only at the solar limb) is not modelled.

- **Parallax** (barycentric → observer), for a star of parallax ϖ seen from ``p`` (au, from the solar-system
  barycenter): the star is at ``u/ϖ`` au, so

  .. math:: \\mathbf u' = \\frac{\\mathbf u - \\varpi\\,\\mathbf p}{|\\mathbf u - \\varpi\\,\\mathbf p|}

  (ERFA ``eraPmpx`` with no proper-motion interval), at most ϖ: 0.77″ for Proxima from 1 au.
- **Aberration** (natural → proper direction) for an observer moving with ``β = v/c``, ``γ⁻¹ = √(1 − β²)``
  (Explanatory Supplement 3rd ed., eq. 7.40, rigorously normalised; ERFA ``eraAb`` without its
  solar-potential term):

  .. math:: \\mathbf u'' = \\frac{\\gamma^{-1}\\,\\mathbf u' + \\big(1 + \\frac{\\mathbf u'\\cdot\\boldsymbol\\beta}
            {1 + \\gamma^{-1}}\\big)\\,\\boldsymbol\\beta}{1 + \\mathbf u'\\cdot\\boldsymbol\\beta}

  The star moves towards the apex of the motion by ``≈ β sin θ``: up to 20.5″ for the Earth's 29.8 km/s,
  another 5″ for a 7.5 km/s low Earth orbit. ``v`` is the observer's total **barycentric** velocity (the
  Earth's plus the spacecraft's relative to the Earth; the Galilean sum errs by ~β², 1e-8″).
"""

from __future__ import annotations

import math

import numpy as np

from ..data.catalogs import MAS_RAD, StarCatalog
from ..geometry.checks import as_float_array

#: Speed of light, m/s (exact).
C_M_S = 299_792_458.0
#: Astronomical unit, m (IAU 2012, exact).
AU_M = 149_597_870_700.0
#: Days per Julian year.
JULIAN_YEAR_D = 365.25


def _unit_rows(name: str, u) -> np.ndarray:
    u = as_float_array(name, u)
    if u.ndim != 2 or u.shape[1] not in (3, 4):
        raise ValueError(f"{name} must have shape (N, 3) or (N, 4) (homogeneous, w = 0), got {u.shape}")
    u = u[:, :3]
    n = np.linalg.norm(u, axis=1)
    if np.any(np.abs(n - 1.0) > 1e-9):
        i = int(np.flatnonzero(np.abs(n - 1.0) > 1e-9)[0])
        raise ValueError(f"{name} must hold unit vectors, row {i} has length {n[i]!r}")
    return u


def proper_from_natural(u_natural, velocity_m_s) -> np.ndarray:
    """(N, 3) proper (aberrated) directions of (N, 3) natural directions for an observer's barycentric velocity.

    Parameters
    ----------
    u_natural : (N, 3) or (N, 4) array_like
        Unit directions to the stars as seen by an observer at rest (after parallax), ICRS.
    velocity_m_s : (3,) array_like
        Observer's barycentric velocity, m/s, ICRS axes; |v| < c.

    Examples
    --------
    >>> u = proper_from_natural([[1.0, 0.0, 0.0]], [0.0, 29_780.0, 0.0])  # apex 90° away: the full 20.5″
    >>> round(float(np.degrees(np.arctan2(u[0, 1], u[0, 0])) * 3600), 3)
    20.489
    """
    u = _unit_rows("u_natural", u_natural)
    beta = as_float_array("velocity_m_s", velocity_m_s, (3,)) / C_M_S
    b2 = float(beta @ beta)
    if not b2 < 1.0:
        raise ValueError(f"velocity_m_s must be slower than light, got |v| = {math.sqrt(b2) * C_M_S:.6g} m/s")
    bm1 = math.sqrt(1.0 - b2)
    ub = u @ beta
    p = bm1 * u + (1.0 + ub / (1.0 + bm1))[:, None] * beta
    return p / np.linalg.norm(p, axis=1, keepdims=True)


def observed_from_barycentric(u_bary, parallax_mas, position_au) -> np.ndarray:
    """(N, 3) directions seen from ``position_au`` of stars at barycentric directions ``u_bary`` and parallax ϖ.

    Parameters
    ----------
    u_bary : (N, 3) or (N, 4) array_like
        Barycentric unit directions (e.g. :meth:`StarCatalog.directions`).
    parallax_mas : (N,) array_like
        Parallaxes, mas; NaN (unknown) and negative values are treated as 0 (no shift).
    position_au : (3,) array_like
        Observer's position from the solar-system barycenter, au (ICRS axes).
    """
    u = _unit_rows("u_bary", u_bary)
    plx = np.asarray(parallax_mas, dtype=np.float64)
    if plx.shape != (len(u),):
        raise ValueError(f"parallax_mas must have shape ({len(u)},) like u_bary, got {plx.shape}")
    plx = np.where(np.isfinite(plx) & (plx > 0), plx, 0.0) * MAS_RAD
    p = as_float_array("position_au", position_au, (3,))
    out = u - plx[:, None] * p
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def earth_state_approx(epoch_jyear: float) -> tuple[np.ndarray, np.ndarray]:
    """Low-precision heliocentric position (au) and velocity (m/s) of the Earth, ICRS axes (≈ mean equator of
    J2000), from the Sun's low-precision ephemeris (*Astronomical Almanac*, section C, "Low precision formulas
    for the Sun", good to 0.01° in longitude, 1950–2050):

    ``n = JD − 2451545.0``, ``L = 280.460° + 0.9856474° n``, ``g = 357.528° + 0.9856003° n``,
    ``λ = L + 1.915° sin g + 0.020° sin 2g``, ``R = 1.00014 − 0.01671 cos g − 0.00014 cos 2g`` au,
    ``ε = 23.439°``, with L moved from the equinox of date to J2000 by the general precession (1.397° per
    century); the Earth is at ``−R (cos λ, cos ε sin λ, sin ε sin λ)`` and its velocity is the
    analytic time derivative. The velocity errs by ≲ 0.1 % (the heliocentric–barycentric difference and the
    truncated series; ≲ 0.1 % over 1960–2050 against ERFA eraEpv00), so annual aberration by ≲ 0.03″; pass an
    accurate ephemeris velocity (e.g. ``erfa.epv00``) for better.

    Parameters
    ----------
    epoch_jyear : float
        Julian year (TT): J2000.0 = 2000.0.
    """
    t = float(epoch_jyear)
    if not math.isfinite(t):
        raise ValueError(f"epoch_jyear must be finite, got {epoch_jyear}")
    n = (t - 2000.0) * JULIAN_YEAR_D
    d2r = math.pi / 180.0
    # L is referred to the mean equinox of date; minus the general precession in longitude (1.397° per
    # century) gives the J2000 equinox, so the vector is in (ecliptic-of-J2000 → ICRS) axes.
    L, dL = (280.460 + (0.9856474 - 1.397 / 36525.0) * n) * d2r, (0.9856474 - 1.397 / 36525.0) * d2r
    g, dg = (357.528 + 0.9856003 * n) * d2r, 0.9856003 * d2r
    lam = L + (1.915 * math.sin(g) + 0.020 * math.sin(2 * g)) * d2r
    dlam = dL + (1.915 * math.cos(g) + 0.040 * math.cos(2 * g)) * d2r * dg
    R = 1.00014 - 0.01671 * math.cos(g) - 0.00014 * math.cos(2 * g)
    dR = (0.01671 * math.sin(g) + 0.00028 * math.sin(2 * g)) * dg
    eps = 23.439 * d2r
    ce, se = math.cos(eps), math.sin(eps)
    sun_dir = np.array([math.cos(lam), ce * math.sin(lam), se * math.sin(lam)])
    dsun_dir = np.array([-math.sin(lam), ce * math.cos(lam), se * math.cos(lam)]) * dlam
    pos = -R * sun_dir
    vel_au_d = -(dR * sun_dir + R * dsun_dir)
    return pos, vel_au_d * AU_M / 86400.0


def apparent_directions(catalog: StarCatalog, *, epoch_jyear: float | None = None, velocity_m_s=None,
                        position_au=None) -> np.ndarray:
    """(N, 4) homogeneous apparent directions ``(x, y, z, 0)`` of a catalog's stars for a moving observer.

    Proper motion to ``epoch_jyear`` (:meth:`StarCatalog.directions`), then parallax for ``position_au``
    (:func:`observed_from_barycentric`), then aberration for ``velocity_m_s`` (:func:`proper_from_natural`).

    Parameters
    ----------
    catalog : StarCatalog
    epoch_jyear : float, optional
        Default: the catalog's epoch.
    velocity_m_s : (3,) array_like, optional
        Observer's barycentric velocity, m/s (None: no aberration). For a spacecraft near the Earth, the Earth's
        velocity (:func:`earth_state_approx` or an ephemeris) plus the spacecraft's.
    position_au : (3,) array_like, optional
        Observer's barycentric position, au (None: no parallax).
    """
    if not isinstance(catalog, StarCatalog):
        raise TypeError(f"catalog must be a StarCatalog, got {type(catalog).__name__}")
    d = catalog.directions(epoch_jyear)
    u = d[:, :3]
    if position_au is not None:
        u = observed_from_barycentric(u, catalog.parallax_mas, position_au)
    if velocity_m_s is not None:
        u = proper_from_natural(u, velocity_m_s)
    out = np.zeros((len(u), 4))
    out[:, :3] = u
    return out
