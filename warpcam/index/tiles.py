"""Tiles for points (w ≠ 0): a grid over the points' bounding box, each tile's exact bounds (AABB) culled
against each camera's padded frustum, near/far and the body's horizon before any point is projected.

The tests (:func:`~warpcam.index.cones.boxes_meet_frusta`) are conservative, and the engine projects every
point of every kept tile, so the visible set is brute force's bit for bit (:mod:`warpcam.index.batch`).
"""

from __future__ import annotations

import math

import numpy as np

from ..io.points import points_dtype
from .batch import check_compact, indices_of_runs, project_groups, validate_call
from .cones import boxes_meet_frusta, field_bounds_from_specs

_BUILD_CHUNK = 1 << 22  # points per step while building (bounded working memory)


def _positions(block: np.ndarray) -> np.ndarray:
    """(n, 3) float64 Euclidean positions of (n, 3) points or (n, 4) homogeneous points (x, y, z) / w."""
    p = block[:, :3].astype(np.float64)
    if block.shape[1] == 4:
        with np.errstate(over="ignore", invalid="ignore"):  # a tiny w: ±inf, left out of every tile (not finite)
            p /= block[:, 3:4].astype(np.float64)
    return p


def grid_shape_from_extent(extent, n_tiles: int) -> tuple[int, int, int]:
    """Cells along x, y, z for about ``n_tiles`` near-cubic tiles over a box of ``extent`` (3,) (a thin axis
    gets one cell)."""
    ext = np.maximum(np.asarray(extent, dtype=np.float64), 0.0)
    if n_tiles <= 1 or not ext.max() > 0:
        return 1, 1, 1
    lo, hi = ext.max() / (n_tiles * 8.0), ext.max() * 2.0  # bisection on the edge length (log scale)
    for _ in range(60):
        e = math.sqrt(lo * hi)
        if np.prod(np.maximum(1.0, np.ceil(ext / e))) > n_tiles:
            lo = e
        else:
            hi = e
    shape = np.maximum(1, np.ceil(ext / hi)).astype(int)
    return int(shape[0]), int(shape[1]), int(shape[2])


