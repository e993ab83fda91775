"""Warp kernels: project and cull points (w = 1) and directions (w = 0) through many cameras.

Kernels never raise: they write uv, depth and a ``culled`` bitmask (bits :data:`CULL_BITS`). Validation and
dispatch live in the Python wrappers (:mod:`warpcam.engine.pipeline`, :mod:`warpcam.engine.launch`).

Precision (documented in README, "Engine precision"): inputs and outputs are float32 (or float64
inputs), but each thread re-centres the point on the camera, ``d = X − C T``, **in float64** and rotates
it into the camera frame in float64; the camera-frame vector is then rounded to float32, and the division
and the pixel mapping run in float32. Re-centring first makes the rounding relative to |X − C| rather than
|X| (ECEF coordinates are ~6.4e6 m, where a float32 ulp is 0.5 m); the float64 rotation keeps narrow-FOV
cameras (f ≈ 10⁴ px, where a float32 direction error of 6e-8 rad is already 6e-4 px) within 1e-3 px.
Memory traffic, not arithmetic, bounds these kernels on both CPU and GPU, so the float64 arithmetic is
nearly free.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import warp as wp

from .cameras import ROW, ROW32, TABLE_CAMERAS, TABLE_FIELDS, TABLE_FIELDS32, TABLE_FIELDS_NO_BODY, CameraData
from .device import cpu_module_options

wp.set_module_options(cpu_module_options())

#: Meaning of the bits of ``Projection.culled`` (a point is visible exactly when ``culled == 0``).
CULL_BITS = {
    "behind": 1,  # depth ≤ 0: behind the camera or on its principal plane (depth_from_P's sign)
    "outside": 2,  # outside the sensor (+ margin), or its image is at infinity
    "clipped": 4,  # depth outside [near, far] (points only; directions are never clipped)
    "body": 8,  # the line of sight enters the occluding body first (stars: the ray meets the body)
    "zbuffer": 16,  # another point is nearer in the same pixel (or as near with a lower index)
    "invalid": 32,  # NaN/inf coordinates or the all-zero homogeneous vector
}
BEHIND = wp.constant(wp.uint8(CULL_BITS["behind"]))
OUTSIDE = wp.constant(wp.uint8(CULL_BITS["outside"]))
CLIPPED = wp.constant(wp.uint8(CULL_BITS["clipped"]))
BODY = wp.constant(wp.uint8(CULL_BITS["body"]))
ZBUFFER = wp.constant(wp.uint8(CULL_BITS["zbuffer"]))
INVALID = wp.constant(wp.uint8(CULL_BITS["invalid"]))
FLT_MAX = wp.constant(3.4028234e38)


@wp.func
def homogeneous(p: wp.vec3) -> wp.vec4d:
    return wp.vec4d(wp.float64(p[0]), wp.float64(p[1]), wp.float64(p[2]), wp.float64(1.0))


@wp.func
def homogeneous(p: wp.vec3d) -> wp.vec4d:  # noqa: F811 (Warp overloads by argument type)
    return wp.vec4d(p[0], p[1], p[2], wp.float64(1.0))


@wp.func
def homogeneous(p: wp.vec4) -> wp.vec4d:  # noqa: F811
    return wp.vec4d(wp.float64(p[0]), wp.float64(p[1]), wp.float64(p[2]), wp.float64(p[3]))


@wp.func
def homogeneous(p: wp.vec4d) -> wp.vec4d:  # noqa: F811
    return p


@wp.func
def body_hides(cam: CameraData, d: wp.vec3d, T: wp.float64) -> wp.bool:
    """Does the segment from the camera to the point (T ≠ 0), or the ray along d (T = 0), enter the body
    before its end? Solved in the body's unit-sphere frame: |c + s e|² = 1 with e = S d / T."""
    if cam.body_cc1 <= wp.float64(0.0):
        return True  # the camera is inside the body
    e = cam.body_S * d
    if T != wp.float64(0.0):
        e = e / T
    a = wp.dot(e, e)
    b = wp.dot(cam.body_c, e)
    disc = b * b - a * cam.body_cc1
    if disc <= wp.float64(0.0) or b >= wp.float64(0.0):
        return False  # the line misses the body, or runs away from it
    if T == wp.float64(0.0):
        return True
    s_enter = cam.body_cc1 / (-b + wp.sqrt(disc))  # cancellation-free form of the entry root
    # blocked when the segment is inside the body for more than body_tol (world units) before X
    return (wp.float64(1.0) - s_enter) * wp.length(d) / wp.abs(T) > cam.body_tol


