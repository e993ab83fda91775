"""Project points held in chunked storage (zarr, ``.npy`` memory maps) with Dask, chunk by chunk, on one machine
or a cluster.

:func:`project` turns a Dask array of points (N, 3 | 4), chunked along N, into lazy results: per-camera visible
counts, the compacted visible sets (Dask arrays), summed star-field images and min-merged z-buffer depth
images. Each chunk is one *pure* task: the Warp engine (:func:`warpcam.project`) on that chunk alone. So

- the results equal one engine call over the same chunks in one process: counts, indices, uv and depth exactly,
  depth images exactly (a minimum does not depend on order), star images to float32 rounding (sums in another
  order);
- a lost worker's chunks are simply recomputed by the scheduler (``dask.distributed`` retries tasks of a dead
  worker; nothing is written in place, so nothing can be half-updated);
- each worker process compiles (or loads from Warp's kernel cache) the engine's modules once, on its first
  chunk, and reuses them for every later chunk;
- progress is Dask's own: ``dask.diagnostics.ProgressBar`` on the local schedulers, ``distributed.progress`` or
  the dashboard on a cluster.

One worker per GPU: start workers with ``CUDA_VISIBLE_DEVICES=<i> dask worker ... --nthreads 1`` (or dask-cuda's
``LocalCUDACluster``, which does that for you); ``device=None`` then picks each worker's GPU. See docs/scale.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .engine.cameras import camera_specs
from .engine.results import CompactProjection
from .io.points import memmap_npy, points_dtype


@dataclass
class DaskProjection:
    """Lazy results of :func:`project` (Dask arrays; compute them together with ``dask.compute`` so that each
    chunk is projected once).

    Attributes
    ----------
    counts : (M,) int64 Dask array
        Visible points per camera.
    camera_index, point_index : (K,) int32 / int64 Dask arrays (chunk sizes unknown until computed)
        The visible (camera, point) pairs, chunk by chunk (within a chunk camera-major); ``point_index`` is the
        row in the whole array. :meth:`compute_compact` puts them in the engine's order.
    uv : (K, 2) float32 Dask array
    depth : (K,) float32 Dask array
    star_images : list of (H, W) float32 Dask arrays, or None
        Per camera, the sum over chunks of :func:`warpcam.splat_gaussians` of its visible points.
    depth_images : list of (H, W) float32 Dask arrays, or None
        Per camera, the per-pixel minimum over chunks of the engine's z-buffer depth images (+inf: empty).
    """

    counts: object
    camera_index: object
    point_index: object
    uv: object
    depth: object
    star_images: list | None
    depth_images: list | None
    cameras: list

    def compute_compact(self, **compute_kwargs) -> CompactProjection:
        """Compute the visible sets and return them as one :class:`~warpcam.engine.results.CompactProjection`
        in the engine's order (camera-major, then point index), as ``wc.project(all_points, cameras,
        compact=True)`` would."""
        dask, _ = _import_dask()

        cam, pidx, uv, depth = dask.compute(self.camera_index, self.point_index, self.uv, self.depth,
                                            **compute_kwargs)
        order = np.argsort(cam, kind="stable")  # chunks are in row order, so within a camera rows ascend
        m = len(self.cameras)
        counts = np.bincount(cam, minlength=m).astype(np.int64)
        offsets = np.zeros(m + 1, np.int64)
        np.cumsum(counts, out=offsets[1:])
        return CompactProjection(cam[order].astype(np.int32), pidx[order], uv[order], depth[order], counts, offsets,
                                 self.cameras)


def _import_dask():
    """``(dask, dask.array)``, or ModuleNotFoundError naming the extra that brings them."""
    try:
        import dask
        import dask.array as da
    except ImportError as exc:
        raise ModuleNotFoundError(f"warpcam.dask needs Dask: pip install 'warpcam[dask]' ({exc})") from exc
    return dask, da


def chunk_points(block: np.ndarray, w: float | None) -> np.ndarray:
    """The engine's input for one chunk: (n, 3) points get the column ``w`` when one is given (``w=0``: a store
    of unit vectors holds stars with w implicit)."""
    if w is None or block.shape[1] == 4:
        return block
    out = np.empty((len(block), 4), block.dtype)
    out[:, :3] = block
    out[:, 3] = w
    return out


def project_chunk(block: np.ndarray, start: int, cameras, options: dict) -> dict:
    """One task: the engine on one chunk. A pure function of its inputs (no state is kept or written).

    Parameters
    ----------
    block : (n, 3) or (n, 4) NumPy array
        Rows ``start … start + n`` of the points.
    start : int
        The chunk's first row in the whole array.
    cameras : list of Camera / OrthographicCamera
    options : dict
        ``w``, ``project`` (keyword arguments of :func:`warpcam.project`), ``star_images``, ``sigma_px``,
        ``depth_images``, ``flux`` ((n,) array or None).

    Returns
    -------
    dict
        ``counts`` (M,), ``camera_index``, ``point_index`` (global), ``uv``, ``depth``, and ``star_images`` /
        ``depth_images`` as (M, H, W) float32 when asked for.
    """
    import warpcam as wc

    pts = chunk_points(np.ascontiguousarray(block), options["w"])
    kw = options["project"]
    r = wc.project(pts, cameras, compact=True, **kw)
    out = {"counts": np.asarray(r.counts, np.int64), "camera_index": np.asarray(r.camera_index, np.int32),
           "point_index": np.asarray(r.point_index, np.int64) + int(start), "uv": np.asarray(r.uv, np.float32),
           "depth": np.asarray(r.depth, np.float32)}
    specs = camera_specs(cameras)
    if options["star_images"]:
        flux = options["flux"]
        imgs = []
        for m, s in enumerate(specs):
            lo, hi = r.offsets[m], r.offsets[m + 1]
            f = np.ones(hi - lo) if flux is None else np.asarray(flux, np.float64)[out["point_index"][lo:hi] - start]
            imgs.append(wc.splat_gaussians(out["uv"][lo:hi].astype(np.float64), f, s.width, s.height,
                                           sigma_px=options["sigma_px"], device=kw.get("device"),
                                           threads=kw.get("threads")))
        out["star_images"] = np.stack(imgs)
    if options["depth_images"]:
        z = wc.project(pts, cameras, compact=True, zbuffer=True, return_depth_image=True, **kw)
        out["depth_images"] = np.stack(z.depth_images)
    return out


def project(points, cameras, *, image_size=None, w: float | None = None, near=None, far=None, margin_px=0.0,
            body=None, body_tol=None, device: str | None = None, threads: int | None = None,
            star_images: bool = False, flux=None, sigma_px: float = 1.0, depth_images: bool = False
            ) -> DaskProjection:
    """Project a Dask array of points through cameras, chunk by chunk, lazily.

    Parameters
    ----------
    points : (N, 3) or (N, 4) Dask array, float32 or float64
        E.g. ``da.from_zarr(path)`` or :func:`points_from_npy`; chunked along N only (other chunkings are
        rechunked to whole rows).
    cameras : Camera, OrthographicCamera, a list of them, or (3, 4) / (M, 3, 4) P with ``image_size``
    image_size : (2,) or (M, 2), optional
    w : float, optional
        For (N, 3) stores: the homogeneous w given to every row (``w=0``: unit vectors to stars). None: (N, 3)
        rows are Euclidean points, as in :func:`warpcam.project`.
    near, far, margin_px, body, body_tol, device, threads
        As :func:`warpcam.project`, on each worker (``device=None``: the worker's GPU when it has one, else its
        CPU; ``threads``: CPU threads per task, e.g. cores per worker).
    star_images : bool
        Also return each camera's summed star image (:func:`warpcam.splat_gaussians` of its visible points).
    flux : (N,) Dask array, optional
        Flux (electrons) per point for ``star_images`` (default 1), chunked like ``points``.
    sigma_px : float
        PSF σ, pixels, for ``star_images``.
    depth_images : bool
        Also return each camera's z-buffer depth image (minimum over chunks).

    Returns
    -------
    DaskProjection
        Lazy; nothing runs until it is computed.
    """
    dask, da = _import_dask()

    if not isinstance(points, da.Array):
        raise TypeError(f"points must be a Dask array (dask.array.from_zarr, points_from_npy), got "
                        f"{type(points).__name__}; use warpcam.project for in-memory arrays")
    if points.ndim != 2 or points.shape[1] not in (3, 4):
        raise ValueError(f"points must have shape (N, 3) or (N, 4), got {points.shape}")
    if any(math.isnan(c) for c in points.chunks[0]):  # a boolean selection's chunks: no row's index is known
        raise ValueError("points has chunks of unknown size (a boolean selection such as x[x[:, 2] > 0]): the "
                         "rows' indices are not known; call points.compute_chunk_sizes() first")
    want = points_dtype(points.dtype)
    if want is None:
        raise TypeError(f"points must be float32 or float64 (float16 and integers are converted), got "
                        f"{points.dtype}")
    if np.dtype(points.dtype) != want:  # integers, float16, another byte order: converted chunk by chunk
        points = points.astype(want)
    if w is not None and not np.isfinite(w):
        raise ValueError(f"w must be a finite number, got {w}")
    if w is not None and points.shape[1] == 4:
        raise ValueError("w is for (N, 3) points (every row given that w); (N, 4) rows carry their own w")
    if star_images:  # checked here, not in the first task that runs
        from .render.starfield import check_psf

        check_psf(sigma_px)  # splat_gaussians' default truncation, which the tasks use
    specs = camera_specs(cameras, image_size)
    from .index.batch import validate_call

    call = validate_call(cameras, image_size, near, far, margin_px, body, body_tol, False, False, device, threads)
    if len(points.chunks[1]) != 1:
        points = points.rechunk({1: -1})
    flux_blocks = None
    if flux is not None:
        if not isinstance(flux, da.Array) or flux.shape != (points.shape[0],):
            raise ValueError(f"flux must be an ({points.shape[0]},) Dask array, got {getattr(flux, 'shape', flux)}")
        flux_blocks = flux.rechunk((points.chunks[0],)).to_delayed().ravel()
    kw = {"near": call.near, "far": call.far, "margin_px": call.margin_px, "body": body, "body_tol": body_tol,
          "device": device, "threads": threads}
    payload = dask.delayed(call.cameras, pure=True)
    m = len(specs)
    starts = np.concatenate([[0], np.cumsum(points.chunks[0])[:-1]]).astype(np.int64)
    parts = []
    for i, block in enumerate(points.to_delayed().ravel()):
        options = {"w": w, "project": kw, "star_images": star_images, "sigma_px": float(sigma_px),
                   "depth_images": depth_images, "flux": None if flux_blocks is None else flux_blocks[i]}
        parts.append(dask.delayed(project_chunk, pure=True)(block, int(starts[i]), payload, options))

    def field(name, shape, dtype):
        return [da.from_delayed(dask.delayed(dict.__getitem__, pure=True)(p, name), shape, dtype=dtype) for p in parts]

    if not parts:
        raise ValueError("points has no rows")
    counts = da.stack(field("counts", (m,), np.int64)).sum(axis=0)
    cat = da.concatenate
    result = DaskProjection(counts, cat(field("camera_index", (np.nan,), np.int32)),
                            cat(field("point_index", (np.nan,), np.int64)), cat(field("uv", (np.nan, 2), np.float32)),
                            cat(field("depth", (np.nan,), np.float32)), None, None, specs)
    same_size = len({(s.height, s.width) for s in specs}) == 1
    if (star_images or depth_images) and not same_size:
        raise ValueError("star_images and depth_images need cameras of one image size; split the call by size")
    if star_images and m:
        shape = (m, specs[0].height, specs[0].width)
        stack = da.stack(field("star_images", shape, np.float32)).sum(axis=0, dtype=np.float32)
        result.star_images = [stack[j] for j in range(m)]
    if depth_images and m:
        shape = (m, specs[0].height, specs[0].width)
        stack = da.stack(field("depth_images", shape, np.float32)).min(axis=0)
        result.depth_images = [stack[j] for j in range(m)]
    return result


def points_from_npy(path, chunk_rows: int = 1 << 22):
    """A Dask array over an ``.npy`` file of (N, 3 | 4) points, read by each task through a memory map of its own
    rows (the file is never loaded whole, and no array travels in the task graph: only the path and the rows).

    Parameters
    ----------
    path : str or path-like
        A ``.npy`` file (``np.save`` or ``np.lib.format.open_memmap``) on storage every worker can read.
    chunk_rows : int
        Rows per chunk.
    """
    import os

    dask, da = _import_dask()

    path = os.fspath(path)
    head = memmap_npy(path)
    n, width, dtype = head.shape[0], head.shape[1], head.dtype
    del head
    if int(chunk_rows) < 1:
        raise ValueError(f"chunk_rows must be at least 1, got {chunk_rows}")
    step = int(chunk_rows)
    blocks = [da.from_delayed(dask.delayed(_read_rows, pure=True)(path, s, min(s + step, n)),
                              (min(s + step, n) - s, width), dtype=dtype) for s in range(0, n, step)]
    return da.concatenate(blocks) if blocks else da.zeros((0, width), dtype=dtype)


def _read_rows(path: str, start: int, stop: int) -> np.ndarray:
    return np.array(memmap_npy(path)[start:stop])
