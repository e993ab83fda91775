"""Run the engine on (camera group × candidate points) and merge the parts into one brute-force-ordered result.

Shared by :class:`~warpcam.index.sky.SkyIndex` and :class:`~warpcam.index.tiles.PointTiles`: each group of
cameras goes through :func:`warpcam.project` once with its candidate points (a superset of what any camera of
the group sees, ascending catalog index), and the parts are gathered back into camera-major, point-ascending
order with the catalog's indices: the result of one brute-force ``compact=True`` call, bit for bit.
"""

from __future__ import annotations

import contextlib
import contextvars
from dataclasses import dataclass

import numpy as np

from ..engine.cameras import CameraSpec, camera_data, camera_specs
from ..engine.results import CompactProjection
from ..geometry.bodies import Ellipsoid
from ..geometry.camera import Camera, OrthographicCamera
from .cones import CameraStacks, stacks_from_specs

#: set while an index runs the engine on its parts: the automatic rule then leaves those calls alone
_INSIDE = contextvars.ContextVar("warpcam_index_inside", default=False)


@contextlib.contextmanager
def plain_engine():
    """Inside this context :func:`warpcam.project` never indexes on its own (an index's own engine calls run in
    it; benchmarks use it for brute force)."""
    token = _INSIDE.set(True)
    try:
        yield
    finally:
        _INSIDE.reset(token)


def is_plain_engine() -> bool:
    """True inside :func:`plain_engine` (while an index runs the engine on its parts)."""
    return _INSIDE.get()


@dataclass(frozen=True)
class Call:
    """One validated call of an index's ``project``: cameras and the options passed to :func:`warpcam.project`."""

    specs: list[CameraSpec]
    cameras: list  # Camera / OrthographicCamera objects, one per spec
    near: np.ndarray  # (M,) float64, the caller's values (−inf: none)
    far: np.ndarray
    margin_px: np.ndarray
    body: Ellipsoid | None
    body_tol: float | None
    zbuffer: bool
    return_depth_image: bool
    device: str | None
    threads: int | None
    table: np.ndarray  # (M,) the engine's camera rows (:func:`~warpcam.engine.cameras.camera_data`)
    stacks: CameraStacks  # the cameras as arrays


def _per_camera(value, m: int, default: float) -> np.ndarray:
    if value is None:
        return np.full(m, default)
    return np.broadcast_to(np.asarray(value, dtype=np.float64), (m,)).copy()


def check_compact(compact, owner: str) -> None:
    """An index's ``project`` returns compact results only: refuse anything but ``compact=True``."""
    if compact is not True:
        raise ValueError(f"{owner}.project returns compact results only: pass compact=True (a dense result is "
                         "M × N, which no index makes smaller)")


def validate_call(cameras, image_size, near, far, margin_px, body, body_tol, zbuffer, return_depth_image,
                  device, threads) -> Call:
    """Check the arguments as :func:`warpcam.project` does (its own messages) and keep the caller's values, so
    that each part's engine call gets exactly what one brute-force call would have got."""
    if not isinstance(zbuffer, bool):
        raise TypeError("zbuffer must be bool")
    if return_depth_image and not zbuffer:
        raise ValueError("return_depth_image needs zbuffer=True")
    specs = camera_specs(cameras, image_size)
    table = camera_data(specs, near, far, margin_px, body, body_tol)  # raises the engine's messages
    if isinstance(cameras, (Camera, OrthographicCamera)):
        objs = [cameras]
    elif isinstance(cameras, (list, tuple)) and all(isinstance(c, (Camera, OrthographicCamera)) for c in cameras):
        objs = list(cameras)
    else:  # a stack of P: the same K, R, C the engine takes from it
        objs = [Camera(s.K, s.R, s.C, s.width, s.height, s.name) for s in specs]
    m = len(specs)
    return Call(specs, objs, _per_camera(near, m, -np.inf), _per_camera(far, m, np.inf),
                _per_camera(margin_px, m, 0.0), body, body_tol, zbuffer, bool(return_depth_image), device, threads,
                table, stacks_from_specs(specs))