@wp.func
def flag(c: wp.bool) -> wp.int32:
    """0/1 from a comparison: combining tests with ``&``/``|`` on these keeps the code branch-free (Warp turns
    ``and``/``or`` into short-circuit branches, which stop the CPU compiler from vectorising the loop)."""
    return wp.where(c, 1, 0)


@wp.func
def project_one(X: wp.vec4d, cam: CameraData):
    """(u, v, depth, culled bits) of one homogeneous world point ``X = (x, y, z, T)``, without the body test
    (:func:`body_bits`).

    Branch-free: every case (perspective or affine, point or direction, the principal plane, NaN/inf input,
    overflow) is computed and selected with ``wp.where``, so a CPU loop over points vectorises (AVX2/AVX-512)
    and a GPU warp never diverges. Non-finite values of any origin are caught by one test: ``x − x`` is
    exactly 0 for finite x and NaN otherwise.
    """
    T = X[3]
    d = wp.vec3d(X[0], X[1], X[2]) - cam.C * T
    xd = cam.R * d
    # from here on float32: the camera-frame vector is exact to float64 rounding, so float32's relative
    # error (6e-8) now scales with the distance from the principal point in pixels, not with f
    x = wp.vec3(float(xd[0]), float(xd[1]), float(xd[2]))
    Tf = float(T)
    persp = flag(cam.affine == 0)
    is_dir = flag(T == wp.float64(0.0))  # in float64: a w below float32's range is a point beyond it, not a direction
    inv_T = wp.where(is_dir == 1, 1.0, 1.0 / Tf)  # Euclidean input (T = 1) folds this away
    z = x[2] * inv_T  # depth; for directions the component along the axis
    s_xy = wp.where(persp == 1, 1.0 / x[2], inv_T)  # 1/x3 (x3 = 0: inf, caught below) or 1/T
    xn = x[0] * s_xy
    yn = x[1] * s_xy
    u = cam.fx * xn + cam.skew * yn + cam.cx
    v = cam.fy * yn + cam.cy
    inside = flag(u >= cam.u_lo) & flag(u < cam.u_hi) & flag(v >= cam.v_lo) & flag(v < cam.v_hi)
    clipped = (flag(z < cam.near) | flag(z > cam.far)) & (1 - is_dir)
    bits = (wp.where(z <= 0.0, BEHIND, wp.uint8(0)) | wp.where(inside == 1, wp.uint8(0), OUTSIDE)
            | wp.where(clipped == 1, CLIPPED, wp.uint8(0)))
    # an image at infinity (principal plane) or an overflow: off the sensor, outputs made finite
    uv_finite = flag((u - u) + (v - v) == 0.0)
    z_finite = flag(z - z == 0.0)
    bits = wp.where((uv_finite & z_finite) == 1, bits, bits | OUTSIDE)
    u = wp.where(uv_finite == 1, u, 0.0)
    v = wp.where(uv_finite == 1, v, 0.0)
    z = wp.where(z_finite == 1, z, 0.0)
    # a direction has no finite image in an affine camera
    affine_dir = (1 - persp) & is_dir
    # NaN/inf input, or the all-zero homogeneous vector
    zero = wp.float64(0.0)
    finite_in = flag(((X[0] - X[0]) + (X[1] - X[1])) + ((X[2] - X[2]) + (T - T)) == zero)
    null = is_dir & flag(X[0] == zero) & flag(X[1] == zero) & flag(X[2] == zero)
    invalid = (1 - finite_in) | null
    blank = affine_dir | invalid
    bits = wp.where(invalid == 1, INVALID, wp.where(affine_dir == 1, OUTSIDE, bits))
    return wp.where(blank == 1, 0.0, u), wp.where(blank == 1, 0.0, v), wp.where(blank == 1, 0.0, z), bits


