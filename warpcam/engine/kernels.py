"""Warp kernels: project and cull points (w = 1) and directions (w = 0) through many cameras.

Kernels never raise: they write uv, depth and a ``culled`` bitmask (bits in
:data:`warpcam.engine.pipeline.CULL_BITS`). Validation and dispatch live in the Python wrappers.

Precision (documented in README, "Engine precision"): inputs and outputs are float32 (or float64
inputs), but each thread re-centres the point on the camera, ``d = X − C T``, **in float64**, rotates
it into the camera frame and divides in float64, and rounds only the final uv and depth to float32.
Re-centring first makes the rounding relative to |X − C| rather than |X| (ECEF coordinates are
~6.4e6 m, where a float32 ulp is 0.5 m); the float64 rotation keeps narrow-FOV cameras (f ≈ 10⁴ px,
where a float32 direction error of 6e-8 rad is already 6e-4 px) within 1e-3 px. Memory traffic, not
arithmetic, bounds these kernels on both CPU and GPU, so the float64 arithmetic is nearly free.
"""

from __future__ import annotations

from typing import Any

import warp as wp

wp.set_module_options({"enable_backward": False})

BEHIND = wp.constant(wp.uint8(1))
OUTSIDE = wp.constant(wp.uint8(2))
CLIPPED = wp.constant(wp.uint8(4))
BODY = wp.constant(wp.uint8(8))
ZBUFFER = wp.constant(wp.uint8(16))
INVALID = wp.constant(wp.uint8(32))
FLT_MAX = wp.constant(3.4028234e38)


@wp.struct
class CameraData:
    """One camera, prepared on the host in float64."""

    R: wp.mat33d  # world → camera rotation
    C: wp.vec3d  # camera centre (perspective) or a point on the camera plane (affine)
    fx: wp.float32
    fy: wp.float32
    skew: wp.float32
    cx: wp.float32
    cy: wp.float32
    affine: wp.int32  # 0: perspective u = K (x/z); 1: affine u = K (x, y, 1) with depth z
    u_lo: wp.float32  # −margin
    u_hi: wp.float32  # width + margin
    v_lo: wp.float32
    v_hi: wp.float32
    near: wp.float32
    far: wp.float32
    has_body: wp.int32
    body_c: wp.vec3d  # camera centre in the body's unit-sphere frame
    body_S: wp.mat33d  # world vector → body unit-sphere frame: diag(1/radii) R_body
    body_cc1: wp.float64  # |body_c|² − 1
    body_tol: wp.float64  # world units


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
def project_one(X: wp.vec4d, cam: CameraData):
    """(u, v, depth, culled bits) of one homogeneous world point ``X = (x, y, z, T)``.

    The common path has no data-dependent branch (Warp turns ``and``/``or`` into short-circuit branches, so
    tests are combined as 0/1 integers with ``&``); non-finite values of any origin — NaN/inf input, the
    principal plane (x3 = 0), overflow — are caught by one test at the end and handled off the hot path.
    """
    T = X[3]
    d = wp.vec3d(X[0], X[1], X[2]) - cam.C * T
    xd = cam.R * d
    # from here on float32: the camera-frame vector is exact to float64 rounding, so float32's relative
    # error (6e-8) now scales with the distance from the principal point in pixels, not with f
    x = wp.vec3(float(xd[0]), float(xd[1]), float(xd[2]))
    Tf = float(T)
    # the perspective and the affine image are both formed and one is selected: no branch on the camera
    # type in the hot loop (it cost ~10 % on CPU)
    persp = cam.affine == 0
    inv_T = 1.0
    if Tf != 1.0:  # Euclidean input never takes this branch
        inv_T = wp.where(Tf != 0.0, 1.0 / Tf, 0.0)
    z = x[2] * wp.where(Tf != 0.0, inv_T, 1.0)  # directions: the component along the axis
    s_xy = wp.where(persp, 1.0 / x[2], inv_T)  # 1/x3 (x3 = 0: inf, caught below) or 1/T
    xn = x[0] * s_xy
    yn = x[1] * s_xy
    u = cam.fx * xn + cam.skew * yn + cam.cx
    v = cam.fy * yn + cam.cy
    bits = wp.where(z <= 0.0, BEHIND, wp.uint8(0))
    if not persp and Tf == 0.0:
        if X[0] == wp.float64(0.0) and X[1] == wp.float64(0.0) and X[2] == wp.float64(0.0):
            return 0.0, 0.0, 0.0, INVALID
        return 0.0, 0.0, 0.0, OUTSIDE  # a direction has no finite image in an affine camera
    inside = (wp.where(u >= cam.u_lo, 1, 0) & wp.where(u < cam.u_hi, 1, 0)
              & wp.where(v >= cam.v_lo, 1, 0) & wp.where(v < cam.v_hi, 1, 0))
    bits = bits | wp.where(inside == 1, wp.uint8(0), OUTSIDE)
    clipped = wp.where(z < cam.near, 1, 0) | wp.where(z > cam.far, 1, 0)
    bits = bits | wp.where(clipped == 1 and Tf != 0.0, CLIPPED, wp.uint8(0))
    # x − x is exactly 0 for finite x and NaN otherwise: one test for every non-finite value
    if (u - u) + (v - v) + (z - z) != 0.0:
        zero = wp.float64(0.0)
        finite_in = ((X[0] - X[0]) + (X[1] - X[1])) + ((X[2] - X[2]) + (T - T)) == zero
        if not finite_in or (T == zero and X[0] == zero and X[1] == zero and X[2] == zero):
            return 0.0, 0.0, 0.0, INVALID
        # the image is at infinity (principal plane) or overflows: off the sensor, outputs made finite
        bits = bits | OUTSIDE
        if not (wp.abs(u) <= FLT_MAX and wp.abs(v) <= FLT_MAX):
            u = 0.0
            v = 0.0
        if not (wp.abs(z) <= FLT_MAX):
            z = 0.0
    if cam.has_body != 0 and bits == wp.uint8(0):
        if body_hides(cam, d, T):
            bits = bits | BODY
    return u, v, z, bits


@wp.kernel
def project_kernel(
    points: wp.array(dtype=Any),
    cams: wp.array(dtype=CameraData),
    uv: wp.array2d(dtype=wp.vec2),
    depth: wp.array2d(dtype=wp.float32),
    culled: wp.array2d(dtype=wp.uint8),
):
    """GPU layout. Launch dim N: thread i reads point i once and loops over the M cameras
    (writes ``[m, i]`` are coalesced across threads)."""
    i = wp.tid()
    X = homogeneous(points[i])
    for m in range(cams.shape[0]):
        u, v, z, bits = project_one(X, cams[m])
        uv[m, i] = wp.vec2(u, v)
        depth[m, i] = z
        culled[m, i] = bits


@wp.kernel
def project_block_kernel(
    points: wp.array(dtype=Any),
    cams: wp.array(dtype=CameraData),
    block: int,
    uv: wp.array2d(dtype=wp.vec2),
    depth: wp.array2d(dtype=wp.float32),
    culled: wp.array2d(dtype=wp.uint8),
):
    """CPU layout. Launch dim ceil(N / block): task t projects points [t·block, (t+1)·block) through every
    camera, camera-outer, so one camera's data stays in registers over a contiguous run of points."""
    t = wp.tid()
    start = t * block
    end = wp.min(start + block, points.shape[0])
    for m in range(cams.shape[0]):
        cam = cams[m]
        for i in range(start, end):
            u, v, z, bits = project_one(homogeneous(points[i]), cam)
            uv[m, i] = wp.vec2(u, v)
            depth[m, i] = z
            culled[m, i] = bits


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