class PointTiles:
    """Points (N, 3), or (N, 4) with w ≠ 0, sorted into tiles once, for many projections.

    Parameters
    ----------
    points : (N, 3) or (N, 4) float32 or float64 NumPy array (a ``np.memmap`` or ``np.load(mmap_mode="r")``
        array works: the build reads it in chunks)
        The array :func:`warpcam.project` would get. Rows with NaN/inf are left out of every tile (the engine
        never shows them).
    points_per_tile : int
        Tile count ≈ N / points_per_tile (default 4096).

    Examples
    --------
    >>> import numpy as np, warpcam as wc
    >>> rng = np.random.default_rng(0)
    >>> pts = rng.uniform(-100, 100, (50000, 3))
    >>> tiles = wc.PointTiles(pts, points_per_tile=512)
    >>> cam = wc.Camera.look_at([0, -300, 50], [0, 0, 0], [0, 0, 1], wc.K_from_fov(40, 640, 480), 640, 480)
    >>> a, b = tiles.project([cam]), wc.project(pts, [cam], compact=True)
    >>> bool(np.array_equal(a.point_index, b.point_index))
    True
    """

    def __init__(self, points, *, points_per_tile: int = 4096):
        p = points
        if not isinstance(p, np.ndarray) or p.ndim != 2 or p.shape[1] not in (3, 4) or p.dtype not in (
                np.float32, np.float64):
            hint = ""
            if isinstance(p, np.ndarray) and points_dtype(p.dtype) is not None:  # kept, not copied: convert first
                hint = f"; convert it first: points.astype({str(points_dtype(p.dtype))!r})"
            raise ValueError(f"points must be an (N, 3) or (N, 4) float32 or float64 NumPy array in native byte "
                             f"order, got {type(p).__name__} of shape {getattr(p, 'shape', None)} and dtype "
                             f"{getattr(p, 'dtype', None)}{hint}")
        if int(points_per_tile) < 1:
            raise ValueError(f"points_per_tile must be at least 1, got {points_per_tile}")
        n = len(p)
        self.points = p
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        for s in range(0, n, _BUILD_CHUNK):
            block = p[s:s + _BUILD_CHUNK]
            if block.shape[1] == 4 and np.any(block[:, 3] == 0):
                raise ValueError(f"points must have w ≠ 0 (use SkyIndex for directions), got w = 0 at row "
                                 f"{s + int(np.flatnonzero(block[:, 3] == 0)[0])}")
            x = _positions(block)
            ok = np.isfinite(x).all(axis=1)
            if ok.any():
                lo, hi = np.minimum(lo, x[ok].min(axis=0)), np.maximum(hi, x[ok].max(axis=0))
        if not np.isfinite(lo).all():
            lo = hi = np.zeros(3)
        shape = grid_shape_from_extent(hi - lo, max(1, n // int(points_per_tile)))
        self.shape = shape
        n_tiles = shape[0] * shape[1] * shape[2]
        # tile ids in 16 bits where they fit: NumPy's stable sort of 16-bit keys is a radix sort (O(N), no merge
        # buffers), 10⁸ points in ~1 s instead of ~15 s
        tile = np.empty(n, np.uint16 if n_tiles < np.iinfo(np.uint16).max else np.int32)
        scale = np.array(shape) / np.maximum(hi - lo, 1e-300)
        # exact bounds of each tile's points, gathered in the same pass
        t_lo, t_hi = np.full((3, n_tiles + 1), np.inf), np.full((3, n_tiles + 1), -np.inf)
        for s in range(0, n, _BUILD_CHUNK):
            x = _positions(p[s:s + _BUILD_CHUNK])
            ok = np.isfinite(x).all(axis=1)
            ijk = np.clip(((np.where(ok[:, None], x, lo) - lo) * scale).astype(np.int64), 0, np.array(shape) - 1)
            t = np.where(ok, (ijk[:, 0] * shape[1] + ijk[:, 1]) * shape[2] + ijk[:, 2], n_tiles)
            tile[s:s + len(x)] = t  # past the last tile: in none
            t_ok, x_ok = (t, x) if ok.all() else (t[ok], x[ok])
            for axis in range(3):
                np.minimum.at(t_lo[axis], t_ok, x_ok[:, axis])
                np.maximum.at(t_hi[axis], t_ok, x_ok[:, axis])
        self.order = np.argsort(tile, kind="stable")  # within a tile: ascending point index
        self.starts = np.zeros(n_tiles + 2, np.int64)
        np.cumsum(np.bincount(tile, minlength=n_tiles + 1), out=self.starts[1:])
        self.starts = self.starts[:n_tiles + 1]
        del tile
        counts = np.diff(self.starts)
        nonempty = np.flatnonzero(counts)
        self.tiles = nonempty  # tile ids with points
        self.lo = np.ascontiguousarray(t_lo[:, nonempty].T)
        self.hi = np.ascontiguousarray(t_hi[:, nonempty].T)
        # float32 rounding of x / w in the engine's float64 re-centring is exact for w = 1; pad for general w
        if p.shape[1] == 4:
            pad = 1e-7 * np.maximum(np.abs(self.lo), np.abs(self.hi))
            self.lo -= pad
            self.hi += pad

    def __len__(self) -> int:
        return len(self.points)

    @property
    def n_tiles(self) -> int:
        """Tiles holding points."""
        return len(self.tiles)

    def candidates(self, kept: np.ndarray) -> np.ndarray:
        """(k,) int64 point indices of the tiles ``kept`` (indices into :attr:`tiles`), tile by tile (each tile
        ascending, tiles in order: not sorted overall)."""
        t = self.tiles[kept]
        return indices_of_runs(self.order, self.starts[t], self.starts[t + 1])

    def project(self, cameras, *, image_size=None, near=None, far=None, margin_px=0.0, body=None, body_tol=None,
                zbuffer: bool = False, return_depth_image: bool = False, device: str | None = None,
                threads: int | None = None, compact: bool = True, out=None):
        """Project the tiled points through ``cameras``, each camera only over the tiles its frustum may see.

        Takes :func:`warpcam.project`'s camera and culling arguments and returns what
        ``wc.project(points, cameras, compact=True, ...)`` returns, bit for bit.

        Parameters
        ----------
        cameras, image_size, near, far, margin_px, body, body_tol, zbuffer, return_depth_image, device, threads
            As :func:`warpcam.project`.
        compact : bool
            Must be True.
        out : CompactProjection, optional
            An earlier result of this index (CPU, no z-buffer): its arrays are overwritten when they have room for
            this call's visible points (for loops over frames; fresh memory costs a page fault per 4 KiB). The
            earlier result then holds this call's values.

        Returns
        -------
        CompactProjection
        """
        check_compact(compact, "PointTiles")
        call = validate_call(cameras, image_size, near, far, margin_px, body, body_tol, zbuffer,
                             return_depth_image, device, threads)
        return project_groups(self.points, self.groups(call), call, out)

    def tiles_for(self, call) -> np.ndarray:
        """(n_tiles, M) bool: which tiles each camera of a validated call may see."""
        bounds = field_bounds_from_specs(call.specs, call.margin_px, call.stacks)
        return boxes_meet_frusta(self.lo, self.hi, bounds, call.near, call.far, call.body, call.body_tol)

    def groups(self, call):
        """One group per camera: (cams, candidates, ascending); sorted when a z-buffer needs the index order."""
        keep = self.tiles_for(call)
        for j in range(len(call.specs)):
            cand = self.candidates(np.flatnonzero(keep[:, j]))
            yield np.array([j]), (np.sort(cand) if call.zbuffer else cand), call.zbuffer