@wp.func
def body_bits(X: wp.vec4d, cam: CameraData, bits: wp.uint8) -> wp.uint8:
    """``bits`` with BODY added when the camera has a body and the (otherwise visible) point is behind it."""
    if cam.has_body != 0 and bits == wp.uint8(0):
        T = X[3]
        if body_hides(cam, wp.vec3d(X[0], X[1], X[2]) - cam.C * T, T):
            return BODY
    return bits


@wp.kernel(grid_stride=False)
def project_camera_kernel(
    points: wp.array(dtype=Any),
    cam: CameraData,
    uv: wp.array2d(dtype=wp.vec2),
    depth: wp.array2d(dtype=wp.float32),
    culled: wp.array2d(dtype=wp.uint8),
):
    """GPU layout for one camera, passed by value: its fields are read from the constant bank, so the kernel
    needs few registers (32 on sm_90; the table kernels need 56, or 66 with the body test), runs at full
    occupancy and keeps enough loads in flight to stream at memory speed. Launch dim N; outputs (1, N), row 0
    (the call's own (M, N) arrays, no per-call Warp slice: on the H100 as fast as 1-D outputs, 0.092 against
    0.091 ms at 10⁷ points)."""
    i = wp.tid()
    X = homogeneous(points[i])
    u, v, z, bits = project_one(X, cam)
    uv[0, i] = wp.vec2(u, v)
    depth[0, i] = z
    culled[0, i] = body_bits(X, cam, bits)  # (camera fields are kernel parameters: no aliasing with the stores)


@wp.func
def vec3d_at(tab: Any, m: int, col: int) -> wp.vec3d:
    """The vec3d at columns [col, col + 3) of row m of a camera tile."""
    return wp.vec3d(tab[m, col], tab[m, col + 1], tab[m, col + 2])


@wp.func
def mat33d_at(tab: Any, m: int, col: int) -> wp.mat33d:
    """The row-major mat33d at columns [col, col + 9) of row m of a camera tile."""
    return wp.mat33d(tab[m, col], tab[m, col + 1], tab[m, col + 2], tab[m, col + 3], tab[m, col + 4],
                     tab[m, col + 5], tab[m, col + 6], tab[m, col + 7], tab[m, col + 8])


@wp.func
def camera_from_row(tab: Any, tab32: Any, m: int) -> CameraData:
    """Camera m of the shared-memory tiles of :func:`warpcam.engine.cameras.camera_rows` (``tab``: float64 fields at
    columns :data:`~warpcam.engine.cameras.ROW`, ``tab32``: float32 fields at
    :data:`~warpcam.engine.cameras.ROW32`; no value is converted between precisions), without its body fields
    (:func:`body_from_row` reads those only where needed: fewer registers)."""
    cam = CameraData()
    cam.R = mat33d_at(tab, m, wp.static(ROW.R))
    cam.C = vec3d_at(tab, m, wp.static(ROW.C))
    cam.fx = tab32[m, wp.static(ROW32.fx)]
    cam.fy = tab32[m, wp.static(ROW32.fy)]
    cam.skew = tab32[m, wp.static(ROW32.skew)]
    cam.cx = tab32[m, wp.static(ROW32.cx)]
    cam.cy = tab32[m, wp.static(ROW32.cy)]
    cam.affine = wp.where(tab32[m, wp.static(ROW32.affine)] != 0.0, 1, 0)
    cam.u_lo = tab32[m, wp.static(ROW32.u_lo)]
    cam.u_hi = tab32[m, wp.static(ROW32.u_hi)]
    cam.v_lo = tab32[m, wp.static(ROW32.v_lo)]
    cam.v_hi = tab32[m, wp.static(ROW32.v_hi)]
    cam.near = tab32[m, wp.static(ROW32.near)]
    cam.far = tab32[m, wp.static(ROW32.far)]
    return cam