def project_groups(points: np.ndarray, groups, call: Call, out: CompactProjection | None = None) -> CompactProjection:
    """Project each group's candidates through its cameras and merge.

    Parameters
    ----------
    points : (N, 3) or (N, 4) NumPy array
        The whole catalog (the same array a brute-force call would get).
    groups : iterable of (cams, cand, ascending)
        ``cams`` (g,) int64 camera indices, each camera in exactly one group; ``cand`` (k,) int64 distinct point
        indices, a superset of what each of the group's cameras can see; ``ascending``: whether ``cand`` is
        sorted (required with a z-buffer, whose ties go to the lower index; otherwise the visible points are put
        back in index order).
    call : Call
    out : CompactProjection, optional
        An earlier result whose arrays are overwritten when they have room (CPU, no z-buffer, one batch).

    Returns
    -------
    CompactProjection
        Equal to ``wc.project(points, cameras, compact=True, ...)``: counts, indices, uv and depth.

    On the CPU without a z-buffer the groups go in batches of about :data:`BATCH_CANDIDATES` candidates through
    :func:`~warpcam.engine.compact.compact_groups` (two passes writing one result); otherwise each group is one
    :func:`warpcam.project` call and the parts are merged.
    """
    import warpcam as wc

    if out is not None and not isinstance(out, CompactProjection):
        raise TypeError(f"out must be an earlier CompactProjection of this index, got {type(out).__name__}")
    m = len(call.specs)
    host = _cpu_host(points, call)
    parts = []
    counts = np.zeros(m, np.int64)
    depth_images = [None] * m if call.return_depth_image else None
    seen = np.zeros(m, bool)
    batch: list = []
    batch_size = 0

    def flush():
        from ..engine.compact import compact_groups
        from ..engine.pool import call_threads

        pairs = sum(len(c) * len(k) for c, k in batch)
        store = getattr(out, "_storage", None) if not parts else None
        arrays, cnt, _off, store = compact_groups(host, batch, call.table, call_threads(call.threads, pairs, "cpu"),
                                                  store)
        cams = np.sort(np.concatenate([c for c, _ in batch]))
        counts[cams] = cnt[cams]
        parts.append((cams, cnt[cams], *arrays[1:], arrays, store))
        batch.clear()

    with plain_engine():
        for cams, cand, ascending in groups:
            cams = np.asarray(cams, np.int64)
            seen[cams] = True
            if host is not None:
                cand = np.asarray(cand, np.int64)
                batch.append((cams, cand if ascending else np.sort(cand)))
                batch_size += len(cand)
                if batch_size >= BATCH_CANDIDATES:
                    flush()
                    batch_size = 0
                continue
            if len(cand) == 0:
                if depth_images is not None:
                    for j in cams:
                        s = call.specs[j]
                        depth_images[j] = np.full((s.height, s.width), np.inf, np.float32)
                continue
            r = wc.project(points[cand], [call.cameras[j] for j in cams], near=call.near[cams],
                           far=call.far[cams], margin_px=call.margin_px[cams], body=call.body,
                           body_tol=call.body_tol, zbuffer=call.zbuffer, return_depth_image=call.return_depth_image,
                           compact=True, device=call.device, threads=call.threads)
            counts[cams] = r.counts
            if depth_images is not None:
                for j, img in zip(cams, r.depth_images, strict=True):
                    depth_images[j] = img
            pidx, puv, pdepth = cand[np.asarray(r.point_index)], np.asarray(r.uv), np.asarray(r.depth)
            if not ascending:  # candidates in tile order: put each camera's visible points in index order
                key = np.asarray(r.camera_index, np.int64) * (len(points) + 1) + pidx
                if len(key) > 1 and bool((np.diff(key) < 0).any()):
                    perm = np.argsort(key, kind="stable")
                    pidx, puv, pdepth = pidx[perm], puv[perm], pdepth[perm]
            parts.append((cams, r.counts, pidx, puv, pdepth, None, None))
    if batch:
        flush()
    if not seen.all():
        raise RuntimeError("internal: a camera was left out of every group")
    offsets = np.zeros(m + 1, np.int64)
    np.cumsum(counts, out=offsets[1:])
    if host is not None and len(parts) == 1 and len(parts[0][0]) == m:  # one batch: already the whole result
        arrays, store = parts[0][5], parts[0][6]
        return CompactProjection(*arrays, counts, offsets, call.specs, None, store)
    total = int(offsets[-1])
    point_index = np.empty(total, np.int64)
    uv = np.empty((total, 2), np.float32)
    depth = np.empty(total, np.float32)
    for cams, cnt, pidx, puv, pdepth, _arrays, _store in parts:
        if cams[-1] - cams[0] + 1 == len(cams) and (len(cams) == 1 or bool((np.diff(cams) == 1).all())):
            lo, hi = offsets[cams[0]], offsets[cams[-1] + 1]  # a run of cameras in the caller's order: one copy
            point_index[lo:hi], uv[lo:hi], depth[lo:hi] = pidx, puv, pdepth
            continue
        local = np.zeros(len(cams) + 1, np.int64)
        np.cumsum(cnt, out=local[1:])
        dest = np.repeat(offsets[cams] - local[:-1], cnt) + np.arange(local[-1])
        point_index[dest] = pidx
        uv[dest] = puv
        depth[dest] = pdepth
    camera_index = np.repeat(np.arange(m, dtype=np.int32), counts)
    return CompactProjection(camera_index, point_index, uv, depth, counts, offsets, call.specs, depth_images)


