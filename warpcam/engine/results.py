"""What :func:`warpcam.project` returns: :class:`Projection` (dense) and :class:`CompactProjection` (visible only)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import warp as wp

from . import compact as _compact
from .cameras import CameraSpec


@dataclass
class Projection:
    """Dense result of :func:`project`, arrays in the caller's kind (NumPy, Warp, PyTorch, CuPy).

    Attributes
    ----------
    uv : (M, N, 2) float32
        Pixel coordinates (top-left corner origin, centers at +0.5). Finite everywhere; 0 where the
        image is at infinity or the input was invalid.
    depth : (M, N) float32
        Depth along the principal axis (world units); for directions (w = 0) the component of the
        direction along the axis (the geometry core's ``depth_from_P``); 0 for invalid input.
    culled : (M, N) uint8
        Why a point is hidden, bits :data:`~warpcam.engine.kernels.CULL_BITS`; 0 means visible.
    depth_images : list of (H, W) float32 NumPy arrays, or None
        With ``zbuffer=True`` and ``return_depth_image=True``: the nearest depth per pixel, +inf where
        no point (or only directions) landed.
    """

    uv: object
    depth: object
    culled: object
    cameras: list[CameraSpec] = field(repr=False)
    depth_images: list | None = None
    #: the arrays the engine wrote (NumPy or Warp (M, N) arrays) and its z-buffer pixels: ``out=`` reuses them
    _dense: tuple | None = field(default=None, repr=False, compare=False)
    _zbuffers: tuple | None = field(default=None, repr=False, compare=False)

    @property
    def visible(self):
        """(M, N) bool: ``culled == 0``."""
        if isinstance(self.culled, wp.array):
            return wp.array(self.culled.numpy() == 0, device=self.culled.device) if self.culled.device.is_cpu \
                else _visible_device(self.culled)
        return self.culled == 0


def _visible_device(culled: wp.array) -> wp.array:
    out = wp.empty(culled.shape, dtype=wp.bool, device=culled.device)
    wp.launch(_compact.visible_kernel, dim=culled.shape, inputs=[culled], outputs=[out], device=culled.device)
    return out


@dataclass
class CompactProjection:
    """Visible points only, in ``np.nonzero(visible)`` order (camera-major, then point index).

    Attributes
    ----------
    camera_index : (K,) int32
    point_index : (K,) int64
    uv : (K, 2) float32
    depth : (K,) float32
    counts : (M,) int64 NumPy array
        Visible points per camera.
    offsets : (M + 1,) int64 NumPy array
        Camera m's points are ``[offsets[m], offsets[m + 1])``.
    """

    camera_index: object
    point_index: object
    uv: object
    depth: object
    counts: np.ndarray
    offsets: np.ndarray
    cameras: list[CameraSpec] = field(repr=False)
    depth_images: list | None = None
    #: where the arrays live, with room to spare (:class:`~warpcam.engine.compact.CompactStorage`): ``out=``
    _storage: object = field(default=None, repr=False, compare=False)
    _zbuffers: tuple | None = field(default=None, repr=False, compare=False)

    def to_dataframe(self):
        """The visible points as a pandas DataFrame, one row per (camera, point), in this result's order.

        Columns: ``camera_index`` (int32), ``point_index`` (int64), ``u``, ``v`` (float32, pixels, top-left
        corner origin) and ``depth`` (float32, world units). Device arrays (Warp, PyTorch, CuPy on CUDA) are
        copied to the host. Needs pandas (``pip install pandas``), imported on the first call.

        Returns
        -------
        pandas.DataFrame
            K rows; ``df.groupby("camera_index")`` splits it per camera (``counts`` rows each).

        Raises
        ------
        ImportError
            pandas is not installed.
        """
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("CompactProjection.to_dataframe needs pandas: pip install pandas") from None
        uv = _host(self.uv).reshape(-1, 2)
        return pd.DataFrame({"camera_index": _host(self.camera_index), "point_index": _host(self.point_index),
                             "u": uv[:, 0], "v": uv[:, 1], "depth": _host(self.depth)})


def _host(a) -> np.ndarray:
    """A NumPy copy or view of a result array of any kind (NumPy, Warp, PyTorch, CuPy)."""
    if isinstance(a, np.ndarray):
        return a
    if isinstance(a, wp.array):
        return a.numpy()
    module = type(a).__module__.split(".")[0]
    if module == "torch":
        return a.detach().cpu().numpy()
    if module == "cupy":
        return a.get()
    return np.asarray(a)
