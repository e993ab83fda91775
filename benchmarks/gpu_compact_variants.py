# ruff: noqa: B023  (closures over loop variables are called inside their own iteration)
"""GPU experiment (device call, not part of the package): where the time of a CUDA compaction on device-resident
points goes (one camera; count pass, scan, read-back, write pass, each between CUDA events), the shipped kernels
against earlier variants, each checked against the shipped result (``np.flatnonzero`` of the dense culled bits).

    python benchmarks/gpu_compact_variants.py --out $OUT [--sizes 1e7,1e8]

Variants:
  table         the kernels before 2026-12-22 (the camera read from a one-row table in global memory, one block of
                points a thread block in the count pass; the write pass is the shipped kernel given the table),
                with the whole scan read back
  value         the same with the camera passed by value (its fields in the constant bank, as the dense kernel;
                the write pass is the shipped one)
  value_x4      by value, four points a thread in the count pass (block b holds 4 × 256 points, each thread's
                k-th point in the k-th quarter) and in the write pass (four tile scans a block)
  shipped       what the engine launches (compact.count_project_kernel: by value, GPU_COUNT_SPAN blocks a thread
                block, each block's tile sum; compact.write_project_kernel by value), with the one small read-back
  write_packed  the shipped count pass, and a write pass over GPU_COUNT_SPAN blocks a thread block with one tile
                scan of the four visible flags packed in 8-bit fields of a uint32 (block_dim ≤ 256): not kept,
                2.04 against 1.83 ms for the shipped write pass at 10⁸ points on the H100 (compact_variants.json)
  dense         the dense one-camera kernel, for scale
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import warp as wp

from warpcam.engine.compact import camera_at, visible_of
from warpcam.engine.kernels import CameraData

PER = 4  # points a thread of the _x4 variants
SPAN = wp.constant(4)  # blocks a thread block of write_packed


@wp.kernel
def count_table_kernel(points: wp.array(dtype=Any), cams: wp.array(dtype=CameraData),
                       counts: wp.array(dtype=wp.int64)):
    m, b, lane = wp.tid()
    bd = wp.block_dim()
    nb = (points.shape[0] + bd - 1) // bd
    vis, _u, _v, _z = visible_of(points, cams[m], b * bd + lane)
    total = wp.tile_sum(wp.tile(vis))
    if lane == 0:
        counts[m * nb + b] = wp.int64(wp.tile_extract(total, 0))


@wp.kernel
def count_value_kernel(points: wp.array(dtype=Any), cam: CameraData, counts: wp.array(dtype=wp.int64)):
    b, lane = wp.tid()
    bd = wp.block_dim()
    vis, _u, _v, _z = visible_of(points, cam, b * bd + lane)
    total = wp.tile_sum(wp.tile(vis))
    if lane == 0:
        counts[b] = wp.int64(wp.tile_extract(total, 0))


@wp.kernel
def count_x4_kernel(points: wp.array(dtype=Any), cam: CameraData, counts: wp.array(dtype=wp.int64)):
    b, lane = wp.tid()
    bd = wp.block_dim()
    c = wp.int32(0)
    for k in range(PER):
        vis, _u, _v, _z = visible_of(points, cam, (b * PER + k) * bd + lane)
        c += vis
    total = wp.tile_sum(wp.tile(c))
    if lane == 0:
        counts[b] = wp.int64(wp.tile_extract(total, 0))


@wp.kernel
def write_x4_kernel(points: wp.array(dtype=Any), cam: CameraData, offsets: wp.array(dtype=wp.int64),
                    cam_index: wp.array(dtype=wp.int32), point_index: wp.array(dtype=wp.int64),
                    out_uv: wp.array(dtype=wp.vec2), out_depth: wp.array(dtype=wp.float32)):
    b, lane = wp.tid()
    bd = wp.block_dim()
    base = offsets[b]
    for k in range(PER):
        i = (b * PER + k) * bd + lane
        vis, u, v, z = visible_of(points, cam, i)
        t = wp.tile(vis)
        pos = wp.untile(wp.tile_scan_exclusive(t))
        if vis == 1:
            o = base + wp.int64(pos)
            cam_index[o] = 0
            point_index[o] = wp.int64(i)
            out_uv[o] = wp.vec2(u, v)
            out_depth[o] = z
        base += wp.int64(wp.tile_extract(wp.tile_sum(t), 0))


@wp.func
def put(o: wp.int64, m: int, i: wp.int64, u: float, v: float, z: float, cam_index: wp.array(dtype=wp.int32),
        point_index: wp.array(dtype=wp.int64), out_uv: wp.array(dtype=wp.vec2), out_depth: wp.array(dtype=wp.float32)):
    cam_index[o] = m
    point_index[o] = i
    out_uv[o] = wp.vec2(u, v)
    out_depth[o] = z


@wp.kernel
def write_packed_kernel(points: wp.array(dtype=Any), cams: Any, offsets: wp.array(dtype=wp.int64),
                        point_base: wp.int64, cam_index: wp.array(dtype=wp.int32),
                        point_index: wp.array(dtype=wp.int64), out_uv: wp.array(dtype=wp.vec2),
                        out_depth: wp.array(dtype=wp.float32)):
    m, g, lane = wp.tid()
    bd = wp.block_dim()
    nb = (points.shape[0] + bd - 1) // bd
    cam = camera_at(cams, m)
    b = g * SPAN
    i0 = b * bd + lane
    v0, u0, w0, z0 = visible_of(points, cam, i0)
    v1, u1, w1, z1 = visible_of(points, cam, i0 + bd)
    v2, u2, w2, z2 = visible_of(points, cam, i0 + 2 * bd)
    v3, u3, w3, z3 = visible_of(points, cam, i0 + 3 * bd)
    # 8-bit fields: an exclusive prefix over at most 256 lanes is at most 255 (tile scans take 32-bit types)
    packed = (wp.uint32(v0) | (wp.uint32(v1) << wp.uint32(8)) | (wp.uint32(v2) << wp.uint32(16))
              | (wp.uint32(v3) << wp.uint32(24)))
    pre = wp.int64(wp.untile(wp.tile_scan_exclusive(wp.tile(packed))))
    mask = wp.int64(0xFF)
    row = m * nb + b
    if v0 == 1:
        put(offsets[row] + (pre & mask), m, point_base + wp.int64(i0), u0, w0, z0, cam_index, point_index, out_uv,
            out_depth)
    if v1 == 1:
        put(offsets[row + 1] + ((pre >> wp.int64(8)) & mask), m, point_base + wp.int64(i0 + bd), u1, w1, z1,
            cam_index, point_index, out_uv, out_depth)
    if v2 == 1:
        put(offsets[row + 2] + ((pre >> wp.int64(16)) & mask), m, point_base + wp.int64(i0 + 2 * bd), u2, w2, z2,
            cam_index, point_index, out_uv, out_depth)
    if v3 == 1:
        put(offsets[row + 3] + ((pre >> wp.int64(24)) & mask), m, point_base + wp.int64(i0 + 3 * bd), u3, w3, z3,
            cam_index, point_index, out_uv, out_depth)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, default=Path("."))
    ap.add_argument("--sizes", default="1e7,1e8")
    args = ap.parse_args()
    import torch
    from run import cuda_median_time, scene

    import warpcam as wc
    from warpcam.engine import compact as _c
    from warpcam.engine import kernels as _k
    from warpcam.engine.cameras import camera_data, camera_specs, camera_struct

    wp.config.quiet = True
    wp.init()
    dev = "cuda:0"
    stream = wp.stream_from_torch(torch.cuda.current_stream())
    bd = _c.GPU_COMPACT_BLOCK
    rows = []

    def ev(fn):
        return cuda_median_time(torch, fn, 20, 3, 10)

    for n in (int(float(s)) for s in args.sizes.split(",")):
        X_np, cams = scene(n, 1)
        X = wp.from_torch(torch.from_numpy(X_np).cuda(), dtype=wp.vec3)
        table = camera_data(camera_specs(cams), None, None, 0.0, None, None)
        raw = wp.array(np.frombuffer(table.tobytes(), np.uint8), dtype=wp.uint8, device=dev)
        cam_arr = wp.array(ptr=raw.ptr, dtype=CameraData, shape=(1,), device=dev)
        cam_val = camera_struct(table[0])  # as the dense one-camera kernel takes it
        proj = wc.Projector(cams[0], device=dev, reuse_outputs=True)
        Xt = wp.to_torch(X)
        ref = np.flatnonzero(proj(Xt).culled[0].cpu().numpy() == 0)
        k = len(ref)
        outs = [wp.empty(k, dtype=t, device=dev) for t in (wp.int32, wp.int64, wp.vec2, wp.float32)]
        uv_d = wp.empty((1, n), dtype=wp.vec2, device=dev)
        d_d = wp.empty((1, n), dtype=wp.float32, device=dev)
        c_d = wp.empty((1, n), dtype=wp.uint8, device=dev)
        row: dict[str, Any] = {"n": n, "visible": k}
        row["dense_kernel_s"] = ev(lambda: wp.launch(_k.project_camera_kernel, dim=n, inputs=[X, cam_val],
                                                     outputs=[uv_d, d_d, c_d], block_dim=128, device=dev,
                                                     stream=stream))
        row["whole_compact_out_s"] = ev(lambda: proj(Xt, compact=True))
        ends = wp.empty(2, dtype=wp.int64, device=dev)
        variants = (("table", 1, count_table_kernel, _c.write_project_kernel, cam_arr, 1),
                    ("value", 1, count_value_kernel, _c.write_project_kernel, cam_val, 1),
                    ("value_x4", PER, count_x4_kernel, write_x4_kernel, cam_val, PER),
                    ("shipped", 1, _c.count_project_kernel, _c.write_project_kernel, cam_val,
                     _c.GPU_COUNT_SPAN),
                    ("write_packed", 1, _c.count_project_kernel, write_packed_kernel, cam_val, _c.GPU_COUNT_SPAN))
        for name, per, count_k, write_k, cam, span in variants:
            nb = -(-n // (bd * per))
            counts = wp.empty(nb, dtype=wp.int64, device=dev)
            offs = wp.empty_like(counts)
            count_m = name in ("table", "shipped", "write_packed")  # (M, blocks) launches
            write_m = name != "value_x4"  # (M, blocks) launches, the point base an input

            def count():
                grid = -(-nb // span) if count_m and name != "table" else nb
                wp.launch_tiled(count_k, dim=[1, grid] if count_m else [grid], inputs=[X, cam], outputs=[counts],
                                block_dim=bd, device=dev, stream=stream)

            def write():
                inputs = [X, cam, offs, wp.int64(0)] if write_m else [X, cam, offs]
                grid = -(-nb // SPAN) if name == "write_packed" else nb
                wp.launch_tiled(write_k, dim=[1, grid] if write_m else [grid], inputs=inputs, outputs=outs,
                                block_dim=bd, device=dev, stream=stream)

            def readback():
                if name in ("shipped", "write_packed"):
                    wp.launch(_c.scan_ends_kernel, dim=2, inputs=[counts, offs, nb], outputs=[ends], device=dev,
                              stream=stream)
                    return ends.numpy()
                return offs.numpy(), offs[-1:].numpy(), counts[-1:].numpy()

            count()
            wp.utils.array_scan(counts, offs, inclusive=False)
            write()
            same = bool(np.array_equal(outs[1].numpy(), ref))
            row[name] = {"count_s": ev(count), "scan_s": ev(lambda: wp.utils.array_scan(counts, offs,
                                                                                       inclusive=False)),
                         "readback_s": ev(readback), "write_s": ev(write), "indices_equal": same}
        print(json.dumps(row), flush=True)
        rows.append(row)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "compact_variants.json").write_text(json.dumps({"device": torch.cuda.get_device_name(),
                                                                "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
