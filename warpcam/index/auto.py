"""When :func:`warpcam.project` indexes on its own: the rule :func:`index_kind`, and :func:`auto_project`.

The rule (pure; docs/scale.md):

- only for ``compact=True`` on host NumPy points, without ``out``, on the CPU (a dense result is M × N whatever
  the index; device arrays stay with the plain engine; on a GPU brute force is faster — Hipparcos-2 × 10,000
  star trackers on an H100: 0.39 s brute force, 0.54 s through a :class:`~warpcam.index.sky.SkyIndex`, whose
  groups are many small calls with host candidates);
- **directions** (every w = 0): a :class:`~warpcam.index.sky.SkyIndex` when N ≥ :data:`SKY_MIN_POINTS`,
  M ≥ :data:`SKY_MIN_CAMERAS` and the estimated visible fraction — the mean over the cameras of the solid
  angle of their field cone over 4π — is at most :data:`SKY_MAX_FRACTION`;
- **points** (no w = 0): :class:`~warpcam.index.tiles.PointTiles` when M ≥ :data:`TILES_MIN_CAMERAS`,
  N · M ≥ :data:`TILES_MIN_PAIRS` and the visible fraction — measured by projecting
  :data:`TILES_SAMPLE_POINTS` evenly spaced points through every camera — is at most
  :data:`TILES_MAX_FRACTION`: building tiles costs about as much as 100 brute-force passes of one camera
  over the points, and saves about half of each pass where each camera sees a small part (measured: 10⁸
  terrain points seen from a low orbit, 0.85 % visible, ``benchmarks/scale.py terrain``), so it pays from
  about 200 cameras; where the cameras see most of the points, tiles cost more than brute force (256
  cameras seeing most of 8·10⁵ points: 17 s against 1.2 s);
- anything else (mixed w, few cameras, small catalogs, wide fields): the plain engine.

An index built here serves one call; callers that project the same catalog again should keep their own
(``wc.SkyIndex(directions)``, ``wc.PointTiles(points)``).
"""

from __future__ import annotations

import numpy as np

from .batch import is_plain_engine

SKY_MIN_POINTS = 20_000
SKY_MIN_CAMERAS = 8
SKY_MAX_FRACTION = 0.05
TILES_MIN_CAMERAS = 256
TILES_MIN_PAIRS = 2e8
TILES_MAX_FRACTION = 0.05
TILES_SAMPLE_POINTS = 4096


def index_kind(n_points: int, n_cameras: int, *, all_directions: bool, no_directions: bool,
               visible_fraction: float) -> str | None:
    """Which index pays for one call: ``"sky"``, ``"tiles"`` or None (the plain engine).

    Parameters
    ----------
    n_points, n_cameras : int
    all_directions : bool
        Every row has w = 0.
    no_directions : bool
        No row has w = 0.
    visible_fraction : float
        Estimated fraction of the directions (or points) a camera sees, in [0, 1].

    Examples
    --------
    >>> index_kind(117955, 10000, all_directions=True, no_directions=False, visible_fraction=0.015)
    'sky'
    >>> index_kind(117955, 2, all_directions=True, no_directions=False, visible_fraction=0.015) is None
    True
    """
    if all_directions:
        if n_points >= SKY_MIN_POINTS and n_cameras >= SKY_MIN_CAMERAS and visible_fraction <= SKY_MAX_FRACTION:
            return "sky"
        return None
    if (no_directions and n_cameras >= TILES_MIN_CAMERAS and float(n_points) * n_cameras >= TILES_MIN_PAIRS
            and visible_fraction <= TILES_MAX_FRACTION):
        return "tiles"
    return None


def visible_fraction_from_bounds(radius_rad: np.ndarray, perspective: np.ndarray) -> float:
    """Mean over the cameras of ``(1 − cos r) / 2``, the solid angle of a field cone of half-angle r over 4π
    (0 for affine cameras, which see no direction)."""
    if len(radius_rad) == 0:
        return 0.0
    frac = np.where(perspective, (1.0 - np.cos(np.minimum(radius_rad, np.pi))) / 2.0, 0.0)
    return float(frac.mean())


def sampled_visible_fraction(points: np.ndarray, cameras, **options) -> float:
    """The fraction of (camera, point) pairs visible among :data:`TILES_SAMPLE_POINTS` evenly spaced points
    (all of them when fewer), projected by the plain engine on the CPU with the call's ``options``."""
    from ..engine.pipeline import project

    idx = np.linspace(0, len(points) - 1, min(len(points), TILES_SAMPLE_POINTS)).astype(np.int64)
    sample = np.ascontiguousarray(points[idx])
    return float(np.asarray(project(sample, cameras, device="cpu", **options).visible).mean())


def auto_project(points: np.ndarray, cameras, *, image_size=None, near=None, far=None, margin_px=0.0, body=None,
                 body_tol=None, zbuffer: bool = False, return_depth_image: bool = False, device: str = "cpu",
                 threads=None):
    """:func:`warpcam.project`'s ``compact=True`` through an index when :func:`index_kind` says it pays, else
    None (the caller then runs the plain engine). Called by :func:`warpcam.project` on validated host points, with
    the resolved ``device`` ("cpu" or "cuda:N"; only the CPU indexes)."""
    if is_plain_engine() or device != "cpu" or len(points) < min(SKY_MIN_POINTS,
                                                                  TILES_MIN_PAIRS / max(TILES_MIN_CAMERAS, 1)):
        return None
    from ..engine.cameras import camera_specs
    from .cones import field_bounds_from_specs

    specs = camera_specs(cameras, image_size)
    if len(specs) < min(SKY_MIN_CAMERAS, TILES_MIN_CAMERAS):
        return None
    w = points[:, 3] if points.shape[1] == 4 else None
    n_dir = 0 if w is None else int(np.count_nonzero(w == 0))
    margin = np.broadcast_to(np.asarray(margin_px, dtype=np.float64), (len(specs),))
    bounds = field_bounds_from_specs(specs, margin) if n_dir == len(points) else None
    frac = visible_fraction_from_bounds(bounds.radius_rad, bounds.perspective) if bounds is not None else 1.0
    if n_dir == 0 and index_kind(len(points), len(specs), all_directions=False, no_directions=True,
                                 visible_fraction=0.0) == "tiles":
        frac = sampled_visible_fraction(points, cameras, image_size=image_size, near=near, far=far,
                                        margin_px=margin_px, body=body, body_tol=body_tol)
    kind = index_kind(len(points), len(specs), all_directions=n_dir == len(points), no_directions=n_dir == 0,
                      visible_fraction=frac)
    if kind is None:
        return None
    from .sky import SkyIndex
    from .tiles import PointTiles

    index = SkyIndex(points) if kind == "sky" else PointTiles(points)
    return index.project(cameras, image_size=image_size, near=near, far=far, margin_px=margin_px, body=body,
                         body_tol=body_tol, zbuffer=zbuffer, return_depth_image=return_depth_image, device=device,
                         threads=threads)
