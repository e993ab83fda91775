"""A sky index for directions (w = 0): cells built once per catalog, each camera visiting only the cells that
meet its field.

Two cell grids share one algorithm (measured in ``benchmarks/scale.py``; see docs/scale.md):

- ``"cube"`` (default, no dependency): the six faces of a cube, each an equal-angle grid (``atan`` of the face
  coordinates), cells ordered face → coarse block → fine cell so each coarse block's fine cells are contiguous;
- ``"healpix"`` (``pip install warpcam[healpix]``, healpy): HEALPix NESTED pixels, whose children are
  contiguous by construction.

Every cell has a bounding cap (center, radius). A group of nearby cameras keeps the coarse cells within its
cone, their fine cells within it, and of those the cells whose cap meets at least one camera's padded field
pyramid (:func:`~warpcam.index.cones.caps_meet_pyramids`); the engine then projects the stars of those cells
through the group's cameras. See :mod:`warpcam.index.batch` for why the result equals brute force bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

from ..io.points import points_dtype
from .batch import camera_groups, check_compact, indices_of_runs, project_groups, validate_call
from .cones import PAD_RAD, field_bounds_from_specs

#: fine cells per coarse cell along each axis (cube) — 8 × 8 = 64 = 4³ HEALPix children
BLOCK = 8


class CubeGrid:
    """Equal-angle cube-map cells: 6 faces × n × n, n = ``BLOCK`` × ``n_coarse``."""

    name = "cube"

    def __init__(self, n_coarse: int):
        self.n_coarse = int(n_coarse)
        self.n = self.n_coarse * BLOCK
        self.n_cells = 6 * self.n * self.n
        self.children = BLOCK * BLOCK
        self.fine_center, self.fine_radius = self._caps(self.n, fine=True)
        self.coarse_center, self.coarse_radius = self._caps(self.n_coarse, fine=False)

    @staticmethod
    def _face_frame(face: np.ndarray):
        """(axis, sign, (b, c)) of faces 0..5: axis = face // 2, sign = +1 for even faces."""
        return face // 2, np.where(face % 2 == 0, 1.0, -1.0)

    def _vectors(self, face, a, b):
        """Unit vectors of face coordinates (a, b) ∈ [−1, 1] (equal-angle)."""
        ax, sign = self._face_frame(face)
        v = np.zeros((*np.shape(a), 3))
        other = np.array([[1, 2], [0, 2], [0, 1]])[ax]
        rows = np.arange(v.shape[0])
        v[rows, ax] = sign
        v[rows, other[:, 0]] = np.tan(a * (np.pi / 4))
        v[rows, other[:, 1]] = np.tan(b * (np.pi / 4))
        return v / np.linalg.norm(v, axis=1, keepdims=True)

    def _caps(self, n: int, fine: bool):
        face, i, j = np.meshgrid(np.arange(6), np.arange(n), np.arange(n), indexing="ij")
        face, i, j = face.ravel(), i.ravel(), j.ravel()
        lo_a, lo_b = -1.0 + 2.0 * i / n, -1.0 + 2.0 * j / n
        h = 2.0 / n
        corners = [self._vectors(face, lo_a + da, lo_b + db) for da in (0.0, h) for db in (0.0, h)]
        center = sum(corners)
        center /= np.linalg.norm(center, axis=1, keepdims=True)
        radius = np.max([2.0 * np.arctan2(np.linalg.norm(c - center, axis=1), np.linalg.norm(c + center, axis=1))
                         for c in corners], axis=0) + 1e-9
        ids = self._cell_id(face, i, j, n) if fine else (face * n + i) * n + j
        order = np.argsort(ids)
        return center[order], radius[order]

    def _cell_id(self, face, i, j, n):
        """Fine cell id: face, coarse block (i // BLOCK, j // BLOCK), then the cell inside the block."""
        nc = n // BLOCK
        coarse = (face * nc + i // BLOCK) * nc + j // BLOCK
        return coarse * self.children + (i % BLOCK) * BLOCK + j % BLOCK

    def cell_of(self, v: np.ndarray) -> np.ndarray:
        """(N,) fine cell of unit vectors (N, 3) float64."""
        a = np.abs(v)
        ax = np.argmax(a, axis=1)
        rows = np.arange(len(v))
        big = a[rows, ax]
        face = 2 * ax + (v[rows, ax] < 0)
        other = np.array([[1, 2], [0, 2], [0, 1]])[ax]
        p = np.arctan(v[rows[:, None], other] / big[:, None]) * (4 / np.pi)
        ij = np.clip(((p + 1.0) * (self.n / 2)).astype(np.int64), 0, self.n - 1)
        return self._cell_id(face, ij[:, 0], ij[:, 1], self.n)


class HealpixGrid:
    """HEALPix NESTED pixels through healpy: fine nside = 8 × coarse nside (64 children per coarse pixel)."""

    name = "healpix"

    def __init__(self, nside_coarse: int):
        try:
            import healpy as hp
        except ImportError:
            raise ImportError("grid='healpix' needs healpy: pip install warpcam[healpix]") from None
        self._hp = hp
        self.nside = int(nside_coarse) * BLOCK
        self.n_cells = hp.nside2npix(self.nside)
        self.children = BLOCK * BLOCK
        nc = int(nside_coarse)
        self.fine_center = np.stack(hp.pix2vec(self.nside, np.arange(self.n_cells), nest=True), axis=1)
        self.fine_radius = np.full(self.n_cells, hp.max_pixrad(self.nside) * (1 + 1e-6) + 1e-9)
        self.coarse_center = np.stack(hp.pix2vec(nc, np.arange(hp.nside2npix(nc)), nest=True), axis=1)
        self.coarse_radius = np.full(len(self.coarse_center), hp.max_pixrad(nc) * (1 + 1e-6) + 1e-9)

    def cell_of(self, v: np.ndarray) -> np.ndarray:
        return np.asarray(self._hp.vec2pix(self.nside, v[:, 0], v[:, 1], v[:, 2], nest=True), np.int64)


def _grid(name: str, n: int, cell_deg: float | None):
    """A grid with about ``n / 8`` points per fine cell (cells of 0.1° to 8°), or cells of ``cell_deg``."""
    if cell_deg is None:
        cells = max(n / 8.0, 1.0)
        cell_deg = math.degrees(math.sqrt(4 * math.pi / cells))
    cell_deg = float(np.clip(cell_deg, 0.1, 8.0))
    if name == "cube":
        n_face = 90.0 / cell_deg
        return CubeGrid(max(1, round(n_face / BLOCK)))
    if name == "healpix":
        nside = 58.6 / cell_deg  # HEALPix pixels are ≈ 58.6° / nside across
        return HealpixGrid(max(1, 2 ** round(math.log2(max(nside / BLOCK, 1.0)))))
    raise ValueError(f"grid must be 'cube' or 'healpix', got {name!r}")


def representatives(K: np.ndarray, size: np.ndarray, R: np.ndarray, margin_px: np.ndarray, n_reps: int = 8
                    ) -> tuple[np.ndarray, float]:
    """A few of a group's cameras whose fields, widened by ``slack_rad``, hold all the others' fields.

    Cameras with the same K, image size and margin have congruent field pyramids, turned by ``R_jᵀ R_r`` from
    one to another; a turn by θ moves every direction by at most θ, so a cell that meets camera j's pyramid is
    within θ of camera r's. Every ⌈g / n_reps⌉-th camera stands for those after it, and the slack is the largest
    such θ. Returns (indices into the group, slack in radians); all cameras and no slack when their K, sizes or
    margins differ.

    Parameters
    ----------
    K : (g, 3, 3) float64
        Intrinsics of one group's perspective cameras.
    size : (g, 2) int
        Their (width, height), pixels.
    R : (g, 3, 3) float64
        Their rotations (world → camera).
    margin_px : (g,) float64
        Their margins (a wider margin is a wider pyramid).
    n_reps : int
        About this many representatives.
    """
    g = len(K)
    if g <= n_reps or not (bool((K == K[0]).all()) and bool((size == size[0]).all())
                           and bool((margin_px == margin_px[0]).all())):
        return np.arange(g), 0.0
    step = -(-g // n_reps)
    rep_of = (np.arange(g) // step) * step
    trace = np.einsum("mij,mij->m", R, R[rep_of])  # trace(R_j R_rᵀ) = trace(R_jᵀ R_r)
    theta = np.arccos(np.clip((trace - 1.0) / 2.0, -1.0, 1.0))
    return np.arange(0, g, step), float(theta.max()) + 1e-9


class SkyIndex:
    """Directions (N, 4) with w = 0 (unit vectors to stars), sorted into sky cells once, for many projections.

    Parameters
    ----------
    directions : (N, 4) float32 or float64 NumPy array
        Homogeneous directions, w = 0 (the array :func:`warpcam.project` would get; ``StarCatalog.directions``).
        Rows with NaN/inf or all zero are kept out of every cell (the engine never shows them).
    grid : {"cube", "healpix"}
        Cell grid (see the module docstring).
    cell_deg : float, optional
        Fine cell size, degrees (default: about 8 directions per cell, 0.1° to 8°).

    Examples
    --------
    >>> import warpcam as wc
    >>> cat = wc.synthetic_catalog(20000, seed=1)
    >>> index = wc.SkyIndex(cat.directions())
    >>> cams = [wc.star_tracker_camera(20, 256, 256, 5.5, ra, 10, 0) for ra in (0, 5, 10)]
    >>> a = index.project(cams)
    >>> b = wc.project(cat.directions(), cams, compact=True)
    >>> bool((a.point_index == b.point_index).all() and (a.counts == b.counts).all())
    True
    """

    def __init__(self, directions, *, grid: str = "cube", cell_deg: float | None = None):
        d = np.asarray(directions)
        want = points_dtype(d.dtype)
        if not isinstance(directions, np.ndarray) or d.ndim != 2 or d.shape[1] != 4 or want not in (
                np.float32, np.float64) or d.dtype.kind != "f":
            raise ValueError(f"directions must be an (N, 4) float32 or float64 NumPy array with w = 0, got "
                             f"{type(directions).__name__} of shape {getattr(d, 'shape', None)} and dtype {d.dtype}")
        if d.dtype != want:  # float16 or another byte order: converted once (exactly)
            d = d.astype(want)
        w_bad = np.count_nonzero(d[:, 3] != 0)
        if w_bad:
            raise ValueError(f"directions must all have w = 0 (use PointTiles for points), got {w_bad} rows "
                             f"with w ≠ 0 (first at row {int(np.flatnonzero(d[:, 3] != 0)[0])})")
        self.directions = d
        self.grid = _grid(grid, len(d), cell_deg)
        v = d[:, :3].astype(np.float64)
        norm = np.linalg.norm(v, axis=1)
        ok = np.isfinite(norm) & (norm > 0)
        cell = np.full(len(d), self.grid.n_cells, np.int64)  # past the last cell: in none
        cell[ok] = self.grid.cell_of(v[ok] / norm[ok, None])
        self.order = np.argsort(cell, kind="stable")  # within a cell: ascending catalog index
        self.starts = np.searchsorted(cell[self.order], np.arange(self.grid.n_cells + 1))

    def __len__(self) -> int:
        return len(self.directions)

    def cells_for(self, axis, radius_rad: float, planes, slack_rad: float = 0.0) -> np.ndarray:
        """Fine cells that may hold a direction inside one of the pyramids ``planes`` (G, 4, 3) widened by
        ``slack_rad``, all within the cone (``axis`` (3,), ``radius_rad``). Returns (k,) int64 cell ids, ascending."""
        g = self.grid
        if radius_rad >= np.pi:
            coarse = np.arange(len(g.coarse_center))
        else:
            lim = np.cos(np.minimum(radius_rad + g.coarse_radius + PAD_RAD, np.pi))
            coarse = np.flatnonzero(g.coarse_center @ axis >= lim)
        fine = (coarse[:, None] * g.children + np.arange(g.children)).ravel()
        if radius_rad < np.pi:
            lim = np.cos(np.minimum(radius_rad + g.fine_radius[fine] + PAD_RAD, np.pi))
            fine = fine[g.fine_center[fine] @ axis >= lim]
        from .cones import caps_meet_pyramids

        return fine[caps_meet_pyramids(g.fine_center[fine], g.fine_radius[fine] + slack_rad, planes).any(axis=1)]

    def candidates(self, cells: np.ndarray) -> np.ndarray:
        """(k,) int64 ascending catalog indices of the directions in ``cells``."""
        return np.sort(indices_of_runs(self.order, self.starts[cells], self.starts[cells + 1]))

    def project(self, cameras, *, image_size=None, near=None, far=None, margin_px=0.0, body=None, body_tol=None,
                zbuffer: bool = False, return_depth_image: bool = False, device: str | None = None,
                threads: int | None = None, compact: bool = True, group_deg: float | None = None,
                max_group: int = 256, out=None):
        """Project the indexed directions through ``cameras``, visiting only the cells each field meets.

        Takes :func:`warpcam.project`'s camera and culling arguments and returns what
        ``wc.project(directions, cameras, compact=True, ...)`` returns, bit for bit (counts, indices in its
        order, uv, depth, depth images).

        Parameters
        ----------
        cameras, image_size, near, far, margin_px, body, body_tol, zbuffer, return_depth_image, device, threads
            As :func:`warpcam.project`.
        compact : bool
            Must be True (a dense result is M × N whatever the index).
        group_deg : float, optional
            Cameras whose axes lie within this angle share one engine call over the union of their cells
            (default: 20 % of the median field cone's radius, at least 0.5°).
        max_group : int
            At most this many cameras per engine call.
        out : CompactProjection, optional
            An earlier result of this index (CPU, no z-buffer): its arrays are overwritten when they have room for
            this call's visible points (for loops over frames; fresh memory costs a page fault per 4 KiB). The
            earlier result then holds this call's values.

        Returns
        -------
        CompactProjection
        """
        check_compact(compact, "SkyIndex")
        call = validate_call(cameras, image_size, near, far, margin_px, body, body_tol, zbuffer,
                             return_depth_image, device, threads)
        return project_groups(self.directions, self.groups(call, group_deg, int(max_group)), call, out)

    def groups(self, call, group_deg, max_group):
        """(cams, candidates) per group of cameras (see :func:`warpcam.index.batch.project_groups`)."""
        bounds = field_bounds_from_specs(call.specs, call.margin_px, call.stacks)
        persp = np.flatnonzero(bounds.perspective)
        affine = np.flatnonzero(~bounds.perspective)
        if len(affine):  # an affine camera has no finite image of a direction: nothing to project
            yield affine, np.zeros(0, np.int64), True
        if not len(persp):
            return
        radius = bounds.radius_rad[persp]
        finite = radius[radius < np.pi]
        spread = math.radians(group_deg) if group_deg is not None else max(
            0.2 * float(np.median(finite)) if len(finite) else 0.0, math.radians(0.5))
        axis = bounds.axis[persp]
        K, R, size = call.stacks.K[persp], call.stacks.R[persp], call.stacks.size[persp]
        margin = np.asarray(call.margin_px, np.float64)[persp]
        for grp in camera_groups(axis, spread, max(1, max_group)):
            a0 = axis[grp[0]]
            cone = np.max(np.arccos(np.clip(axis[grp] @ a0, -1.0, 1.0)) + radius[grp]) + 1e-9
            reps, slack = representatives(K[grp], size[grp], R[grp], margin[grp])
            cells = self.cells_for(a0, float(cone), bounds.planes[persp[grp][reps]], slack)
            yield persp[grp], self.candidates(cells), True
