# ruff: noqa: B023, F821, N812  (closures over loop variables are called inside their own iteration)
"""GPU experiment (device call, not part of the package): time variants of the projection kernel's memory layout
and work per thread, with the copy bandwidth, register counts and correctness against the shipped kernel.

    python benchmarks/gpu_variants.py --out $OUT [--n 10000000] [--cams 64]

Variants (all project + cull with the engine's own ``project_one``; runs 1 and 2 of
benchmarks/results/NVIDIA_H100_80GB_HBM3/variants_run*.txt had a few more, since dropped):
  base, base_bd128  the camera table in global memory (56 registers), 256 / 128 threads per block
  lean          the first GPU kernel's order (body test after the stores: 80 registers)
  lean_r64      base capped at 64 registers
  x2            two points per thread (t, t + n/2)
  vec16         four consecutive points per thread through 16-byte loads and stores (native snippets)
  floor1/16     trivial math with the base / vec16 memory traffic: what the access pattern alone allows
  cam_*         one camera by value: block sizes, float32-only math, no culling, 2 points per thread,
                persistent grids (M = 1 only)
  cam_x4_*      one camera by value, four points per thread (t + k n/4), all four loads before the first projection
  cam_vec16_*   one camera by value, four consecutive points per thread through 16-byte loads and stores
  table64_bd*   the table kernel as of 2026-12-15: every camera field staged as float64, the float32 ones converted
                in the camera loop
  table_bd*     the camera table staged in shared memory (the engine's M-camera kernel: float64 R, C and float32
                fields in two tiles), block sizes
  table_x2_bd*  the same with two points per thread (each camera's shared-memory reads serve two projections)
  shipped_*     exactly what wc.project launches
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import warp as wp
from run import cuda_median_time

import warpcam as wc
from warpcam.engine import kernels as K
from warpcam.engine.cameras import CAMERA_DTYPE
from warpcam.engine.kernels import CameraData, body_bits, flag, homogeneous, project_one

wp.set_module_options({"enable_backward": False})


@wp.func_native("""
const float4 r = __ldg(reinterpret_cast<const float4*>(ptr) + i);
return wp::vec_t<4, float>(r.x, r.y, r.z, r.w);
""")
def load4(ptr: wp.uint64, i: int) -> wp.vec4: ...


@wp.func_native("""
reinterpret_cast<float4*>(ptr)[i] = make_float4(v[0], v[1], v[2], v[3]);
""")
def store4(ptr: wp.uint64, i: int, v: wp.vec4): ...


@wp.func_native("""
reinterpret_cast<unsigned int*>(ptr)[i] = v;
""")
def store_u32(ptr: wp.uint64, i: int, v: wp.uint32): ...


@wp.func
def four_points(pts: wp.uint64, t: int):
    """Points 4t … 4t + 3 of a flat (N, 3) float32 array through three 16-byte loads, as homogeneous float64."""
    a = load4(pts, 3 * t)
    b = load4(pts, 3 * t + 1)
    c = load4(pts, 3 * t + 2)
    one = wp.float64(1.0)
    X0 = wp.vec4d(wp.float64(a[0]), wp.float64(a[1]), wp.float64(a[2]), one)
    X1 = wp.vec4d(wp.float64(a[3]), wp.float64(b[0]), wp.float64(b[1]), one)
    X2 = wp.vec4d(wp.float64(b[2]), wp.float64(b[3]), wp.float64(c[0]), one)
    X3 = wp.vec4d(wp.float64(c[1]), wp.float64(c[2]), wp.float64(c[3]), one)
    return X0, X1, X2, X3


@wp.func
def pack4(b0: wp.uint8, b1: wp.uint8, b2: wp.uint8, b3: wp.uint8) -> wp.uint32:
    """Four culled bytes as one little-endian 32-bit word."""
    return (wp.uint32(b0) | (wp.uint32(b1) << wp.uint32(8)) | (wp.uint32(b2) << wp.uint32(16))
            | (wp.uint32(b3) << wp.uint32(24)))


@wp.func
def project_one_f32(X: wp.vec3, cam: CameraData):
    """Float32-only math (NOT the engine's precision: for measuring what float64 costs)."""
    d = X - wp.vec3(float(cam.C[0]), float(cam.C[1]), float(cam.C[2]))
    R = cam.R
    x = wp.vec3(float(R[0, 0]) * d[0] + float(R[0, 1]) * d[1] + float(R[0, 2]) * d[2],
                float(R[1, 0]) * d[0] + float(R[1, 1]) * d[1] + float(R[1, 2]) * d[2],
                float(R[2, 0]) * d[0] + float(R[2, 1]) * d[1] + float(R[2, 2]) * d[2])
    iz = 1.0 / x[2]
    u = cam.fx * x[0] * iz + cam.skew * x[1] * iz + cam.cx
    v = cam.fy * x[1] * iz + cam.cy
    inside = flag(u >= cam.u_lo) & flag(u < cam.u_hi) & flag(v >= cam.v_lo) & flag(v < cam.v_hi)
    bits = wp.where(x[2] <= 0.0, wp.uint8(1), wp.uint8(0)) | wp.where(inside == 1, wp.uint8(0), wp.uint8(2))
    return u, v, x[2], bits


@wp.kernel(grid_stride=False)
def f32_cam_kernel(points: wp.array(dtype=wp.vec3), cam: CameraData, uv: wp.array(dtype=wp.vec2),
                   depth: wp.array(dtype=wp.float32), culled: wp.array(dtype=wp.uint8)):
    i = wp.tid()
    u, v, z, bits = project_one_f32(points[i], cam)
    uv[i] = wp.vec2(u, v)
    depth[i] = z
    culled[i] = bits


@wp.kernel(grid_stride=False)
def nocull_cam_kernel(points: wp.array(dtype=Any), cam: CameraData, uv: wp.array(dtype=wp.vec2),
                      depth: wp.array(dtype=wp.float32), culled: wp.array(dtype=wp.uint8)):
    """The engine's float64 projection, without the culling tests."""
    i = wp.tid()
    X = homogeneous(points[i])
    d = wp.vec3d(X[0], X[1], X[2]) - cam.C
    xd = cam.R * d
    x = wp.vec3(float(xd[0]), float(xd[1]), float(xd[2]))
    iz = 1.0 / x[2]
    uv[i] = wp.vec2(cam.fx * x[0] * iz + cam.skew * x[1] * iz + cam.cx, cam.fy * x[1] * iz + cam.cy)
    depth[i] = x[2]
    culled[i] = wp.uint8(0)


@wp.kernel(grid_stride=False)
def cam_x2_kernel(points: wp.array(dtype=Any), cam: CameraData, h: int, uv: wp.array(dtype=wp.vec2),
                  depth: wp.array(dtype=wp.float32), culled: wp.array(dtype=wp.uint8)):
    t = wp.tid()
    X0 = homogeneous(points[t])
    X1 = homogeneous(points[t + h])
    u0, v0, z0, b0 = project_one(X0, cam)
    u1, v1, z1, b1 = project_one(X1, cam)
    uv[t] = wp.vec2(u0, v0)
    depth[t] = z0
    culled[t] = body_bits(X0, cam, b0)
    uv[t + h] = wp.vec2(u1, v1)
    depth[t + h] = z1
    culled[t + h] = body_bits(X1, cam, b1)


@wp.kernel(grid_stride=False)
def cam_persist_kernel(points: wp.array(dtype=Any), cam: CameraData, n: int, stride: int, uv: wp.array(dtype=wp.vec2),
                       depth: wp.array(dtype=wp.float32), culled: wp.array(dtype=wp.uint8)):
    i = wp.tid()
    while i < n:
        X = homogeneous(points[i])
        u, v, z, bits = project_one(X, cam)
        uv[i] = wp.vec2(u, v)
        depth[i] = z
        culled[i] = body_bits(X, cam, bits)
        i += stride


def _global_table(maxreg: int | None):
    """The camera table in global memory, every field read before the first store (56 registers), with an
    optional register cap."""

    @wp.kernel(grid_stride=False, cuda_max_registers=maxreg, name=f"global_table_r{maxreg}_kernel")
    def global_table(points: wp.array(dtype=Any), cams: wp.array(dtype=CameraData), uv: wp.array2d(dtype=wp.vec2),
                     depth: wp.array2d(dtype=wp.float32), culled: wp.array2d(dtype=wp.uint8)):
        i = wp.tid()
        X = homogeneous(points[i])
        for m in range(cams.shape[0]):
            cam = cams[m]
            u, v, z, bits = project_one(X, cam)
            bits = body_bits(X, cam, bits)
            uv[m, i] = wp.vec2(u, v)
            depth[m, i] = z
            culled[m, i] = bits

    return global_table


global_table_kernel = _global_table(None)
lean_r64_kernel = _global_table(64)


@wp.kernel(grid_stride=False)
def lean_kernel(points: wp.array(dtype=Any), cams: wp.array(dtype=CameraData), uv: wp.array2d(dtype=wp.vec2),
                depth: wp.array2d(dtype=wp.float32), culled: wp.array2d(dtype=wp.uint8)):
    """The first GPU kernel's order: the body test after the stores pins the body fields (80 registers)."""
    i = wp.tid()
    X = homogeneous(points[i])
    for m in range(cams.shape[0]):
        cam = cams[m]
        u, v, z, bits = project_one(X, cam)
        uv[m, i] = wp.vec2(u, v)
        depth[m, i] = z
        culled[m, i] = body_bits(X, cam, bits)


@wp.kernel(grid_stride=False)
def onecam_kernel(points: wp.array(dtype=Any), cam: CameraData, uv: wp.array2d(dtype=wp.vec2),
                  depth: wp.array2d(dtype=wp.float32), culled: wp.array2d(dtype=wp.uint8)):
    """One camera passed by value: its fields sit in the constant bank, not in registers."""
    i = wp.tid()
    X = homogeneous(points[i])
    u, v, z, bits = project_one(X, cam)
    uv[0, i] = wp.vec2(u, v)
    depth[0, i] = z
    culled[0, i] = body_bits(X, cam, bits)


@wp.kernel(grid_stride=False)
def x2_kernel(points: wp.array(dtype=Any), cams: wp.array(dtype=CameraData), h: int, uv: wp.array2d(dtype=wp.vec2),
              depth: wp.array2d(dtype=wp.float32), culled: wp.array2d(dtype=wp.uint8)):
    t = wp.tid()
    X0 = homogeneous(points[t])
    X1 = homogeneous(points[t + h])
    for m in range(cams.shape[0]):
        cam = cams[m]
        u, v, z, b = project_one(X0, cam)
        u1, v1, z1, b1 = project_one(X1, cam)
        b = body_bits(X0, cam, b)
        b1 = body_bits(X1, cam, b1)
        uv[m, t] = wp.vec2(u, v)
        depth[m, t] = z
        culled[m, t] = b
        uv[m, t + h] = wp.vec2(u1, v1)
        depth[m, t + h] = z1
        culled[m, t + h] = b1


@wp.kernel(grid_stride=False)
def vec16_kernel(pts: wp.uint64, cams: wp.array(dtype=CameraData), q: int, uv: wp.uint64, depth: wp.uint64,
                 culled: wp.uint64):
    t = wp.tid()
    X0, X1, X2, X3 = four_points(pts, t)
    for m in range(cams.shape[0]):
        cam = cams[m]
        row = wp.uint64(m) * wp.uint64(q)
        u0, v0, z0, b0 = project_one(X0, cam)
        u1, v1, z1, b1 = project_one(X1, cam)
        u2, v2, z2, b2 = project_one(X2, cam)
        u3, v3, z3, b3 = project_one(X3, cam)
        b0 = body_bits(X0, cam, b0)
        b1 = body_bits(X1, cam, b1)
        b2 = body_bits(X2, cam, b2)
        b3 = body_bits(X3, cam, b3)
        store4(uv + row * wp.uint64(32), 2 * t, wp.vec4(u0, v0, u1, v1))
        store4(uv + row * wp.uint64(32), 2 * t + 1, wp.vec4(u2, v2, u3, v3))
        store4(depth + row * wp.uint64(16), t, wp.vec4(z0, z1, z2, z3))
        store_u32(culled + row * wp.uint64(4), t, pack4(b0, b1, b2, b3))


@wp.kernel(grid_stride=False)
def cam_vec16_kernel(pts: wp.uint64, cam: CameraData, uv: wp.uint64, depth: wp.uint64, culled: wp.uint64):
    """One camera by value, four consecutive points a thread through 16-byte loads and stores."""
    t = wp.tid()
    X0, X1, X2, X3 = four_points(pts, t)
    u0, v0, z0, b0 = project_one(X0, cam)
    u1, v1, z1, b1 = project_one(X1, cam)
    u2, v2, z2, b2 = project_one(X2, cam)
    u3, v3, z3, b3 = project_one(X3, cam)
    store4(uv, 2 * t, wp.vec4(u0, v0, u1, v1))
    store4(uv, 2 * t + 1, wp.vec4(u2, v2, u3, v3))
    store4(depth, t, wp.vec4(z0, z1, z2, z3))
    store_u32(culled, t, pack4(body_bits(X0, cam, b0), body_bits(X1, cam, b1), body_bits(X2, cam, b2),
                               body_bits(X3, cam, b3)))


@wp.kernel(grid_stride=False)
def cam_x4_kernel(points: wp.array(dtype=Any), cam: CameraData, q: int, uv: wp.array(dtype=wp.vec2),
                  depth: wp.array(dtype=wp.float32), culled: wp.array(dtype=wp.uint8)):
    """One camera by value, four points a thread (t + k q), every load issued before the first projection."""
    t = wp.tid()
    X0 = homogeneous(points[t])
    X1 = homogeneous(points[t + q])
    X2 = homogeneous(points[t + 2 * q])
    X3 = homogeneous(points[t + 3 * q])
    u, v, z, b = project_one(X0, cam)
    uv[t] = wp.vec2(u, v)
    depth[t] = z
    culled[t] = body_bits(X0, cam, b)
    u, v, z, b = project_one(X1, cam)
    uv[t + q] = wp.vec2(u, v)
    depth[t + q] = z
    culled[t + q] = body_bits(X1, cam, b)
    u, v, z, b = project_one(X2, cam)
    uv[t + 2 * q] = wp.vec2(u, v)
    depth[t + 2 * q] = z
    culled[t + 2 * q] = body_bits(X2, cam, b)
    u, v, z, b = project_one(X3, cam)
    uv[t + 3 * q] = wp.vec2(u, v)
    depth[t + 3 * q] = z
    culled[t + 3 * q] = body_bits(X3, cam, b)


@wp.kernel
def table64_kernel(points: wp.array(dtype=Any), rows: wp.array2d(dtype=wp.float64), n: int,
                   uv: wp.array2d(dtype=wp.vec2), depth: wp.array2d(dtype=wp.float32),
                   culled: wp.array2d(dtype=wp.uint8)):
    """The table kernel of 2026-12-15 (no body): every field staged as float64 (columns in CameraData's order),
    the float32 ones converted in the camera loop."""
    blk, lane = wp.tid()
    tab = wp.tile_load(rows, shape=(64, 24), storage="shared")
    i = blk * wp.block_dim() + lane
    if i >= n:
        return
    X = homogeneous(points[i])
    for m in range(rows.shape[0]):
        cam = CameraData()
        cam.R = K.mat33d_at(tab, m, 0)
        cam.C = K.vec3d_at(tab, m, 9)
        cam.fx = wp.float32(tab[m, 12])
        cam.fy = wp.float32(tab[m, 13])
        cam.skew = wp.float32(tab[m, 14])
        cam.cx = wp.float32(tab[m, 15])
        cam.cy = wp.float32(tab[m, 16])
        cam.affine = wp.int32(tab[m, 17])
        cam.u_lo = wp.float32(tab[m, 18])
        cam.u_hi = wp.float32(tab[m, 19])
        cam.v_lo = wp.float32(tab[m, 20])
        cam.v_hi = wp.float32(tab[m, 21])
        cam.near = wp.float32(tab[m, 22])
        cam.far = wp.float32(tab[m, 23])
        u, v, z, bits = project_one(X, cam)
        uv[m, i] = wp.vec2(u, v)
        depth[m, i] = z
        culled[m, i] = bits


@wp.kernel(grid_stride=False)
def floor1_kernel(points: wp.array(dtype=wp.vec3), m_cams: int, uv: wp.array2d(dtype=wp.vec2),
                  depth: wp.array2d(dtype=wp.float32), culled: wp.array2d(dtype=wp.uint8)):
    i = wp.tid()
    p = points[i]
    for m in range(m_cams):
        z = p[2] + float(m)
        uv[m, i] = wp.vec2(p[0] / z, p[1] / z)
        depth[m, i] = z
        culled[m, i] = wp.where(z > 0.0, wp.uint8(0), wp.uint8(1))


@wp.kernel(grid_stride=False)
def floor16_kernel(pts: wp.uint64, m_cams: int, q: int, uv: wp.uint64, depth: wp.uint64, culled: wp.uint64):
    t = wp.tid()
    a = load4(pts, 3 * t)
    b = load4(pts, 3 * t + 1)
    c = load4(pts, 3 * t + 2)
    for m in range(m_cams):
        row = wp.uint64(m) * wp.uint64(q)
        f = float(m)
        z0 = a[2] + f
        z1 = b[1] + f
        z2 = c[0] + f
        z3 = c[3] + f
        store4(uv + row * wp.uint64(32), 2 * t, wp.vec4(a[0] / z0, a[1] / z0, a[3] / z1, b[0] / z1))
        store4(uv + row * wp.uint64(32), 2 * t + 1, wp.vec4(b[2] / z2, b[3] / z2, c[1] / z3, c[2] / z3))
        store4(depth + row * wp.uint64(16), t, wp.vec4(z0, z1, z2, z3))
        store_u32(culled + row * wp.uint64(4), t, wp.where(z0 > 0.0, wp.uint32(0), wp.uint32(1)))


def main() -> int:
    import torch

    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=10_000_000)
    ap.add_argument("--cams", type=int, default=64)
    ap.add_argument("--out", type=Path, default=Path("."))
    ap.add_argument("--quick", action="store_true", help="one launch of each (for ncu)")
    args = ap.parse_args()
    wp.config.quiet = True
    wp.init()
    dev = "cuda:0"
    n = args.n - args.n % 4
    q = n // 4
    stream = wp.stream_from_torch(torch.cuda.current_stream())

    def cuda_median(fn, repeat=20, warmup=3, inner=10):
        return float("nan") if args.quick else cuda_median_time(torch, fn, repeat, warmup, inner)

    res: dict[str, Any] = {"device": torch.cuda.get_device_name(0), "n": n, "warp": wp.__version__}
    src = torch.empty(1 << 30, dtype=torch.uint8, device="cuda").random_(0, 255)
    dst = torch.empty_like(src)
    res["copy_GBps"] = 2 * src.numel() / cuda_median(lambda: dst.copy_(src)) / 1e9
    s2 = src[: 125_000_000]
    d2 = dst[: 125_000_000]
    res["copy_250MB_GBps"] = 2 * s2.numel() / cuda_median(lambda: d2.copy_(s2)) / 1e9
    del src, dst

    rng = np.random.default_rng(0)
    X_np = (rng.normal(size=(n, 3)) * 4).astype(np.float32)
    X = torch.from_numpy(X_np).cuda()
    pts = wp.from_torch(X, dtype=wp.vec3)
    rows = []
    for m in (1, args.cams):
        cams_list = [wc.Camera.look_at(rng.normal(size=3) * 3 + [0, -12, 0], [0, 0, 0], [0, 0, 1],
                                       wc.K_from_fov(60.0, 1920, 1080), 1920, 1080) for _ in range(m)]
        from warpcam.engine.cameras import camera_data, camera_specs

        cams = wp.array(camera_data(camera_specs(cams_list), None, None, 0.0, None, None), dtype=CameraData,
                        device=dev)
        from warpcam.engine.cameras import camera_rows, camera_struct
        from warpcam.engine.launch import GPU_BLOCK, GPU_CAMERA_BLOCK, GPU_TABLE_POINTS, table_grid
        uv = torch.empty((m, n, 2), dtype=torch.float32, device="cuda")
        depth = torch.empty((m, n), dtype=torch.float32, device="cuda")
        culled = torch.empty((m, n), dtype=torch.uint8, device="cuda")
        uv_w = wp.from_torch(uv, dtype=wp.vec2)
        depth_w = wp.from_torch(depth)
        culled_w = wp.array(ptr=culled.data_ptr(), dtype=wp.uint8, shape=(m, n), device=dev)
        bytes_moved = 12 * n + 13 * n * m

        variants = {
            "base": lambda: wp.launch(global_table_kernel, dim=n, inputs=[pts, cams], outputs=[uv_w, depth_w, culled_w],
                                      device=dev, stream=stream),
            "base_bd128": lambda: wp.launch(global_table_kernel, dim=n, inputs=[pts, cams],
                                            outputs=[uv_w, depth_w, culled_w], device=dev, stream=stream,
                                            block_dim=128),
            "lean": lambda: wp.launch(lean_kernel, dim=n, inputs=[pts, cams], outputs=[uv_w, depth_w, culled_w],
                                      device=dev, stream=stream),
            "lean_r64": lambda: wp.launch(lean_r64_kernel, dim=n, inputs=[pts, cams], outputs=[uv_w, depth_w, culled_w],
                                          device=dev, stream=stream),
            "x2": lambda: wp.launch(x2_kernel, dim=n // 2, inputs=[pts, cams, n // 2],
                                    outputs=[uv_w, depth_w, culled_w], device=dev, stream=stream),
            "vec16": lambda: wp.launch(vec16_kernel, dim=q, inputs=[X.data_ptr(), cams, q, uv.data_ptr(),
                                                                    depth.data_ptr(), culled.data_ptr()],
                                       device=dev, stream=stream),
            "floor1": lambda: wp.launch(floor1_kernel, dim=n, inputs=[pts, m], outputs=[uv_w, depth_w, culled_w],
                                        device=dev, stream=stream),
            "floor16": lambda: wp.launch(floor16_kernel, dim=q, inputs=[X.data_ptr(), m, q, uv.data_ptr(),
                                                                        depth.data_ptr(), culled.data_ptr()],
                                         device=dev, stream=stream),
        }
        table_np = camera_data(camera_specs(cams_list), None, None, 0.0, None, None)
        rows_w, rows32_w = (wp.array(r, device=dev) for r in camera_rows(table_np))
        rows64_w = wp.array(np.hstack([np.asarray(table_np[f], np.float64).reshape(m, -1)
                                       for f in CAMERA_DTYPE.names[:14]]), dtype=wp.float64, device=dev)
        for bd in (256, 512):
            variants[f"table64_bd{bd}"] = lambda bd=bd: wp.launch_tiled(
                table64_kernel, dim=[(n + bd - 1) // bd], inputs=[pts, rows64_w, n],
                outputs=[uv_w, depth_w, culled_w], device=dev, stream=stream, block_dim=bd)
        for bd in (128, 256, 512):
            variants[f"table_x2_bd{bd}"] = lambda bd=bd: wp.launch_tiled(
                K.project_table_kernels[(False, 2)], dim=[(n + 2 * bd - 1) // (2 * bd)],
                inputs=[pts, rows_w, rows32_w, n], outputs=[uv_w, depth_w, culled_w], device=dev, stream=stream,
                block_dim=bd)
        for bd in (128, 256, 512, 1024):
            variants[f"table_bd{bd}"] = lambda bd=bd: wp.launch_tiled(
                K.project_table_kernels[(False, 1)], dim=[(n + bd - 1) // bd], inputs=[pts, rows_w, rows32_w, n],
                outputs=[uv_w, depth_w, culled_w], device=dev, stream=stream, block_dim=bd)
        variants["shipped_table"] = lambda: wp.launch_tiled(
            K.project_table_kernels[(False, GPU_TABLE_POINTS)], dim=table_grid(n), inputs=[pts, rows_w, rows32_w, n],
            outputs=[uv_w, depth_w, culled_w], device=dev, stream=stream, block_dim=GPU_BLOCK)
        if m == 1:
            one = [uv_w[0], depth_w[0], culled_w[0]]
            c0 = camera_struct(table_np[0])
            two_d = [uv_w, depth_w, culled_w]  # the shipped one-camera kernel writes row 0 of (1, N) outputs
            variants["shipped_cam"] = lambda: wp.launch(K.project_camera_kernel, dim=n, inputs=[pts, c0],
                                                        outputs=two_d, device=dev, stream=stream,
                                                        block_dim=GPU_CAMERA_BLOCK)
            for bd in (64, 128, 512, 1024):
                variants[f"cam_bd{bd}"] = lambda bd=bd: wp.launch(K.project_camera_kernel, dim=n, inputs=[pts, c0],
                                                                  outputs=two_d, device=dev, stream=stream,
                                                                  block_dim=bd)
            variants["cam_f32"] = lambda: wp.launch(f32_cam_kernel, dim=n, inputs=[pts, c0], outputs=one, device=dev,
                                                    stream=stream)
            variants["cam_nocull"] = lambda: wp.launch(nocull_cam_kernel, dim=n, inputs=[pts, c0], outputs=one,
                                                       device=dev, stream=stream)
            variants["cam_x2"] = lambda: wp.launch(cam_x2_kernel, dim=n // 2, inputs=[pts, c0, n // 2], outputs=one,
                                                   device=dev, stream=stream)
            variants["cam_x2_bd128"] = lambda: wp.launch(cam_x2_kernel, dim=n // 2, inputs=[pts, c0, n // 2],
                                                         outputs=one, device=dev, stream=stream, block_dim=128)
            for bd in (128, 256):
                variants[f"cam_x4_bd{bd}"] = lambda bd=bd: wp.launch(cam_x4_kernel, dim=q, inputs=[pts, c0, q],
                                                                     outputs=one, device=dev, stream=stream,
                                                                     block_dim=bd)
                variants[f"cam_vec16_bd{bd}"] = lambda bd=bd: wp.launch(
                    cam_vec16_kernel, dim=q, inputs=[X.data_ptr(), c0, uv.data_ptr(), depth.data_ptr(),
                                                     culled.data_ptr()], device=dev, stream=stream, block_dim=bd)
            for blocks_per_sm in (8, 16, 32):
                nt = 132 * blocks_per_sm * 128
                variants[f"cam_persist{blocks_per_sm}"] = lambda nt=nt: wp.launch(
                    cam_persist_kernel, dim=nt, inputs=[pts, c0, n, nt], outputs=one, device=dev, stream=stream,
                    block_dim=128)
            variants["floor1_bd128"] = lambda: wp.launch(floor1_kernel, dim=n, inputs=[pts, m],
                                                         outputs=[uv_w, depth_w, culled_w], device=dev,
                                                         stream=stream, block_dim=128)
            variants["onecam"] = lambda: wp.launch(onecam_kernel, dim=n, inputs=[pts, c0],
                                                   outputs=[uv_w, depth_w, culled_w], device=dev, stream=stream)
        ref = None
        for name, fn in variants.items():
            uv.fill_(np.nan)
            depth.fill_(np.nan)
            culled.fill_(255)
            try:
                t = cuda_median(fn)
                torch.cuda.synchronize()
            except Exception as e:  # one failing variant must not cost the others
                print(f"{m:3d} {name:10s} FAILED {type(e).__name__}: {e}"[:300], flush=True)
                continue
            if name == "base":
                ref = (uv.clone(), depth.clone(), culled.clone())
            check = ""
            if not name.startswith("floor") and ref is not None:
                same = (torch.equal(uv, ref[0]) and torch.equal(depth, ref[1]) and torch.equal(culled, ref[2]))
                check = "identical" if same else (
                    f"DIFFERS max uv {float((uv - ref[0]).abs().nan_to_num(1e30).max()):.3g}, "
                    f"culled {int((culled != ref[2]).sum())}")
            row = {"cams": m, "variant": name, "ms": t * 1e3, "GBps": bytes_moved / t / 1e9,
                   "frac_copy": bytes_moved / t / 1e9 / res["copy_GBps"], "check": check}
            rows.append(row)
            print(f"{m:3d} {name:10s} {t * 1e3:8.3f} ms {row['GBps']:7.0f} GB/s {row['frac_copy']:.2f}  {check}",
                  flush=True)
        if m == 1:
            # the shipped kernel against the float64 reference on a sample
            idx = rng.integers(0, n, 20000)
            P = cams_list[0].P
            r = wc.project_points(P, X_np[idx].astype(np.float64))
            vis = ref[2][0].cpu().numpy()[idx] == 0
            res["base_max_uv_err_px"] = float(np.abs(ref[0][0].cpu().numpy()[idx][vis] - r[vis]).max())
        del uv, depth, culled, uv_w, depth_w, culled_w, ref
        torch.cuda.empty_cache()
    res["rows"] = rows
    # registers and stack of every compiled kernel
    usage = []
    for cubin in glob.glob(os.path.join(wp.config.kernel_cache_dir, "**", "*.cubin"), recursive=True):
        try:
            out = subprocess.run(["cuobjdump", "--dump-resource-usage", cubin], capture_output=True, text=True,
                                 timeout=60).stdout
        except Exception as e:
            out = f"cuobjdump failed: {e}"
        usage.append(out)
    res["resource_usage"] = usage
    (args.out / "gpu_variants.json").write_text(json.dumps(res, indent=1))
    for u in usage:
        for line in u.splitlines():
            if "Function" in line or "REG" in line:
                print(line.strip()[:160])
    print(json.dumps({k: v for k, v in res.items() if k not in ("rows", "resource_usage")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