@wp.func
def body_from_row(cam: CameraData, tab: Any, m: int) -> CameraData:
    """``cam`` with the body fields of row m (``has_body`` set: this is read only for a camera with a body)."""
    out = cam
    out.has_body = 1
    out.body_c = vec3d_at(tab, m, wp.static(ROW.body_c))
    out.body_S = mat33d_at(tab, m, wp.static(ROW.body_S))
    out.body_cc1 = tab[m, wp.static(ROW.body_cc1)]
    out.body_tol = tab[m, wp.static(ROW.body_tol)]
    return out


@wp.func
def no_body_bits(X: wp.vec4d, cam: CameraData, tab: Any, tab32: Any, m: int, bits: wp.uint8) -> wp.uint8:
    """The body step of a table kernel without a body: nothing (no body fields are read or staged)."""
    return bits


@wp.func
def row_body_bits(X: wp.vec4d, cam: CameraData, tab: Any, tab32: Any, m: int, bits: wp.uint8) -> wp.uint8:
    """The body step of a table kernel with a body: :func:`body_bits` with row m's body fields, read only for
    a camera that has a body and a point still visible."""
    if tab32[m, wp.static(ROW32.has_body)] != 0.0 and bits == wp.uint8(0):
        return body_bits(X, body_from_row(cam, tab, m), bits)
    return bits


def _make_project_table_kernel(fields: int, body_step, name: str, per_thread: int):
    """A table kernel staging ``fields`` float64 columns per camera (and the TABLE_FIELDS32 float32 ones),
    applying ``body_step`` (:func:`no_body_bits` or :func:`row_body_bits`: only the captured step is
    code-generated, so the no-body kernel carries none of the body test's registers) and projecting
    ``per_thread`` (1 or 2) points a thread."""

    @wp.kernel(name=f"{name}_x{per_thread}")  # one name per closure (Warp keys kernels by name)
    def project_table_kernel(
        points: wp.array(dtype=Any),
        rows: wp.array2d(dtype=wp.float64),
        rows32: wp.array2d(dtype=wp.float32),
        n: int,
        uv: wp.array2d(dtype=wp.vec2),
        depth: wp.array2d(dtype=wp.float32),
        culled: wp.array2d(dtype=wp.uint8),
    ):
        """GPU layout for up to :data:`TABLE_CAMERAS` cameras in one tiled launch (``wp.launch_tiled``, dim
        ceil(N / (block · per_thread))): each block stages the camera rows in shared memory, then thread i reads
        its point(s) once — i, and with two a thread also i + block — and loops over the cameras, writing
        ``[m, i]`` (coalesced across threads); two points a thread read each camera's fields from shared memory
        once for both.

        Shared memory is a different address space from the outputs, so the compiler may load camera fields
        whenever it likes: the loop needs neither a register per camera field nor a reload after every store
        (with the table in global memory the 64-camera kernel ran at 48 % of the H100's copy bandwidth; staged
        in shared memory, at 80 %). The float32 fields are staged as float32: read from float64 columns, each
        camera and point cost 12 float64 → float32 conversions, a slow instruction on these GPUs (3.49 against
        3.05 ms at 256 threads a block; with two points a thread 2.97 ms, 94 % of the H100's copy). Without the
        body test the float64 tile holds only R and C (12 columns)."""
        blk, lane = wp.tid()
        tab = wp.tile_load(rows, shape=(TABLE_CAMERAS, wp.static(fields)), storage="shared")
        tab32 = wp.tile_load(rows32, shape=(TABLE_CAMERAS, TABLE_FIELDS32), storage="shared")
        i = blk * wp.static(per_thread) * wp.block_dim() + lane
        if i >= n:
            return
        X = homogeneous(points[i])
        if wp.static(per_thread == 2):  # the thread's second point, i + block
            i1 = i + wp.block_dim()
            has1 = i1 < n
            X1 = homogeneous(points[wp.where(has1, i1, i)])
        for m in range(rows.shape[0]):
            cam = camera_from_row(tab, tab32, m)
            u, v, z, bits = project_one(X, cam)
            bits = body_step(X, cam, tab, tab32, m, bits)
            uv[m, i] = wp.vec2(u, v)
            depth[m, i] = z
            culled[m, i] = bits
            if wp.static(per_thread == 2):  # the same camera fields for the second point
                u1, v1, z1, bits1 = project_one(X1, cam)
                bits1 = body_step(X1, cam, tab, tab32, m, bits1)
                if has1:
                    uv[m, i1] = wp.vec2(u1, v1)
                    depth[m, i1] = z1
                    culled[m, i1] = bits1

    return project_table_kernel