#: candidate indices per batch of :func:`project_groups`'s CPU path (int64: 256 MiB of them at most in flight)
BATCH_CANDIDATES = 1 << 25


def _cpu_host(points, call: Call) -> np.ndarray | None:
    """The C-contiguous host array of NumPy ``points`` when the call runs on the CPU without a z-buffer (the
    batched two-pass path of :func:`project_groups`); else None."""
    from ..engine.arrays import points_in
    from ..engine.device import resolve_device

    if call.zbuffer or not isinstance(points, np.ndarray) or resolve_device(call.device, "cpu") != "cpu":
        return None
    host = points_in(points).host
    return host if host is not None and host.flags.c_contiguous else None


def indices_of_runs(order: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``order[lo[0]:hi[0]]``, ``order[lo[1]:hi[1]]``, ... concatenated: the members of bucketed items.

    ``order`` lists item indices bucket by bucket, ``[lo, hi)`` the runs of the buckets wanted (in that order).
    """
    n = hi - lo
    total = int(n.sum())
    if total == 0:
        return np.zeros(0, np.int64)
    first = np.zeros(len(n), np.int64)
    np.cumsum(n[:-1], out=first[1:])
    return order[np.repeat(lo - first, n) + np.arange(total)]


def camera_order(axis: np.ndarray) -> np.ndarray:
    """(M,) an order of unit vectors (M, 3) along a space-filling path (cube face, then Morton order of a
    64 × 64 grid on it): neighbours in it point nearly the same way, so consecutive cameras share candidates."""
    a = np.abs(axis)
    face = np.argmax(a, axis=1)
    big = a[np.arange(len(axis)), face]
    sign = axis[np.arange(len(axis)), face] < 0
    other = np.array([[1, 2], [0, 2], [0, 1]])[face]
    p = np.take_along_axis(axis, other, axis=1) / np.maximum(big, 1e-300)[:, None]
    ij = np.clip(((p + 1.0) * 32.0).astype(np.int64), 0, 63)
    morton = np.zeros(len(axis), np.int64)
    for bit in range(6):
        morton |= ((ij[:, 0] >> bit) & 1) << (2 * bit + 1) | ((ij[:, 1] >> bit) & 1) << (2 * bit)
    return np.lexsort((morton, 2 * face + sign))


def greedy_groups(order: np.ndarray, axis: np.ndarray, spread_rad: float, max_group: int) -> list[np.ndarray]:
    """Cut ``order`` into runs whose axes stay within ``spread_rad`` of the run's first axis, ≤ ``max_group``
    long. Returns a list of (g,) int64 camera index arrays."""
    groups, start = [], 0
    cos_spread = np.cos(spread_rad)
    n = len(order)
    while start < n:
        a0 = axis[order[start]]
        stop = min(start + max_group, n)
        within = axis[order[start:stop]] @ a0 >= cos_spread
        run = int(np.argmin(within)) if not within.all() else stop - start
        run = max(run, 1)
        groups.append(order[start:start + run])
        start += run
    return groups


def camera_groups(axis: np.ndarray, spread_rad: float, max_group: int) -> list[np.ndarray]:
    """Groups of cameras with nearby axes (M, 3): runs of the caller's order when it already moves smoothly (an
    orbit, a scan: each group then fills one slice of the result), else runs along :func:`camera_order`."""
    as_given = greedy_groups(np.arange(len(axis)), axis, spread_rad, max_group)
    if len(as_given) <= 1:
        return as_given
    spatial = greedy_groups(camera_order(axis), axis, spread_rad, max_group)
    return as_given if len(as_given) <= 1.5 * len(spatial) else spatial
