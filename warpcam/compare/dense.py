"""Dense render check: every rendered pixel's world point, pushed through the camera, lands on its center.

A Cycles render with one sample and a 0.01 px box filter shoots one ray per pixel, through (within
±0.005 px of) the pixel center ``(i + 0.5, j + 0.5)``. Its Position pass is the world point X that ray hit
and its Depth pass that point's planar depth. A camera model that is Blender's camera maps X back onto the
pixel center and reproduces the depth:

.. math::

    e_{ij} = \\lVert \\pi(X_{ij}) - (i + \\tfrac12, j + \\tfrac12) \\rVert, \\quad
    \\delta_{ij} = |z(X_{ij}) - d_{ij}| / d_{ij}

with π the camera's projection and z its depth: the Warp engine (:func:`warpcam.project`) when Warp is
installed, else the float64 geometry core (:func:`~warpcam.geometry.anatomy.project_points`), so the check
also runs in a stock Blender whose Python has NumPy only.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field

import numpy as np

from ..geometry.anatomy import depth_from_P, project_points
from ..geometry.camera import Camera, OrthographicCamera
from ..io.exr import RenderPasses

#: Projection backends of :func:`reprojection_check`: "auto" is Warp when it is installed, else NumPy.
BACKENDS = ("auto", "warp", "numpy")

#: Default pass/fail bounds: 0.01 px (twice the box filter's ±0.005 px jitter) and 1e-5 relative depth.
TOL_PX = 0.01
TOL_DEPTH_REL = 1e-5


def _stats(values: np.ndarray) -> dict:
    return {"mean": float(values.mean()), "p99": float(np.percentile(values, 99)), "max": float(values.max())}


@dataclass(frozen=True, eq=False)
class ReprojectionReport:
    """Result of :func:`reprojection_check`.

    Attributes
    ----------
    width, height : int
        Image size in pixels.
    coverage : float
        Fraction of pixels that see geometry.
    reprojection_px : dict
        ``mean``, ``p99``, ``max`` of the pixel-center error over the covered pixels, in pixels.
    depth_rel : dict
        ``mean``, ``p99``, ``max`` of the relative planar-depth error.
    worst_pixel : (int, int)
        ``(i, j)`` (column, row) of the largest reprojection error.
    n_culled : int
        Covered pixels whose world point the engine culls as behind the camera or invalid (must be 0).
    tol_px, tol_depth_rel : float
        Bounds ``passed`` was judged against.
    backend : str
        "warp" (the engine) or "numpy" (the float64 geometry core) projected the points.
    error_px : (H, W) float64 ndarray
        Per-pixel reprojection error in pixels, NaN on background.
    depth_error_rel : (H, W) float64 ndarray
        Per-pixel relative depth error, NaN on background.
    """

    width: int
    height: int
    coverage: float
    reprojection_px: dict
    depth_rel: dict
    worst_pixel: tuple[int, int]
    n_culled: int
    tol_px: float
    tol_depth_rel: float
    error_px: np.ndarray = field(repr=False)
    depth_error_rel: np.ndarray = field(repr=False)
    backend: str = "warp"

    @property
    def passed(self) -> bool:
        """Max reprojection ≤ ``tol_px``, max relative depth error ≤ ``tol_depth_rel``, nothing culled."""
        return (self.reprojection_px["max"] <= self.tol_px and self.depth_rel["max"] <= self.tol_depth_rel
                and self.n_culled == 0)

    def to_dict(self) -> dict:
        """JSON-ready summary (no per-pixel arrays)."""
        return {"width": self.width, "height": self.height, "coverage": self.coverage,
                "n_pixels": round(self.coverage * self.width * self.height),
                "reprojection_px": self.reprojection_px, "depth_rel": self.depth_rel,
                "worst_pixel": list(self.worst_pixel), "n_culled": self.n_culled,
                "tol_px": self.tol_px, "tol_depth_rel": self.tol_depth_rel, "passed": self.passed,
                "backend": self.backend}


def pixel_centers(height: int, width: int) -> np.ndarray:
    """(H, W, 2) float64 ``(i + 0.5, j + 0.5)`` of every pixel (column i, row j), warpcam's convention."""
    j, i = np.mgrid[0:height, 0:width]
    return np.stack([i + 0.5, j + 0.5], axis=-1).astype(np.float64)