def _table_kernel(with_body: bool, per_thread: int):
    if with_body:
        return _make_project_table_kernel(TABLE_FIELDS, row_body_bits, "project_table_body_kernel", per_thread)
    return _make_project_table_kernel(TABLE_FIELDS_NO_BODY, no_body_bits, "project_table_kernel", per_thread)


#: GPU kernels for M cameras, by (has a body, points a thread)
project_table_kernels = {(body, per): _table_kernel(body, per) for body in (False, True) for per in (1, 2)}


@wp.func
def point_row(points: Any, j: int, width: int) -> wp.vec4d:
    """Point ``j`` of a flat C-contiguous (·, width) array as a homogeneous float64 vector (w = 1 for width 3).
    Called with a literal ``width``, so the test folds away."""
    X = wp.vec4d(wp.float64(points[width * j]), wp.float64(points[width * j + 1]), wp.float64(points[width * j + 2]),
                 wp.float64(1.0))
    if width == 4:
        X[3] = wp.float64(points[width * j + 3])
    return X


@wp.func
def project_run(points: Any, width: int, k: int, cam: CameraData, uv: Any, depth: Any, culled: Any):
    """Points j < k of a flat C-contiguous (·, width) array through ``cam`` into flat outputs (``uv`` 2k float32,
    ``depth`` k float32, ``culled`` k uint8): the branch-free loop of :func:`project_one`, which vectorises, then
    the body test (a square root and branches) in its own scalar pass when the camera has one. Called with a
    literal ``width`` (see :func:`point_row`)."""
    j = wp.int32(0)
    while j < k:
        u, v, z, bits = project_one(point_row(points, j, width), cam)
        uv[2 * j] = u
        uv[2 * j + 1] = v
        depth[j] = z
        culled[j] = bits
        j += 1
    if cam.has_body != 0:
        j = wp.int32(0)
        while j < k:
            culled[j] = body_bits(point_row(points, j, width), cam, culled[j])
            j += 1


@wp.func
def visible_positions(culled: Any, k: int, idx: Any) -> int:
    """The positions j < k with ``culled[j] == 0``, in order, into ``idx``; returns how many (branch-free: every
    j is written, the count advances when visible)."""
    q = wp.int32(0)
    j = wp.int32(0)
    while j < k:
        idx[q] = j
        q += wp.where(culled[j] == wp.uint8(0), 1, 0)
        j += 1
    return q


@wp.func
def write_visible(idx: Any, q: int, m: int, first: wp.int64, uv: Any, depth: Any, cam_i: Any, pt_i: Any,
                  out_uv: Any, out_depth: Any):
    """Rows r < q of a compact result from a block's scratch: camera ``m``, point ``first + idx[r]``, its uv and
    depth (no branch)."""
    r = wp.int32(0)
    while r < q:
        j = idx[r]
        cam_i[r] = m
        pt_i[r] = first + wp.int64(j)
        out_uv[2 * r] = uv[2 * j]
        out_uv[2 * r + 1] = uv[2 * j + 1]
        out_depth[r] = depth[j]
        r += 1


@wp.func
def point_w(p: wp.vec3) -> wp.float32:
    return 1.0


@wp.func
def point_w(p: wp.vec3d) -> wp.float32:  # noqa: F811
    return 1.0


@wp.func
def point_w(p: wp.vec4) -> wp.float32:  # noqa: F811
    return p[3]


@wp.func
def point_w(p: wp.vec4d) -> wp.float32:  # noqa: F811
    return wp.float32(p[3])


