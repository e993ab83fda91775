"""Blender camera parameters ↔ warpcam cameras (K, R, C), in float64 NumPy. Imports no ``bpy``.

The formulas are Blender's own viewplane (``BKE_camera_params_compute_viewplane`` in blenkernel
``camera.cc``), checked against Blender itself (``tests/test_blender_bpy.py``, ``tests/test_render_check.py``):

.. math::

    W = \\lfloor r_x p / 100 \\rfloor, \\quad H = \\lfloor r_y p / 100 \\rfloor, \\quad
    \\pi = a_y / a_x, \\quad
    v = \\begin{cases} W & \\text{fit horizontal} \\\\ \\pi H & \\text{fit vertical} \\end{cases}

    f_x = \\frac{\\ell}{s_{mm}} v, \\quad f_y = f_x / \\pi, \\quad
    c_x = W/2 - \\sigma_x v, \\quad c_y = H/2 + \\sigma_y v / \\pi

with lens ℓ, resolution ``(r_x, r_y)``, percentage p, pixel aspect ``(a_x, a_y)``, shift
``(σ_x, σ_y)``. ``AUTO`` fit resolves to horizontal when ``a_x W ≥ a_y H``; the sensor size used is
the height for a *declared* ``VERTICAL`` fit and the width otherwise (``AUTO`` always uses the width).
An orthographic camera replaces ``ℓ / s_mm`` with ``1 / ortho_scale`` (pixels per world unit). A render
region cropped to (``use_border`` and ``use_crop_to_border``) renders the image ``(x0, y0, w, h)`` of the frame
(:func:`crop_rect_from_blender`): ``c_x − x0``, ``c_y − y0``, size ``w × h``.

Extrinsics: Blender cameras look down their local −Z with +Y up, so
``R = diag(1, −1, −1) rotᵀ`` and ``C = location``; object scale is ignored (as the renderer does).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field, fields

import numpy as np

from .anatomy import project_points
from .camera import Camera, OrthographicCamera
from .checks import as_float_array, as_rotation

SENSOR_FITS = ("AUTO", "HORIZONTAL", "VERTICAL")
CAMERA_TYPES = ("PERSP", "ORTHO")

#: Blender's hard limits (RNA ``hard_min``/``hard_max`` of bpy 5.0.1) for the values it can store.
LENS_MIN_MM = 1.0
SENSOR_MIN_MM = 1.0
PIXEL_ASPECT_RANGE = (1.0, 200.0)
RESOLUTION_RANGE = (4, 65536)
RESOLUTION_PERCENTAGE_RANGE = (1, 32767)
CLIP_MIN = 1e-6

#: Blender's flip from its camera frame (+Y up, looking down −Z) to warpcam's (+y down, +z forward).
_FLIP = np.diag([1.0, -1.0, -1.0])


def _real(name: str, value) -> float:
    """``value`` as a finite Python float; TypeError for non-numbers (bool, str, arrays)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__} {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    return value


def _integer(name: str, value, lo: int, hi: int) -> int:
    """``value`` as a Python int within Blender's ``[lo, hi]``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {type(value).__name__} {value!r}")
    value = int(value)
    if not lo <= value <= hi:
        raise ValueError(f"{name} must lie in Blender's range [{lo}, {hi}], got {value}")
    return value


def _choice(name: str, value, choices: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in choices:
        raise ValueError(f"{name} must be one of {choices}, got {value!r}")
    return value


@dataclass(frozen=True, eq=False)
class BlenderCameraParams:
    """The Blender camera, render and object settings that determine K, R, C.

    Every value is checked against Blender's own limits on construction, so a valid instance can be
    written into a Blender scene unchanged.

    Parameters
    ----------
    lens_mm : float
        ``Camera.lens``, focal length in mm, ≥ 1 (used by ``'PERSP'`` only).
    sensor_width_mm, sensor_height_mm : float
        ``Camera.sensor_width`` / ``sensor_height`` in mm, ≥ 1.
    sensor_fit : {'AUTO', 'HORIZONTAL', 'VERTICAL'}
    shift_x, shift_y : float
        ``Camera.shift_x`` / ``shift_y``, in units of the fitted image side.
    resolution_x, resolution_y : int
        ``RenderSettings.resolution_x`` / ``resolution_y`` in pixels, in [4, 65536].
    resolution_percentage : int
        ``RenderSettings.resolution_percentage``, in [1, 32767].
    pixel_aspect_x, pixel_aspect_y : float
        ``RenderSettings.pixel_aspect_x`` / ``pixel_aspect_y``, in [1, 200].
    type : {'PERSP', 'ORTHO'}
        ``Camera.type``; panoramic cameras have no K.
    ortho_scale : float
        ``Camera.ortho_scale``, the fitted image side in world units, > 0 (``'ORTHO'`` only).
    clip_start, clip_end : float
        ``Camera.clip_start`` / ``clip_end`` in world units, ≥ 1e-6.
    matrix_world : (4, 4) array_like
        ``Object.matrix_world`` (camera → world, column vectors); stored read-only float64.
    crop_border : (4,) floats or None
        ``RenderSettings.border_min_x, border_max_x, border_min_y, border_max_y`` (fractions of the frame, y
        from the bottom) when ``use_border`` and ``use_crop_to_border`` are both on: the rendered image is
        that region of the frame (:func:`crop_rect_from_blender`). None: the whole frame (a render region
        without the crop leaves the image the frame's size).
    """

    lens_mm: float = 50.0
    sensor_width_mm: float = 36.0
    sensor_height_mm: float = 24.0
    sensor_fit: str = "AUTO"
    shift_x: float = 0.0
    shift_y: float = 0.0
    resolution_x: int = 1920
    resolution_y: int = 1080
    resolution_percentage: int = 100
    pixel_aspect_x: float = 1.0
    pixel_aspect_y: float = 1.0
    type: str = "PERSP"
    ortho_scale: float = 6.0
    clip_start: float = 0.1
    clip_end: float = 1000.0
    matrix_world: np.ndarray = field(default_factory=lambda: np.eye(4))
    crop_border: tuple[float, float, float, float] | None = None

    def __post_init__(self):
        set_ = object.__setattr__
        for name, lo in (("lens_mm", LENS_MIN_MM), ("sensor_width_mm", SENSOR_MIN_MM),
                         ("sensor_height_mm", SENSOR_MIN_MM), ("clip_start", CLIP_MIN), ("clip_end", CLIP_MIN)):
            value = _real(name, getattr(self, name))
            if value < lo:
                raise ValueError(f"{name} must be ≥ {lo:g} (Blender's minimum), got {value:g}")
            set_(self, name, value)
        for name in ("pixel_aspect_x", "pixel_aspect_y"):
            value = _real(name, getattr(self, name))
            if not PIXEL_ASPECT_RANGE[0] <= value <= PIXEL_ASPECT_RANGE[1]:
                raise ValueError(f"{name} must lie in Blender's range {list(PIXEL_ASPECT_RANGE)}, got {value:g}")
            set_(self, name, value)
        ortho_scale = _real("ortho_scale", self.ortho_scale)
        if ortho_scale <= 0:
            raise ValueError(f"ortho_scale must be positive, got {ortho_scale:g}")
        set_(self, "ortho_scale", ortho_scale)
        set_(self, "shift_x", _real("shift_x", self.shift_x))
        set_(self, "shift_y", _real("shift_y", self.shift_y))
        set_(self, "resolution_x", _integer("resolution_x", self.resolution_x, *RESOLUTION_RANGE))
        set_(self, "resolution_y", _integer("resolution_y", self.resolution_y, *RESOLUTION_RANGE))
        set_(self, "resolution_percentage",
             _integer("resolution_percentage", self.resolution_percentage, *RESOLUTION_PERCENTAGE_RANGE))
        set_(self, "sensor_fit", _choice("sensor_fit", self.sensor_fit, SENSOR_FITS))
        if self.type in ("PANO", "CUSTOM"):
            raise ValueError(f"type must be one of {CAMERA_TYPES}, got {self.type!r}: a panoramic camera has no K")
        set_(self, "type", _choice("type", self.type, CAMERA_TYPES))
        mw = np.array(as_float_array("matrix_world", self.matrix_world, (4, 4)))
        if np.abs(mw[3] - [0.0, 0.0, 0.0, 1.0]).max() > 1e-9:
            raise ValueError(f"matrix_world must be affine with last row (0, 0, 0, 1), got {mw[3]}")
        mw.setflags(write=False)
        set_(self, "matrix_world", mw)
        width, height = render_size_from_blender(self)
        if width == 0 or height == 0:
            raise ValueError(
                f"resolution {self.resolution_x}×{self.resolution_y} at {self.resolution_percentage} % "
                f"rounds to an empty image ({width}×{height} px)"
            )
        if self.crop_border is not None:
            border = self.crop_border
            if isinstance(border, (str, bytes)) or not hasattr(border, "__len__") or len(border) != 4:
                raise ValueError(f"crop_border must be (min_x, max_x, min_y, max_y) or None, got {border!r}")
            border = tuple(_real(f"crop_border[{i}]", b) for i, b in enumerate(border))
            if not all(0.0 <= b <= 1.0 for b in border):
                raise ValueError(f"crop_border must lie in Blender's range [0, 1], got {list(border)}")
            set_(self, "crop_border", border)
            _, _, w, h = crop_rect_from_blender(self)
            if w <= 0 or h <= 0:
                raise ValueError(f"crop_border {list(border)} of the {width}×{height} px frame crops to an empty "
                                 f"image ({max(w, 0)}×{max(h, 0)} px)")

    def __repr__(self) -> str:
        return (f"BlenderCameraParams({self.type}, lens_mm={self.lens_mm:.6g}, sensor_fit={self.sensor_fit}, "
                f"{self.resolution_x}x{self.resolution_y}@{self.resolution_percentage}%)")


def render_size_from_blender(params: BlenderCameraParams) -> tuple[int, int]:
    """The frame's size ``(W, H)`` in pixels: the rendered image's, unless ``crop_border`` crops it
    (:func:`crop_rect_from_blender`).

    Blender truncates: ``W = resolution_x · resolution_percentage // 100`` (``BKE_render_resolution``),
    likewise H.
    """
    pct = params.resolution_percentage
    return params.resolution_x * pct // 100, params.resolution_y * pct // 100


def crop_rect_from_blender(params: BlenderCameraParams) -> tuple[int, int, int, int]:
    """The rendered image within the frame, ``(x0, y0, w, h)``: its top-left corner in the frame's pixels (from
    the frame's top-left corner) and its size.

    The whole frame ``(0, 0, W, H)``, or with ``crop_border`` Blender's render region (``disprect`` in
    ``render_init_from_main``): each edge ``border · W`` (``· H``) in float32, truncated, y counted from the
    bottom, so ``w = ⌊b_{max,x} W⌋ − ⌊b_{min,x} W⌋`` and ``y0 = H − ⌊b_{max,y} H⌋``.
    """
    W, H = render_size_from_blender(params)
    if params.crop_border is None:
        return 0, 0, W, H
    x_lo, x_hi, y_lo, y_hi = (int(np.float32(b) * np.float32(n)) for b, n in zip(params.crop_border,
                                                                                  (W, W, H, H), strict=True))
    return x_lo, H - y_hi, x_hi - x_lo, y_hi - y_lo


def resolved_sensor_fit(params: BlenderCameraParams) -> str:
    """``'HORIZONTAL'`` or ``'VERTICAL'``: ``AUTO`` is horizontal iff ``pixel_aspect_x W ≥ pixel_aspect_y H``."""
    if params.sensor_fit != "AUTO":
        return params.sensor_fit
    W, H = render_size_from_blender(params)
    return "HORIZONTAL" if params.pixel_aspect_x * W >= params.pixel_aspect_y * H else "VERTICAL"


def K_from_blender(params: BlenderCameraParams) -> np.ndarray:
    """(3, 3) float64 K of a Blender camera, warpcam pixel convention (top-left corner, centers at +0.5).

    For ``'PERSP'`` fx, fy are in pixels; for ``'ORTHO'`` in pixels per world unit (the K of
    :class:`~warpcam.geometry.camera.OrthographicCamera`). See the module docstring for the formulas.
    """
    if not isinstance(params, BlenderCameraParams):
        raise TypeError(f"params must be BlenderCameraParams, got {type(params).__name__}")
    W, H = render_size_from_blender(params)
    par = params.pixel_aspect_y / params.pixel_aspect_x
    view_fac = W if resolved_sensor_fit(params) == "HORIZONTAL" else par * H
    if params.type == "ORTHO":
        fx = view_fac / params.ortho_scale
    else:
        sensor_mm = params.sensor_height_mm if params.sensor_fit == "VERTICAL" else params.sensor_width_mm
        fx = params.lens_mm / sensor_mm * view_fac
    x0, y0, _, _ = crop_rect_from_blender(params)  # the rendered image's corner in the frame
    cx = W / 2 - params.shift_x * view_fac - x0
    cy = H / 2 + params.shift_y * view_fac / par - y0
    return np.array([[fx, 0.0, cx], [0.0, fx / par, cy], [0.0, 0.0, 1.0]])


def RC_from_matrix_world(matrix_world, atol: float = 1e-5) -> tuple[np.ndarray, np.ndarray]:
    """World → camera rotation R and center C of a Blender camera object.

    .. math:: R = \\mathrm{diag}(1, -1, -1)\\, \\mathrm{rot}^T, \\quad C = \\mathrm{location}

    Parameters
    ----------
    matrix_world : (4, 4) array_like
        ``Object.matrix_world``. Its scale is dropped by normalising the three axis columns, as Blender's
        renderer does; the result is then orthonormalised (polar decomposition), since Blender stores
        float32.
    atol : float
        Largest |cosine| between normalised axis columns accepted (float32 rounding is ~1e-7).

    Returns
    -------
    R : (3, 3) float64 ndarray
    C : (3,) float64 ndarray

    Raises
    ------
    ValueError
        Zero scale on an axis, shear (axes not orthogonal) or a mirror (negative determinant).
    """
    mw = as_float_array("matrix_world", matrix_world, (4, 4))
    axes = mw[:3, :3]
    norms = np.linalg.norm(axes, axis=0)
    if np.any(norms <= 1e-12 * max(norms.max(), 1e-300)):
        raise ValueError(f"matrix_world has a zero-length axis (scale {norms}): no camera orientation")
    rot = axes / norms
    gram = np.abs(rot.T @ rot - np.eye(3)).max()
    if gram > atol:
        raise ValueError(f"matrix_world is sheared: its normalised axes are not orthogonal (|AᵀA − I| = {gram:.3g})")
    if np.linalg.det(rot) < 0:
        raise ValueError("matrix_world mirrors (negative scale, det < 0): a mirrored camera has no rotation R")
    U, _, Vt = np.linalg.svd(rot)
    rot = U @ Vt
    return as_rotation("R", _FLIP @ rot.T), mw[:3, 3].copy()


def matrix_world_from_RC(R, C) -> np.ndarray:
    """(4, 4) Blender ``matrix_world`` (unit scale) of a camera with rotation R and center C.

    The inverse of :func:`RC_from_matrix_world`: ``rot = Rᵀ diag(1, −1, −1)``, location C.
    """
    R = as_rotation("R", R)
    C = as_float_array("C", C, (3,))
    mw = np.eye(4)
    mw[:3, :3] = R.T @ _FLIP
    mw[:3, 3] = C
    return mw


def camera_from_blender(params: BlenderCameraParams, name: str | None = None) -> Camera | OrthographicCamera:
    """warpcam camera of a Blender camera.

    Parameters
    ----------
    params : BlenderCameraParams
    name : str, optional

    Returns
    -------
    Camera or OrthographicCamera
        ``Camera`` for ``'PERSP'``, ``OrthographicCamera`` for ``'ORTHO'``, of the rendered image's size
        (the frame's, ``render_size_from_blender(params)``, or its crop, :func:`crop_rect_from_blender`).

    Examples
    --------
    >>> cam = camera_from_blender(BlenderCameraParams(resolution_x=1920, resolution_y=1080))
    >>> cam.K.round(6).tolist()
    [[2666.666667, 0.0, 960.0], [0.0, 2666.666667, 540.0], [0.0, 0.0, 1.0]]
    """
    K = K_from_blender(params)
    R, C = RC_from_matrix_world(params.matrix_world)
    _, _, W, H = crop_rect_from_blender(params)
    cls = OrthographicCamera if params.type == "ORTHO" else Camera
    return cls(K, R, C, W, H, name)


def pixel_error_px(reference: Camera | OrthographicCamera, other: Camera | OrthographicCamera,
                   depths=(1.0, 100.0)) -> float:
    """Largest distance, pixels, between where ``reference`` and ``other`` image the points that ``reference``
    sees at a 5 × 5 grid of pixels over its whole image (corners included), at each depth in ``depths``
    (world units in front); inf for cameras of other kinds or image sizes."""
    if type(reference) is not type(other) or (reference.width, reference.height) != (other.width, other.height):
        return math.inf
    return P_pixel_error_px(reference, other.P, depths)


def P_pixel_error_px(reference: Camera | OrthographicCamera, P, depths=(1.0, 100.0)) -> float:
    """:func:`pixel_error_px` of ``reference`` against a bare 3 × 4 ``P`` (any scale and sign); inf where P images
    one of the points at infinity."""
    P = np.asarray(P, dtype=np.float64)
    u, v = np.meshgrid(np.linspace(0.0, reference.width, 5), np.linspace(0.0, reference.height, 5))
    xc = np.linalg.solve(reference.K, np.column_stack([u.ravel(), v.ravel(), np.ones(u.size)]).T).T
    worst = 0.0
    for d in depths:
        X_cam = np.column_stack([xc[:, :2], np.full(len(xc), d)]) if isinstance(reference, OrthographicCamera) \
            else xc * d
        X = X_cam @ reference.R + reference.C
        x = np.column_stack([X, np.ones(len(X))]) @ P.T
        if not np.all(np.abs(x[:, 2]) > 0):
            return math.inf
        err = np.abs(x[:, :2] / x[:, 2:3] - project_points(reference.P, X)).max()
        worst = max(worst, float(err) if np.isfinite(err) else math.inf)
    return worst


def skew_residual_px(K, height: int) -> float:
    """Largest pixel error from dropping K's skew s, over the image rows ``0 ≤ v ≤ H``.

    .. math:: \\max_v |s (v - c_y) / f_y| = |s| \\max(|c_y|, |H - c_y|) / f_y
    """
    s, fy, cy = K[0, 1], K[1, 1], K[1, 2]
    return float(abs(s) * max(abs(cy), abs(height - cy)) / fy)


def blender_from_camera(
    camera: Camera | OrthographicCamera,
    sensor_width_mm: float = 36.0,
    *,
    sensor_height_mm: float | None = None,
    lens_mm: float = 50.0,
    clip_start: float = 0.1,
    clip_end: float = 1000.0,
    max_residual_px: float = math.inf,
) -> tuple[BlenderCameraParams, float]:
    """Blender parameters reproducing a warpcam camera (the inverse of :func:`camera_from_blender`).

    Uses ``sensor_fit='HORIZONTAL'`` and 100 %:

    .. math::

        \\ell = f_x s_w / W, \\quad (a_x, a_y) = (1, f_x/f_y) \\text{ if } f_x \\ge f_y
        \\text{ else } (f_y/f_x, 1), \\quad
        \\sigma_x = (W/2 - c_x)/W, \\quad \\sigma_y = (c_y - H/2) \\pi / W

    and for an orthographic camera ``ortho_scale = W / f_x``.

    Parameters
    ----------
    camera : Camera or OrthographicCamera
    sensor_width_mm : float
        Sensor width to express the focal length against (only ``fx / W`` is identifiable).
    sensor_height_mm : float, optional
        Stored for Blender's display only (the fit is horizontal); defaults to
        ``sensor_width_mm · H / W`` (at least Blender's minimum of 1 mm).
    lens_mm : float
        Lens stored for an orthographic camera (unused by its projection).
    clip_start, clip_end : float
        Clipping distances to store (K, R, C carry none).
    max_residual_px : float
        Largest accepted error from dropping K's skew (Blender has none).

    Returns
    -------
    params : BlenderCameraParams
    residual_px : float
        Largest pixel error of the Blender camera against ``camera`` over the image (0 without skew).

    Raises
    ------
    ValueError
        Where Blender cannot hold the camera: lens below 1 mm, pixel aspect ``fx/fy`` outside
        [1/200, 200], an image side outside [4, 65536] px, or a skew residual above ``max_residual_px``.
    """
    if not isinstance(camera, (Camera, OrthographicCamera)):
        raise TypeError(f"camera must be a warpcam Camera or OrthographicCamera, got {type(camera).__name__}")
    sensor_width_mm = _real("sensor_width_mm", sensor_width_mm)
    W, H = camera.width, camera.height
    for side, value in (("width", W), ("height", H)):
        if not RESOLUTION_RANGE[0] <= value <= RESOLUTION_RANGE[1]:
            raise ValueError(f"camera {side} {value} px is outside Blender's resolution range {list(RESOLUTION_RANGE)}")
    K = camera.K
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    residual = skew_residual_px(K, H)
    if residual > max_residual_px:
        raise ValueError(
            f"Blender has no skew: dropping K's skew {K[0, 1]:.6g} moves pixels by up to {residual:.4g} px "
            f"> max_residual_px = {max_residual_px:g}"
        )
    par = fx / fy
    aspect = max(par, 1.0 / par)
    if aspect > PIXEL_ASPECT_RANGE[1]:
        raise ValueError(f"pixel aspect fx/fy = {par:.6g} needs a pixel_aspect of {aspect:.6g}, "
                         f"beyond Blender's limit of {PIXEL_ASPECT_RANGE[1]:g}")
    pixel_aspect = (1.0, par) if fx >= fy else (1.0 / par, 1.0)
    if isinstance(camera, OrthographicCamera):
        kind, ortho_scale = "ORTHO", W / fx
    else:
        kind, ortho_scale = "PERSP", 6.0
        lens_mm = fx * sensor_width_mm / W
        if lens_mm < LENS_MIN_MM:
            raise ValueError(
                f"K needs lens_mm = {lens_mm:.6g} mm with sensor_width_mm = {sensor_width_mm:g}, below Blender's "
                f"minimum lens of {LENS_MIN_MM:g} mm; pass sensor_width_mm ≥ {LENS_MIN_MM * W / fx:.6g}"
            )
    if sensor_height_mm is None:
        sensor_height_mm = max(sensor_width_mm * H / W, SENSOR_MIN_MM)
    params = BlenderCameraParams(
        lens_mm=lens_mm,
        sensor_width_mm=sensor_width_mm,
        sensor_height_mm=sensor_height_mm,
        sensor_fit="HORIZONTAL",
        shift_x=(W / 2 - cx) / W,
        shift_y=(cy - H / 2) * par / W,
        resolution_x=W,
        resolution_y=H,
        resolution_percentage=100,
        pixel_aspect_x=pixel_aspect[0],
        pixel_aspect_y=pixel_aspect[1],
        type=kind,
        ortho_scale=ortho_scale,
        clip_start=clip_start,
        clip_end=clip_end,
        matrix_world=matrix_world_from_RC(camera.R, camera.C),
    )
    return params, residual


_FIELDS = tuple(f.name for f in fields(BlenderCameraParams))
_OPTIONAL_FIELDS = ("crop_border",)


def dict_from_blender_params(params: BlenderCameraParams) -> dict:
    """JSON-ready dict of plain Python numbers and strings (``matrix_world`` as 4 row lists)."""
    if not isinstance(params, BlenderCameraParams):
        raise TypeError(f"params must be BlenderCameraParams, got {type(params).__name__}")
    out = {name: getattr(params, name) for name in _FIELDS}
    out["matrix_world"] = params.matrix_world.tolist()
    if params.crop_border is None:
        del out["crop_border"]  # the whole frame: files as before the field existed, which earlier readers take
    else:
        out["crop_border"] = list(params.crop_border)
    return out


def blender_params_from_dict(data: dict) -> BlenderCameraParams:
    """Inverse of :func:`dict_from_blender_params`; every field is required (``crop_border`` may be missing:
    files written before it existed) and unknown keys are refused."""
    if not isinstance(data, dict):
        raise TypeError(f"blender parameters must be a dict, got {type(data).__name__}")
    missing = [name for name in _FIELDS if name not in data and name not in _OPTIONAL_FIELDS]
    if missing:
        raise ValueError(f"blender parameters are missing keys {missing}")
    unknown = sorted(set(data) - set(_FIELDS))
    if unknown:
        raise ValueError(f"blender parameters have unknown keys {unknown}")
    return BlenderCameraParams(**data)
