"""Star catalogs as NumPy arrays, and their unit direction vectors at an epoch.

The readers (Hipparcos-2, CSV, tetra3) live in :mod:`warpcam.io.catalogs` and return a :class:`StarCatalog`;
the one piece of math, proper-motion propagation, is :meth:`StarCatalog.directions`.

Frames and units
----------------
Positions are ICRS right ascension and declination in radians (the axes of the J2000 equatorial frame to
~20 mas), at the catalog's epoch ``epoch_jyear`` (Julian years, TT: J2000.0 = 2000.0, Hipparcos = 1991.25).
Proper motions are ``pm_ra_mas_yr`` = μα* = μα cos δ (the Hipparcos convention, already including cos δ) and
``pm_dec_mas_yr`` = μδ, in mas per Julian year. Directions are barycentric: no parallax shift for the
observer's position, no aberration, no light deflection.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..geometry.attitude import radec_from_unit_vector, tangent_frame_from_radec, unit_vector_from_radec
from ..geometry.checks import readonly

#: Epoch of the Hipparcos-2 astrometry (Julian year, TT).
HIP2_EPOCH_JYEAR = 1991.25
#: One milliarcsecond in radians.
MAS_RAD = math.pi / (180.0 * 3600.0 * 1000.0)


def _float_column(name: str, value, n: int) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},) like ids, got {arr.shape}")
    return arr


@dataclass(frozen=True, eq=False)
class StarCatalog:
    """Stars as column arrays (all of length N), read-only.

    Attributes
    ----------
    ids : (N,) int64
        Catalog identifiers (HIP numbers for Hipparcos).
    ra_rad, dec_rad : (N,) float64
        ICRS right ascension and declination at ``epoch_jyear``, radians; dec in [−π/2, π/2].
    pm_ra_mas_yr, pm_dec_mas_yr : (N,) float64
        Proper motion μα* = μα cos δ and μδ, mas per Julian year (0 where unknown).
    parallax_mas : (N,) float64
        Parallax, mas (NaN where unknown). Not used for directions (barycentric).
    mag : (N,) float64
        Magnitude in the catalog's band (Hp for Hipparcos).
    b_v : (N,) float64
        B − V colour index (NaN where unknown).
    epoch_jyear : float
        Epoch of the positions, Julian years (TT).
    name : str
    """

    ids: np.ndarray
    ra_rad: np.ndarray
    dec_rad: np.ndarray
    pm_ra_mas_yr: np.ndarray
    pm_dec_mas_yr: np.ndarray
    parallax_mas: np.ndarray
    mag: np.ndarray
    b_v: np.ndarray
    epoch_jyear: float = HIP2_EPOCH_JYEAR
    name: str = field(default="")

    def __post_init__(self):
        set_ = object.__setattr__
        ids = np.asarray(self.ids)
        if ids.ndim != 1 or not (np.issubdtype(ids.dtype, np.integer) or ids.size == 0):
            raise ValueError(f"ids must be a 1-D integer array, got shape {ids.shape} dtype {ids.dtype}")
        n = len(ids)
        set_(self, "ids", readonly(ids, np.int64))
        for name in ("ra_rad", "dec_rad", "pm_ra_mas_yr", "pm_dec_mas_yr", "parallax_mas", "mag", "b_v"):
            arr = _float_column(name, getattr(self, name), n)
            if name not in ("parallax_mas", "b_v") and not np.all(np.isfinite(arr)):
                i = int(np.flatnonzero(~np.isfinite(arr))[0])
                raise ValueError(f"{name} must be finite, got {arr[i]} for star {int(ids[i])} (row {i})")
            set_(self, name, readonly(arr))
        if np.any(np.abs(self.dec_rad) > math.pi / 2):
            i = int(np.flatnonzero(np.abs(self.dec_rad) > math.pi / 2)[0])
            raise ValueError(f"dec_rad must lie in [−π/2, π/2], got {self.dec_rad[i]} for star {int(ids[i])}")
        epoch = float(self.epoch_jyear)
        if not math.isfinite(epoch):
            raise ValueError(f"epoch_jyear must be finite, got {self.epoch_jyear}")
        set_(self, "epoch_jyear", epoch)
        if not isinstance(self.name, str):
            raise TypeError(f"name must be a str, got {type(self.name).__name__}")

    def __len__(self) -> int:
        return len(self.ids)

    def __repr__(self) -> str:
        lo, hi = (f"{self.mag.min():.2f}", f"{self.mag.max():.2f}") if len(self) else ("-", "-")
        return f"StarCatalog(name={self.name!r}, {len(self)} stars, mag {lo}..{hi}, epoch J{self.epoch_jyear:g})"

    def select(self, index) -> StarCatalog:
        """A new catalog of the rows ``index`` selects (boolean mask of length N, or integer indices)."""
        idx = np.asarray(index)
        if idx.dtype == bool and idx.shape != (len(self),):
            raise ValueError(f"a boolean mask must have shape ({len(self)},), got {idx.shape}")
        cols = {k: getattr(self, k)[idx] for k in ("ids", "ra_rad", "dec_rad", "pm_ra_mas_yr", "pm_dec_mas_yr",
                                                  "parallax_mas", "mag", "b_v")}
        return StarCatalog(**cols, epoch_jyear=self.epoch_jyear, name=self.name)

    def directions(self, epoch_jyear: float | None = None) -> np.ndarray:
        """(N, 4) float64 homogeneous unit directions ``(x, y, z, 0)`` in ICRS at ``epoch_jyear``.

        Proper motion is propagated rigorously as uniform space motion of the unit vector with zero radial
        velocity (ESA 1997, *The Hipparcos Catalogue* Vol. 1 §1.5.5, eq. 1.5.56 with ζ = 0), not linearly
        in (α, δ), so it stays exact near the poles:

        .. math::
            \\mathbf u(t) = \\frac{\\mathbf r_0 + \\tau(\\mathbf p\\,\\mu_{\\alpha*} + \\mathbf q\\,\\mu_\\delta)}
                                 {|\\mathbf r_0 + \\tau(\\mathbf p\\,\\mu_{\\alpha*} + \\mathbf q\\,\\mu_\\delta)|},
            \\quad \\tau = t - t_0,

        with ``r0 = (cos δ cos α, cos δ sin α, sin δ)``, east ``p = (−sin α, cos α, 0)`` and north
        ``q = (−sin δ cos α, −sin δ sin α, cos δ)``. The angle moved is ``atan(|μ| τ)``. Unknown radial
        velocities (perspective acceleration) are neglected: below 1 mas over a century for all but a few
        nearby stars.

        Parameters
        ----------
        epoch_jyear : float, optional
            Julian year (TT) of the directions; default the catalog's epoch (no propagation).

        Examples
        --------
        >>> cat = StarCatalog([1], [0.0], [0.0], [0.0], [1000.0], [np.nan], [5.0], [np.nan], epoch_jyear=2000.0)
        >>> d = cat.directions(2010.0)  # 10″ north after 10 years
        >>> round(float(np.degrees(np.arcsin(d[0, 2])) * 3600), 6)
        10.0
        """
        t = self.epoch_jyear if epoch_jyear is None else float(epoch_jyear)
        if not math.isfinite(t):
            raise ValueError(f"epoch_jyear must be finite, got {epoch_jyear}")
        tau = t - self.epoch_jyear
        out = np.zeros((len(self), 4))
        if tau == 0.0:
            out[:, :3] = unit_vector_from_radec(self.ra_rad, self.dec_rad)
            return out
        r0, p, q = tangent_frame_from_radec(self.ra_rad, self.dec_rad)
        mu_a = self.pm_ra_mas_yr * (MAS_RAD * tau)
        mu_d = self.pm_dec_mas_yr * (MAS_RAD * tau)
        u = r0 + (p * mu_a[:, None] + q * mu_d[:, None])
        out[:, :3] = u / np.linalg.norm(u, axis=1, keepdims=True)
        return out


# ---------------------------------------------------------------------------------------------------
# synthetic skies


def synthetic_catalog(
    n: int,
    seed: int = 0,
    *,
    mag_min: float = -1.0,
    mag_max: float = 10.0,
    slope: float = 0.5,
    center_radec_deg=None,
    radius_deg: float = 180.0,
    epoch_jyear: float = 2000.0,
) -> StarCatalog:
    """``n`` stars uniform on the sphere (or a cap), with realistic magnitude counts.

    Magnitudes follow cumulative counts ``N(<m) ∝ 10^(slope · m)`` on ``[mag_min, mag_max]`` (``slope`` ≈ 0.5:
    about three times as many stars per magnitude fainter), drawn by inverse CDF:

    .. math:: m = \\frac{1}{s}\\log_{10}\\left(10^{s m_{min}} + U\\,(10^{s m_{max}} - 10^{s m_{min}})\\right)

    Parameters
    ----------
    n : int
    seed : int
        NumPy ``default_rng`` seed.
    center_radec_deg : (2,) optional
        Center (RA, Dec) of a cap of angular radius ``radius_deg`` to fill uniformly (default: whole sky).
    radius_deg : float
        Cap radius in (0, 180].
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise ValueError(f"n must be a non-negative integer, got {n!r}")
    if not (math.isfinite(mag_min) and math.isfinite(mag_max) and mag_min < mag_max):
        raise ValueError(f"need finite mag_min < mag_max, got {mag_min}, {mag_max}")
    if not (math.isfinite(slope) and slope > 0):
        raise ValueError(f"slope must be positive, got {slope}")
    if not 0 < radius_deg <= 180:
        raise ValueError(f"radius_deg must lie in (0, 180], got {radius_deg}")
    rng = np.random.default_rng(seed)
    n = int(n)
    # uniform in a cap about +z: cos θ uniform on [cos r, 1]
    cos_t = rng.uniform(math.cos(math.radians(radius_deg)), 1.0, n)
    phi = rng.uniform(0.0, 2 * math.pi, n)
    sin_t = np.sqrt(np.maximum(0.0, 1.0 - cos_t * cos_t))
    v = np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t], axis=1)
    if center_radec_deg is not None:
        ra0, dec0 = np.radians(np.asarray(center_radec_deg, dtype=np.float64).reshape(2))
        r0, e0, n0 = tangent_frame_from_radec(ra0, dec0)
        v = v @ np.stack([e0, n0, r0])  # cap axis +z → r0
    a_lo, a_hi = 10.0 ** (slope * mag_min), 10.0 ** (slope * mag_max)
    mag = np.log10(a_lo + rng.uniform(0.0, 1.0, n) * (a_hi - a_lo)) / slope
    ra, dec = radec_from_unit_vector(v)
    return StarCatalog(
        ids=np.arange(n, dtype=np.int64),
        ra_rad=ra,
        dec_rad=dec,
        pm_ra_mas_yr=np.zeros(n),
        pm_dec_mas_yr=np.zeros(n),
        parallax_mas=np.full(n, math.nan),
        mag=np.clip(mag, mag_min, mag_max),
        b_v=np.full(n, math.nan),
        epoch_jyear=epoch_jyear,
        name=f"synthetic(n={n}, seed={seed})",
    )
