"""Inertial attitudes of star-pointing cameras: (RA, Dec, roll) ↔ R, and a star-tracker camera builder.

Pure float64 NumPy. The world frame is ICRS (equatorial: +x to RA 0, Dec 0; +z to the north celestial
pole); R maps world to camera, ``x_cam = R X``, camera +z forward, +x right, +y down (image "up" is −y).

Convention
----------
At a boresight (α, δ) let ``r = (cos δ cos α, cos δ sin α, sin δ)`` (the boresight), ``e = (−sin α, cos α, 0)``
(local east) and ``n = (−sin δ cos α, −sin δ sin α, cos δ)`` (local celestial north). With roll ρ:

.. math::
    R = R_z(\\rho) \\begin{bmatrix} -\\mathbf e^T \\\\ -\\mathbf n^T \\\\ \\mathbf r^T \\end{bmatrix},\\qquad
    R_z(\\rho) = \\begin{bmatrix} \\cos\\rho & \\sin\\rho & 0 \\\\ -\\sin\\rho & \\cos\\rho & 0 \\\\ 0 & 0 & 1
    \\end{bmatrix}

- **roll = 0**: celestial north projects to image up (−v), east to image left (−u): the sky as seen
  looking out, as in astronomical images.
- **positive roll**: the projected north direction turns from image up towards image left, i.e.
  counter-clockwise on the image as displayed (+u right, +v down): north points along
  ``(du, dv) ∝ (−sin ρ, −cos ρ)`` and east along ``(−cos ρ, sin ρ)``. Equivalently the camera turns
  clockwise about its boresight as seen from behind it (its up vector goes from north towards west).
- At the poles (δ = ±90°) RA is free; :func:`radec_roll_from_R` then returns the RA that ``atan2`` gives and
  the roll that reproduces R with it.
"""

from __future__ import annotations

import math

import numpy as np

from .camera import Camera, K_from_fov, K_from_pixel_pitch
from .checks import as_float_array, as_rotation


def unit_vector_from_radec(ra_rad, dec_rad) -> np.ndarray:
    """(..., 3) ICRS unit vectors ``r = (cos δ cos α, cos δ sin α, sin δ)`` of right ascension α, declination δ.

    Parameters
    ----------
    ra_rad, dec_rad : float or array_like
        Radians, broadcast against each other.

    Examples
    --------
    >>> unit_vector_from_radec(np.pi / 2, 0.0).round(12) + 0.0
    array([0., 1., 0.])
    """
    ra, dec = np.asarray(ra_rad, dtype=np.float64), np.asarray(dec_rad, dtype=np.float64)
    cd = np.cos(dec)
    return np.stack(np.broadcast_arrays(cd * np.cos(ra), cd * np.sin(ra), np.sin(dec)), axis=-1)


