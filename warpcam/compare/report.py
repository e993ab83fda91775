"""Report files of a render check: JSON summary, error heat map and marker overlay (PNG), written atomically.

Pictures are drawn with matplotlib's object API (``Figure`` + Agg canvas, no pyplot state), or without
matplotlib by :mod:`.raster` in NumPy (a stock Blender's Python), and saved to a temporary file in the
destination directory that is then ``os.replace``-d onto the target (:mod:`warpcam.io.atomic`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io.atomic import atomic_path
from ..io.jsonfile import write_json  # noqa: F401 (the report's JSON writer, re-exported)
from ..io.png import write_png
from .raster import heatmap_rgb, overlay_rgb

REPORT_FORMAT = "warpcam.render_check_report/1"


def _atomic(path, write) -> Path:
    """``write(tmp_path)`` on a temporary file that :func:`warpcam.io.atomic.atomic_path` moves onto ``path``
    (whose directory is created first)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        write(str(tmp))
    return path


def have_matplotlib() -> bool:
    """Whether matplotlib imports; without it the pictures are drawn by :mod:`.raster` (NumPy only)."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return False
    return True


def _figure(width_px: int, height_px: int, dpi: int = 100):
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as exc:
        raise ModuleNotFoundError("report pictures need matplotlib: pip install 'warpcam[bench]'") from exc
    fig = Figure(figsize=(width_px / dpi, height_px / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def _figure_size(W: int, H: int, extra_w: int = 0) -> tuple[int, int]:
    """Figure pixels: the image scaled to about 640 px on its long side, plus room for labels."""
    scale = 640 / max(W, H)
    return int(W * scale) + 160 + extra_w, int(H * scale) + 110


def write_error_heatmap(path, error_px, *, title: str = "reprojection error", vmax: float | None = None) -> Path:
    """PNG heat map of a per-pixel error image (background NaN drawn grey).

    Parameters
    ----------
    path : str or os.PathLike
        Destination ``.png``.
    error_px : (H, W) array_like
        Errors in pixels, NaN where there is nothing to compare; row 0 is the image's top.
    title : str
    vmax : float, optional
        Top of the colour scale (default: the largest finite error).
    """
    err = np.asarray(error_px, dtype=np.float64)
    if err.ndim != 2:
        raise ValueError(f"error_px must be 2-D (H, W), got shape {err.shape}")
    if not have_matplotlib():
        return write_png(path, heatmap_rgb(err, vmax))
    H, W = err.shape
    finite = err[np.isfinite(err)]
    top = vmax if vmax is not None else (float(finite.max()) if finite.size else 1.0)
    fig = _figure(*_figure_size(W, H))
    ax = fig.add_subplot()
    ax.set_facecolor("0.6")
    im = ax.imshow(np.ma.masked_invalid(err), cmap="viridis", vmin=0.0, vmax=max(top, 1e-12),
                   extent=(0, W, H, 0), interpolation="nearest")
    fig.colorbar(im, ax=ax, label="px")
    ax.set_xlabel("u (px)")
    ax.set_ylabel("v (px)")
    if finite.size:
        title += f"\nmax {finite.max():.3g} px, p99 {np.percentile(finite, 99):.3g} px"
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return _atomic(path, lambda tmp: fig.savefig(tmp, format="png"))


def write_marker_overlay(path, image, expected_px, detected_px=None, *, title: str = "markers") -> Path:
    """PNG of a render with the analytic marker images (crosses) and detected centroids (circles).

    Parameters
    ----------
    path : str or os.PathLike
        Destination ``.png``.
    image : (H, W), (H, W, 3) or (H, W, 4) array_like
        Linear render; shown tone-mapped (``x / (1 + x)``, then gamma 1/2.2).
    expected_px : (K, 2) array_like
        Analytic pixel positions.
    detected_px : (K, 2) array_like, optional
        Detected centroids (NaN rows are skipped).
    """
    a = np.asarray(image, dtype=np.float64)
    if a.ndim == 3:
        a = a[:, :, :3]
    elif a.ndim != 2:
        raise ValueError(f"image must be (H, W) or (H, W, 3|4), got shape {a.shape}")
    if not have_matplotlib():
        return write_png(path, overlay_rgb(a, expected_px, detected_px))
    H, W = a.shape[:2]
    shown = (np.clip(a, 0, None) / (1 + np.clip(a, 0, None))) ** (1 / 2.2)
    fig = _figure(*_figure_size(W, H))
    ax = fig.add_subplot()
    ax.imshow(shown, cmap="gray", extent=(0, W, H, 0), interpolation="nearest", vmin=0, vmax=1)
    exp = np.asarray(expected_px, dtype=np.float64).reshape(-1, 2)
    ax.plot(exp[:, 0], exp[:, 1], "+", color="red", markersize=14, markeredgewidth=1.2, label="analytic P X")
    if detected_px is not None:
        det = np.asarray(detected_px, dtype=np.float64).reshape(-1, 2)
        ok = np.all(np.isfinite(det), axis=1)
        ax.plot(det[ok, 0], det[ok, 1], "o", markerfacecolor="none", color="cyan", markersize=9,
                label="blob centroid")
    ax.set_xlim(0, W)
    ax.set_ylim(H, 0)
    ax.set_xlabel("u (px)")
    ax.set_ylabel("v (px)")
    ax.legend(loc="lower right", fontsize=7)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return _atomic(path, lambda tmp: fig.savefig(tmp, format="png"))