def _make_compact_block_kernel(width: int, dtype, write: bool):
    """The CPU kernels of compaction without the dense result, for points of ``width`` and ``dtype``.

    Launch dim = the blocks [b0, b0 + dim) of ``block`` points (one CPU launch runs its tasks in order on one
    thread, so each launch owns one ``scratch`` region of ``block`` uv/depth/culled values). Task t projects its
    block through every camera (camera-outer) with the vectorised loop of the dense block kernel
    (:mod:`warpcam.engine.blocks`) and — ``write`` False — stores the number of visible points of camera m at
    ``counts[m·nb + b]`` (counted in the loop, or, for a camera with a body, from the scratch after the body pass),
    or — ``write`` True — projects into the scratch and writes them, in point order, from ``offsets[m·nb + b]`` on
    (``offsets``: the exclusive scan of the counts, camera-major: the order of ``np.nonzero``)."""

    itemsize = wp.types.type_size_in_bytes(dtype)

    @wp.kernel(name=f"compact_block_kernel_{width}_{wp.types.type_repr(dtype)}_{int(write)}")
    def compact_block_kernel(
        points_ptr: wp.uint64,
        count: int,
        cams: wp.array(dtype=CameraData),
        block: int,
        b0: int,
        nb: int,
        scratch_uv: wp.uint64,
        scratch_depth: wp.uint64,
        scratch_culled: wp.uint64,
        scratch_index: wp.uint64,
        counts_ptr: wp.uint64,
        point_base: wp.int64,
        cam_ptr: wp.uint64,
        index_ptr: wp.uint64,
        uv_ptr: wp.uint64,
        depth_ptr: wp.uint64,
    ):
        t = wp.tid()
        b = b0 + t
        start = b * block
        end = wp.min(start + block, count)
        if start < 0:
            return  # never taken (non-negative indices for the vectoriser)
        k = end - start
        points = wp.array(ptr=points_ptr + wp.uint64(start) * wp.uint64(wp.static(width * itemsize)),
                          shape=(k * width,), dtype=dtype)
        uv = wp.array(ptr=scratch_uv, shape=(2 * block,), dtype=wp.float32)
        depth = wp.array(ptr=scratch_depth, shape=(block,), dtype=wp.float32)
        culled = wp.array(ptr=scratch_culled, shape=(block,), dtype=wp.uint8)
        idx = wp.array(ptr=scratch_index, shape=(block,), dtype=wp.int32)
        counts = wp.array(ptr=counts_ptr, shape=(cams.shape[0] * nb,), dtype=wp.int64)
        for m in range(cams.shape[0]):
            cam = cams[m]
            slot = m * nb + b
            if wp.static(not write):
                if cam.has_body == 0:  # count without storing (a vectorised reduction; nothing else to keep)
                    c = wp.int32(0)
                    j = wp.int32(0)
                    while j < k:
                        _u, _v, _z, bits = project_one(point_row(points, j, wp.static(width)), cam)
                        c += wp.where(bits == wp.uint8(0), 1, 0)
                        j += 1
                    counts[slot] = wp.int64(c)
                    continue
            project_run(points, wp.static(width), k, cam, uv, depth, culled)
            if wp.static(not write):
                c = wp.int32(0)
                j = wp.int32(0)
                while j < k:
                    c += wp.where(culled[j] == wp.uint8(0), 1, 0)
                    j += 1
                counts[slot] = wp.int64(c)
            else:
                o = wp.uint64(counts[slot])  # this block's first output row (64-bit pointer offsets)
                # the visible positions first, then the outputs from them: both loops vectorise, where one loop
                # with a branch did not
                q = visible_positions(culled, k, idx)
                write_visible(idx, q, m, point_base + wp.int64(start), uv, depth,
                              wp.array(ptr=cam_ptr + o * wp.uint64(4), shape=(k,), dtype=wp.int32),
                              wp.array(ptr=index_ptr + o * wp.uint64(8), shape=(k,), dtype=wp.int64),
                              wp.array(ptr=uv_ptr + o * wp.uint64(8), shape=(2 * k,), dtype=wp.float32),
                              wp.array(ptr=depth_ptr + o * wp.uint64(4), shape=(k,), dtype=wp.float32))

    return compact_block_kernel


#: CPU kernels of compaction without the dense result, by (point width, dtype, write pass)
compact_block_kernels = {(w, np.dtype(t), write): _make_compact_block_kernel(w, wt, write)
                         for w in (3, 4) for t, wt in ((np.float32, wp.float32), (np.float64, wp.float64))
                         for write in (False, True)}