def resolve_backend(backend: str = "auto") -> str:
    """"warp" or "numpy" for ``backend``; "auto" is "warp" when this package's engine (and so Warp) imports.

    A copy of warpcam vendored without its engine (the Blender extension) resolves "auto" to "numpy".
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if backend != "auto":
        return backend
    try:
        importlib.import_module(__package__.rpartition(".")[0] + ".engine")
    except ImportError:
        return "numpy"
    return "warp"


def _project_numpy(X: np.ndarray, camera: Camera | OrthographicCamera):
    """(N, 2) uv, (N,) depth and (N,) "behind or invalid" of world points, in float64 with the geometry core."""
    uv = project_points(camera.P, X)
    depth = camera.depth(X) if isinstance(camera, OrthographicCamera) else depth_from_P(camera.P, X)
    bad = ~(np.isfinite(uv).all(axis=1) & np.isfinite(depth)) | (depth <= 0)
    return uv, depth, bad


def _project_warp(X: np.ndarray, camera: Camera | OrthographicCamera, device: str | None):
    from ..engine import CULL_BITS, project

    result = project(X, camera, device=device)
    culled = np.asarray(result.culled)[0]
    bad = (culled & (CULL_BITS["behind"] | CULL_BITS["invalid"])) != 0
    return (np.asarray(result.uv)[0].astype(np.float64), np.asarray(result.depth)[0].astype(np.float64), bad)


def reprojection_check(passes: RenderPasses, camera: Camera | OrthographicCamera, *, device: str | None = None,
                       tol_px: float = TOL_PX, tol_depth_rel: float = TOL_DEPTH_REL,
                       backend: str = "auto") -> ReprojectionReport:
    """Project every covered pixel's world position and compare with its center.

    Parameters
    ----------
    passes : RenderPasses
        With ``position`` (H, W, 3) and ``depth`` (H, W) (:func:`~warpcam.io.exr.read_render_passes`).
    camera : Camera or OrthographicCamera
        The camera the render is checked against; its ``(width, height)`` must be the render's.
    device : {"cpu", "cuda", "cuda:N", None}
        Warp device for :func:`warpcam.project` (None: CUDA when present, else CPU); unused by ``"numpy"``.
    tol_px, tol_depth_rel : float
        Bounds for :attr:`ReprojectionReport.passed`.
    backend : {'auto', 'warp', 'numpy'}
        The Warp engine (float32 outputs), or the float64 geometry core; "auto" takes Warp when installed.

    Returns
    -------
    ReprojectionReport

    Raises
    ------
    ValueError
        Missing passes, a size mismatch, or no pixel with geometry.
    """
    backend = resolve_backend(backend)
    if not isinstance(camera, (Camera, OrthographicCamera)):
        raise TypeError(f"camera must be a Camera or OrthographicCamera, got {type(camera).__name__}")
    if passes.position is None or passes.depth is None:
        raise ValueError("the reprojection check needs the Position and Depth passes")
    H, W = passes.shape
    if (camera.width, camera.height) != (W, H):
        raise ValueError(f"camera is {camera.width}×{camera.height} px but the render is {W}×{H} px")
    mask = passes.geometry_mask & np.all(np.isfinite(passes.position), axis=-1)
    n = int(mask.sum())
    if n == 0:
        raise ValueError(f"no pixel of the {W}×{H} render sees geometry (all depth ≥ 1e9): nothing to check")
    X = passes.position[mask].astype(np.float64)
    uv, z, bad = _project_numpy(X, camera) if backend == "numpy" else _project_warp(X, camera, device)
    err = np.linalg.norm(uv - pixel_centers(H, W)[mask], axis=1)
    d = passes.depth[mask].astype(np.float64)
    rel = np.abs(z - d) / np.abs(d)
    error_px = np.full((H, W), np.nan)
    error_px[mask] = err
    depth_error = np.full((H, W), np.nan)
    depth_error[mask] = rel
    jw, iw = np.unravel_index(np.nanargmax(error_px), (H, W))
    return ReprojectionReport(W, H, n / (W * H), _stats(err), _stats(rel), (int(iw), int(jw)), int(bad.sum()),
                              float(tol_px), float(tol_depth_rel), error_px, depth_error, backend)
