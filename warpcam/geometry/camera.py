"""The finite pinhole camera ``P = K R [I | −C]`` and the builders of its intrinsics K.

Conventions (stated once, in docs/conventions.md; tested in ``tests/test_camera.py`` and ``tests/test_anatomy.py``):

- world → camera: ``x_cam = R (X − C)``; camera frame +z forward (optical axis), +x right, +y down.
- pixels: origin at the top-left corner of the top-left pixel, +u right, +v down, pixel centers at
  half-integers (the center of pixel (0, 0) is (0.5, 0.5)). OpenCV's integer-center convention is
  available explicitly (``pixel_convention="opencv"``), differing by 0.5 px in cx and cy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from .anatomy import (
    axis_planes_from_P,
    origin_image_from_P,
    principal_plane_from_P,
    vanishing_points_from_P,
)
from .checks import as_float_array, as_rotation, as_size, readonly
from .decompose import KRC_from_P, P_from_KRC

PIXEL_CONVENTIONS = ("corner", "opencv")


def _check_convention(pixel_convention: str) -> float:
    """Offset added to the corner-convention principal point for ``pixel_convention``."""
    if pixel_convention not in PIXEL_CONVENTIONS:
        raise ValueError(f"pixel_convention must be one of {PIXEL_CONVENTIONS}, got {pixel_convention!r}")
    return -0.5 if pixel_convention == "opencv" else 0.0


def as_K(K) -> np.ndarray:
    """Validate a calibration matrix: (3, 3), finite, upper triangular, positive focal lengths.

    Returns K scaled so ``K[2, 2] = 1``.
    """
    K = as_float_array("K", K, (3, 3))
    scale = np.abs(K).max()
    if np.abs(K[[1, 2, 2], [0, 0, 1]]).max() > 1e-12 * scale:
        raise ValueError(f"K must be upper triangular, got lower entries {K[[1, 2, 2], [0, 0, 1]]}")
    if K[2, 2] <= 0:
        raise ValueError(f"K[2, 2] must be positive (K is homogeneous; normalised to 1), got {K[2, 2]}")
    K = K / K[2, 2]
    K[[1, 2, 2], [0, 0, 1]] = 0.0
    if K[0, 0] <= 0 or K[1, 1] <= 0:
        raise ValueError(f"K must have positive focal lengths K[0, 0], K[1, 1], got {K[0, 0]}, {K[1, 1]}")
    return K


def K_from_params(fx_px, fy_px=None, cx_px=0.0, cy_px=0.0, skew_px=0.0) -> np.ndarray:
    """Calibration matrix from its five entries (pixels).

    .. math:: K = \\begin{bmatrix} f_x & s & c_x \\\\ 0 & f_y & c_y \\\\ 0 & 0 & 1 \\end{bmatrix}

    ``fy_px`` defaults to ``fx_px`` (square pixels).
    """
    fy_px = fx_px if fy_px is None else fy_px
    vals = as_float_array("K parameters (fx, fy, cx, cy, skew)", [fx_px, fy_px, cx_px, cy_px, skew_px], (5,))
    fx, fy, cx, cy, s = vals
    return as_K([[fx, s, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def K_from_focal_length(focal_length, m_x, m_y=None, *, cx_px=0.0, cy_px=0.0, skew_px=0.0) -> np.ndarray:
    """K from a focal length and pixels per unit length, the seed's eq. 3: ``α = f m``.

    Parameters
    ----------
    focal_length : float
        Focal length in any length unit (the seed uses world units).
    m_x, m_y : float
        Pixels per that unit along x and y (``m_y`` defaults to ``m_x``). Only the products
        ``f m_x`` and ``f m_y`` are identifiable from P.
    cx_px, cy_px, skew_px : float
        Principal point and skew in pixels.
    """
    m_y = m_x if m_y is None else m_y
    f, mx, my = as_float_array("(focal_length, m_x, m_y)", [focal_length, m_x, m_y], (3,))
    if f <= 0 or mx <= 0 or my <= 0:
        raise ValueError(f"focal_length, m_x and m_y must be positive, got {f}, {mx}, {my}")
    return K_from_params(f * mx, f * my, cx_px, cy_px, skew_px)


def K_from_pixel_pitch(
    focal_length_mm,
    pixel_pitch_um,
    width,
    height,
    *,
    pixel_pitch_y_um=None,
    cx_px=None,
    cy_px=None,
    skew_px=0.0,
    pixel_convention: str = "corner",
) -> np.ndarray:
    """K of a physical sensor: ``f_x = focal_length_mm · 1000 / pixel_pitch_um``.

    The principal point defaults to the image center in the chosen pixel convention
    (``(W/2, H/2)`` for ``"corner"``, ``((W − 1)/2, (H − 1)/2)`` for ``"opencv"``).
    """
    width, height = as_size("width", width), as_size("height", height)
    pitch_y = pixel_pitch_um if pixel_pitch_y_um is None else pixel_pitch_y_um
    f, px, py = as_float_array("(focal_length_mm, pixel_pitch_um, pixel_pitch_y_um)",
                               [focal_length_mm, pixel_pitch_um, pitch_y], (3,))
    if f <= 0 or px <= 0 or py <= 0:
        raise ValueError(f"focal length and pixel pitches must be positive, got {f} mm, {px} µm, {py} µm")
    off = _check_convention(pixel_convention)
    cx = width / 2 + off if cx_px is None else cx_px
    cy = height / 2 + off if cy_px is None else cy_px
    return K_from_params(f * 1000.0 / px, f * 1000.0 / py, cx, cy, skew_px)


def K_from_fov(
    fov_deg,
    width,
    height,
    *,
    axis: str = "horizontal",
    pixel_aspect: float = 1.0,
    pixel_convention: str = "corner",
) -> np.ndarray:
    """K of a centered camera from a full field of view (degrees) and a resolution.

    ``axis`` says which FOV is given: ``"horizontal"`` (across the width), ``"vertical"`` or
    ``"diagonal"``. ``pixel_aspect = f_x / f_y`` (1 for square pixels).
    """
    width, height = as_size("width", width), as_size("height", height)
    fov, aspect = as_float_array("(fov_deg, pixel_aspect)", [fov_deg, pixel_aspect], (2,))
    if not 0 < fov < 180:
        raise ValueError(f"fov_deg must lie in (0, 180) for a pinhole camera, got {fov}")
    if aspect <= 0:
        raise ValueError(f"pixel_aspect must be positive, got {aspect}")
    t, aspect = float(np.tan(np.radians(fov) / 2)), float(aspect)  # Python floats: overflow gives inf, no warning
    if axis == "horizontal":
        half = width / 2
    elif axis == "vertical":
        half = aspect * height / 2
    elif axis == "diagonal":
        half = float(np.hypot(width / 2, aspect * height / 2))
    else:
        raise ValueError(f"axis must be 'horizontal', 'vertical' or 'diagonal', got {axis!r}")
    fx = half / t if t > 0 else math.inf
    fy = fx / aspect
    if not (math.isfinite(fx) and math.isfinite(fy) and fy > 0):
        raise ValueError(f"fov_deg={fov} with pixel_aspect={aspect} gives a focal length that is not a finite "
                         f"positive number of pixels ({fx} px): the field of view is too small")
    off = _check_convention(pixel_convention)
    return K_from_params(fx, fy, width / 2 + off, height / 2 + off)


def K_from_K_pixel_convention(K, src: str, dst: str) -> np.ndarray:
    """Move K between pixel conventions: ``"corner"`` (warpcam) ↔ ``"opencv"`` (integer centers)."""
    K = as_K(K)
    shift = _check_convention(dst) - _check_convention(src)
    K = K.copy()
    K[:2, 2] += shift
    return K


class FieldOfView(NamedTuple):
    """Full field of view in degrees, between the rays through opposite image edges."""

    horizontal: float
    vertical: float
    diagonal: float


def _set_camera_fields(cam, P_from) -> None:
    """Validate and freeze the fields shared by both camera classes; ``P_from(K, R, C)`` gives P."""
    set_ = object.__setattr__
    set_(cam, "K", readonly(as_K(cam.K)))
    set_(cam, "R", readonly(as_rotation("R", cam.R)))
    set_(cam, "C", readonly(as_float_array("C", cam.C, (3,))))
    set_(cam, "width", as_size("width", cam.width))
    set_(cam, "height", as_size("height", cam.height))
    if cam.name is not None and not isinstance(cam.name, str):
        raise TypeError(f"name must be a str or None, got {type(cam.name).__name__}")
    set_(cam, "P", readonly(P_from(cam.K, cam.R, cam.C)))


def _orthographic_P_from_KRC(K, R, C) -> np.ndarray:
    """(3, 4) P of an orthographic camera: ``(u, v) = K (x_cam, y_cam, 1)``, last row (0, 0, 0, 1) (an affine P)."""
    Rt = np.hstack([R, (-R @ C)[:, None]])
    return np.vstack([K[:2, :2] @ Rt[:2] + np.outer(K[:2, 2], [0, 0, 0, 1]), [0.0, 0.0, 0.0, 1.0]])


@dataclass(frozen=True, eq=False)
class _CameraFields:
    """The fields both camera classes share, validated and frozen (read-only float64 arrays)."""

    K: np.ndarray
    R: np.ndarray
    C: np.ndarray
    width: int
    height: int
    name: str | None = field(default=None)
    P: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        _set_camera_fields(self, self._P_from_KRC)


@dataclass(frozen=True, eq=False)
class Camera(_CameraFields):
    """A finite pinhole camera ``P = K R [I | −C]`` with an image size.

    All arrays are stored read-only float64; the object is immutable.

    Parameters
    ----------
    K : (3, 3) array_like
        Calibration, upper triangular, positive focal lengths; stored with ``K[2, 2] = 1``.
    R : (3, 3) array_like
        Rotation world → camera (``x_cam = R (X − C)``), checked orthonormal with det +1.
    C : (3,) array_like
        Camera center in world coordinates.
    width, height : int
        Image size in pixels.
    name : str, optional
    """

    _P_from_KRC = staticmethod(P_from_KRC)

    # -- constructors ---------------------------------------------------------------------------
    @classmethod
    def from_P(cls, P, width, height, name: str | None = None) -> Camera:
        """Camera from a finite 3×4 P at any scale (see :func:`KRC_from_P`)."""
        K, R, C = KRC_from_P(P)
        return cls(K, R, C, width, height, name)

    @classmethod
    def look_at(cls, eye, target, up, K, width, height, name: str | None = None) -> Camera:
        """Camera at ``eye`` looking at ``target``, with world ``up`` appearing up (−y) in the image.

        Camera axes in world coordinates: ``z = (target − eye)/|·|``, ``x = z × up / |·|``,
        ``y = z × x``; R has rows x, y, z.
        """
        eye = as_float_array("eye", eye, (3,))
        target = as_float_array("target", target, (3,))
        up = as_float_array("up", up, (3,))
        z = target - eye
        if np.linalg.norm(z) == 0:
            raise ValueError("target must differ from eye")
        z = z / np.linalg.norm(z)
        x = np.cross(z, up)
        if np.linalg.norm(x) < 1e-12 * max(float(np.linalg.norm(up)), 1e-300):
            raise ValueError(f"up {up} must not be parallel to the viewing direction {z}")
        x = x / np.linalg.norm(x)
        x = x - (x @ z) * z  # z × up nearly 0 (up close to z) leaves rounding of x along z: remove it
        x = x / np.linalg.norm(x)
        y = np.cross(z, x)
        return cls(K, np.vstack([x, y, z]), eye, width, height, name)

    # -- derived quantities -----------------------------------------------------------------------
    @property
    def M(self) -> np.ndarray:
        """Left 3×3 block of P, ``K R``."""
        return self.P[:, :3]

    @property
    def p4(self) -> np.ndarray:
        """Last column of P, ``−K R C``: the homogeneous image of the world origin."""
        return self.P[:, 3]

    @property
    def t(self) -> np.ndarray:
        """Translation ``t = −R C`` of ``[R | t]`` (not the camera center)."""
        return -self.R @ self.C

    @property
    def principal_point(self) -> np.ndarray:
        """(cx, cy) in pixels, ``M m³`` dehomogenised (equals ``K[:2, 2]``)."""
        x0 = self.M @ self.M[2]
        return x0[:2] / x0[2]

    @property
    def principal_axis(self) -> np.ndarray:
        """Unit front-facing principal axis ``det(M) m³ / |m³|`` (equals ``R[2]``)."""
        m3 = self.M[2]
        return np.sign(np.linalg.det(self.M)) * m3 / np.linalg.norm(m3)

    @property
    def principal_plane(self) -> np.ndarray:
        """(4,) plane through C orthogonal to the principal axis; ``plane · (X, 1)`` is the depth."""
        return principal_plane_from_P(self.P)

    @property
    def axis_planes(self) -> np.ndarray:
        """(2, 4) planes through C imaged on the lines u = 0 and v = 0, unit normals."""
        return axis_planes_from_P(self.P)

    @property
    def vanishing_points(self) -> np.ndarray:
        """(3, 3) homogeneous images of the world X, Y, Z axes (w = 1 where finite)."""
        return vanishing_points_from_P(self.P)

    @property
    def origin_image(self) -> np.ndarray:
        """(3,) homogeneous image of the world origin (w = 1 where finite)."""
        return origin_image_from_P(self.P)

    @property
    def fov_deg(self) -> FieldOfView:
        """Full FOV (degrees): angles between rays through the mid-points of opposite edges
        (horizontal, vertical, through the principal point) and through opposite corners (diagonal)."""
        cx, cy = self.principal_point
        W, H = self.width, self.height
        Kinv = np.linalg.inv(self.K)

        def angle(a, b):
            ra, rb = Kinv @ np.array([*a, 1.0]), Kinv @ np.array([*b, 1.0])
            cos = ra @ rb / (np.linalg.norm(ra) * np.linalg.norm(rb))
            return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))

        return FieldOfView(angle((0, cy), (W, cy)), angle((cx, 0), (cx, H)), angle((0, 0), (W, H)))

    def world_to_camera(self, X) -> np.ndarray:
        """(N, 3) camera-frame coordinates ``R (X − C)`` of (N, 3) world points."""
        X = as_float_array("X", X, (None, 3))
        return (X - self.C) @ self.R.T

    def __repr__(self) -> str:
        fx, fy = self.K[0, 0], self.K[1, 1]
        return (f"Camera(name={self.name!r}, {self.width}x{self.height}, fx={fx:.6g}, fy={fy:.6g}, "
                f"C={np.array2string(self.C, precision=6)})")


@dataclass(frozen=True, eq=False)
class OrthographicCamera(_CameraFields):
    """An orthographic camera: a camera at infinity (its P is affine), e.g. Blender's ``'ORTHO'`` camera.

    ``x_cam = R (X − C)``; the image is ``u = fx x + s y + cx``, ``v = fy y + cy`` (K's entries, pixels
    per world unit), whatever the depth ``z``. C is a point on the camera's plane (Blender: the camera
    location), so the depth ``z = r³ · (X − C)`` along the viewing direction is what near/far clip.

    Parameters
    ----------
    K : (3, 3) array_like
        ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]`` with fx, fy in pixels per world unit.
    R : (3, 3) array_like
        Rotation world → camera.
    C : (3,) array_like
        A point on the camera plane.
    width, height : int
    """

    _P_from_KRC = staticmethod(_orthographic_P_from_KRC)

    @property
    def direction(self) -> np.ndarray:
        """Unit viewing direction in world coordinates (``R[2]``); ``center_from_P`` gives ±it."""
        return self.R[2].copy()

    def depth(self, X) -> np.ndarray:
        """(N,) depth ``r³ · (X − C)`` of (N, 3) world points along the viewing direction."""
        X = as_float_array("X", X, (None, 3))
        return (X - self.C) @ self.R[2]