def tangent_frame_from_radec(ra_rad, dec_rad) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The unit vector ``r`` of (α, δ) and the local east ``e`` and celestial north ``n`` there, each (..., 3).

    ``e = (−sin α, cos α, 0)``, ``n = (−sin δ cos α, −sin δ sin α, cos δ)``: with ``r`` a right-handed
    orthonormal triad (``e × n = r``), the frame proper motions and attitudes are written in.

    Parameters
    ----------
    ra_rad, dec_rad : float or array_like
        Radians, broadcast against each other.
    """
    ra, dec = np.broadcast_arrays(np.asarray(ra_rad, dtype=np.float64), np.asarray(dec_rad, dtype=np.float64))
    ca, sa, cd, sd = np.cos(ra), np.sin(ra), np.cos(dec), np.sin(dec)
    e = np.stack([-sa, ca, np.zeros_like(ra)], axis=-1)
    n = np.stack([-sd * ca, -sd * sa, cd], axis=-1)
    return unit_vector_from_radec(ra, dec), e, n


def radec_from_unit_vector(v) -> tuple[np.ndarray, np.ndarray]:
    """(ra_rad, dec_rad) of (..., 3) direction vectors (any length > 0): RA in [0, 2π), Dec in [−π/2, π/2].

    ``α = atan2(y, x) mod 2π``, ``δ = atan2(z, √(x² + y²))`` (accurate at the poles, unlike ``asin z``); the
    inverse of :func:`unit_vector_from_radec`.
    """
    v = as_float_array("v", v)
    if v.shape[-1:] != (3,):
        raise ValueError(f"v must have shape (..., 3), got {v.shape}")
    ra = np.mod(np.arctan2(v[..., 1], v[..., 0]), 2 * np.pi)
    ra = np.where(ra == 2 * np.pi, 0.0, ra)
    return ra, np.arctan2(v[..., 2], np.hypot(v[..., 0], v[..., 1]))


def R_from_radec_roll(ra_deg, dec_deg, roll_deg) -> np.ndarray:
    """(3, 3) rotation world (ICRS) → camera with boresight (+z) at (RA, Dec) and the given roll.

    Parameters
    ----------
    ra_deg, dec_deg : float
        Boresight, degrees; dec in [−90, 90].
    roll_deg : float
        0: celestial north up (−y) in the image, east left; positive: north turns counter-clockwise on the
        displayed image (see the module docstring).

    Examples
    --------
    >>> R = R_from_radec_roll(0.0, 0.0, 0.0)
    >>> R.round(12) + 0.0
    array([[ 0., -1.,  0.],
           [ 0.,  0., -1.],
           [ 1.,  0.,  0.]])
    """
    ra, dec, roll = as_float_array("(ra_deg, dec_deg, roll_deg)", [ra_deg, dec_deg, roll_deg], (3,))
    if not -90.0 <= dec <= 90.0:
        raise ValueError(f"dec_deg must lie in [−90, 90], got {dec}")
    r, e, n = tangent_frame_from_radec(math.radians(ra), math.radians(dec))
    c, s = math.cos(math.radians(roll)), math.sin(math.radians(roll))
    x0, y0 = -e, -n
    return np.stack([c * x0 + s * y0, -s * x0 + c * y0, r])


def radec_roll_from_R(R) -> tuple[float, float, float]:
    """(ra_deg, dec_deg, roll_deg) of a world → camera rotation, the inverse of :func:`R_from_radec_roll`.

    RA in [0, 360), Dec in [−90, 90], roll in (−180, 180].
    """
    R = as_rotation("R", R)
    ra, dec = (float(a) for a in radec_from_unit_vector(R[2]))
    _, e, n = tangent_frame_from_radec(ra, dec)
    x = R[0]
    # x = −cos ρ e − sin ρ n
    roll = math.degrees(math.atan2(-(x @ n), -(x @ e)))
    ra_deg = math.degrees(ra) % 360.0
    if ra_deg == 360.0:
        ra_deg = 0.0
    return ra_deg, math.degrees(dec), 180.0 if roll == -180.0 else roll


def star_tracker_camera(fov_deg, width, height, pixel_pitch_um, ra_deg, dec_deg, roll_deg, *,
                        axis: str = "horizontal", name: str | None = None) -> Camera:
    """A centered pinhole star camera at the origin (C = 0) pointing at (RA, Dec) with a roll.

    The focal length follows from the field of view, ``f_px = (W/2) / tan(fov/2)`` for ``axis="horizontal"``
    (``"vertical"``, ``"diagonal"`` as in :func:`K_from_fov`), and the physical focal length from the pitch,
    ``focal_length_mm = f_px · pixel_pitch_um / 1000`` (K is built through :func:`K_from_pixel_pitch`).

    Parameters
    ----------
    fov_deg : float
        Full field of view, degrees, across ``axis``.
    width, height : int
        Pixels.
    pixel_pitch_um : float
        Pixel pitch, µm (square pixels).
    ra_deg, dec_deg, roll_deg : float
        Attitude, see :func:`R_from_radec_roll`.

    Examples
    --------
    >>> cam = star_tracker_camera(20.0, 1024, 1024, 5.5, 90.0, 30.0, 0.0)
    >>> round(cam.fov_deg.horizontal, 9), cam.C.tolist()
    (20.0, [0.0, 0.0, 0.0])
    """
    pitch = as_float_array("pixel_pitch_um", pixel_pitch_um)
    if pitch.shape != () or not pitch > 0:
        raise ValueError(f"pixel_pitch_um must be a positive number, got {pixel_pitch_um!r}")
    f_px = K_from_fov(fov_deg, width, height, axis=axis)[0, 0]
    K = K_from_pixel_pitch(f_px * float(pitch) / 1000.0, float(pitch), width, height)
    return Camera(K, R_from_radec_roll(ra_deg, dec_deg, roll_deg), np.zeros(3), width, height, name)
