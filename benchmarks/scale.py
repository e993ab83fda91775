"""Scale benchmarks (issue 15): sky index, point tiles and Dask, each measured in its own process (peak memory).

    python benchmarks/scale.py hipparcos [--cameras 10000] [--device cpu|cuda]
    python benchmarks/scale.py terrain [--points 1e8] [--brute-cameras 100]
    python benchmarks/scale.py dask [--stars 1e9] [--device cpu|cuda]
    python benchmarks/scale.py stars [--stars 1e9] --device cuda
    python benchmarks/scale.py plot

Each case writes ``benchmarks/results/<device>/scale_<case>.json`` (``cpu-2core`` on this machine, the GPU's name
on CUDA). Times are medians of repeated runs after a warm-up; memory is the process's peak resident set
(``ru_maxrss``) minus its resident set before the measured work (catalog, cameras and Warp already loaded).
Every method's visible set is digested (SHA-256 of counts, point indices, uv and depth bytes) and compared with
brute force.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
RESULTS = HERE / "results"


# ---------------------------------------------------------------------------------------------------- helpers
def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def reset_peak() -> None:
    """Reset the kernel's peak resident set (VmHWM) of this process: Linux ≥ 4.0 takes "5" in clear_refs."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
    except OSError:
        pass


def hwm_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return peak_mb()


def digest(counts, point_index, uv=None, depth=None) -> str:
    h = hashlib.sha256()
    for a in (counts, point_index, uv, depth):
        if a is not None:
            h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def device_dir(device: str) -> Path:
    if device == "cpu":
        return RESULTS / f"cpu-{os.cpu_count()}core"
    import warp as wp

    return RESULTS / wp.get_device(device).name.replace(" ", "_")


def write(device: str, name: str, result: dict) -> Path:
    out = device_dir(device)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"scale_{name}.json"
    path.write_text(json.dumps(result, indent=1) + "\n")
    print("wrote", path)
    return path


def child(args: list[str]) -> dict:
    """Run ``scale.py _one ...`` in a fresh process; its last stdout line is a JSON dict."""
    proc = subprocess.run([sys.executable, __file__, "_one", *args], capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{args}: exit {proc.returncode}\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def timed(fn, repeats: int) -> tuple[float, list[float], object]:
    fn()  # warm-up (Warp module load, page faults of the first allocation)
    times, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times)), times, out


# ------------------------------------------------------------------------------------------------- hipparcos
def orbit_cameras(m: int, *, inc_deg: float = 51.6, fov_deg: float = 20.0, size: int = 1024):
    """Star trackers looking out along the radial (zenith) of a circular orbit: the boresight sweeps the orbit's
    great circle once over m attitudes, roll following the velocity."""
    import warpcam as wc
    from warpcam.geometry.attitude import radec_from_unit_vector

    t = np.linspace(0.0, 2 * np.pi, m, endpoint=False)
    inc = np.radians(inc_deg)
    e1, e2 = np.array([1.0, 0.0, 0.0]), np.array([0.0, np.cos(inc), np.sin(inc)])
    r = np.cos(t)[:, None] * e1 + np.sin(t)[:, None] * e2
    ra, dec = radec_from_unit_vector(r)
    roll = np.degrees(t) % 360.0 - 180.0
    return [wc.star_tracker_camera(fov_deg, size, size, 5.5, float(np.degrees(a)), float(np.degrees(b)), float(c))
            for a, b, c in zip(ra, dec, roll, strict=True)]


def numpy_cone(d64: np.ndarray, cams, cos_r: float):
    """Peer: per camera, keep the stars within the field's cone (a dot product), project those in float64."""
    counts, idx = np.zeros(len(cams), np.int64), []
    for j, c in enumerate(cams):
        near = np.flatnonzero(d64 @ c.R[2] >= cos_r)
        x = d64[near] @ c.R.T
        u = c.K[0, 0] * x[:, 0] / x[:, 2] + c.K[0, 1] * x[:, 1] / x[:, 2] + c.K[0, 2]
        v = c.K[1, 1] * x[:, 1] / x[:, 2] + c.K[1, 2]
        ok = (x[:, 2] > 0) & (u >= 0) & (u < c.width) & (v >= 0) & (v < c.height)
        counts[j] = ok.sum()
        idx.append(near[ok])
    return counts, np.concatenate(idx)


def numba_kernels():
    import numba

    @numba.njit(inline="always")
    def pixel(d, R, K, wh, cos_r, j, i):
        """(inside, u, v) of star i in camera j: within the field's cone, then projected in float64."""
        z = R[j, 2, 0] * d[i, 0] + R[j, 2, 1] * d[i, 1] + R[j, 2, 2] * d[i, 2]
        if z < cos_r:
            return False, 0.0, 0.0
        x = R[j, 0, 0] * d[i, 0] + R[j, 0, 1] * d[i, 1] + R[j, 0, 2] * d[i, 2]
        y = R[j, 1, 0] * d[i, 0] + R[j, 1, 1] * d[i, 1] + R[j, 1, 2] * d[i, 2]
        u = K[j, 0, 0] * x / z + K[j, 0, 1] * y / z + K[j, 0, 2]
        v = K[j, 1, 1] * y / z + K[j, 1, 2]
        return u >= 0 and u < wh[j, 0] and v >= 0 and v < wh[j, 1], u, v

    @numba.njit(parallel=True, cache=True)
    def count(d, R, K, wh, cos_r, out):
        for j in numba.prange(R.shape[0]):
            n = 0
            for i in range(d.shape[0]):
                if pixel(d, R, K, wh, cos_r, j, i)[0]:
                    n += 1
            out[j] = n

    @numba.njit(parallel=True, cache=True)
    def fill(d, R, K, wh, cos_r, offsets, idx, uv):
        for j in numba.prange(R.shape[0]):
            k = offsets[j]
            for i in range(d.shape[0]):
                inside, u, v = pixel(d, R, K, wh, cos_r, j, i)
                if inside:
                    idx[k] = i
                    uv[k, 0] = u
                    uv[k, 1] = v
                    k += 1

    return count, fill


def hipparcos_one(method: str, m: int, device: str, repeats: int) -> dict:
    import warpcam as wc
    from warpcam.index import SkyIndex, plain_engine

    d = wc.load_hipparcos().directions()
    cams = orbit_cameras(m)
    res: dict = {"method": method, "n_stars": len(d), "n_cameras": m}
    if method.startswith("sky-"):
        grid = method.split("-", 1)[1]
        t = time.perf_counter()
        index = SkyIndex(d, grid=grid)
        res["build_s"] = time.perf_counter() - t
        index.project(cams[:100], device=device)  # warm-up
        base = rss_mb()
        reset_peak()
        med, times, out = timed(lambda: index.project(cams, device=device), repeats)
        res.update(median_s=med, times_s=times, peak_extra_mb=hwm_mb() - base, rss_before_mb=base,
                   digest=digest(out.counts, out.point_index, out.uv, out.depth),
                   counts_digest=digest(out.counts, out.point_index), visible=int(out.counts.sum()))
        if device == "cpu":  # a loop over frames: each call writes into the previous result's arrays
            prev = [out]

            def again():
                prev[0] = index.project(cams, device=device, out=prev[0])
                return prev[0]

            med_o, times_o, out_o = timed(again, repeats)
            res.update(median_out_s=med_o, times_out_s=times_o, peak_extra_mb_out=hwm_mb() - base,
                       digest_out=digest(out_o.counts, out_o.point_index, out_o.uv, out_o.depth))
    elif method == "brute":
        batch = 500
        base = rss_mb()
        reset_peak()

        def run():
            parts = []
            with plain_engine():
                for s in range(0, m, batch):
                    r = wc.project(d, cams[s:s + batch], compact=True, device=device)
                    parts.append((r.counts, np.asarray(r.point_index), np.asarray(r.uv), np.asarray(r.depth)))
            return [np.concatenate([p[k] for p in parts]) for k in range(4)]

        med, times, out = timed(run, 1)
        res.update(median_s=med, times_s=times, batch_cameras=batch, peak_extra_mb=hwm_mb() - base,
                   rss_before_mb=base, digest=digest(*out), counts_digest=digest(out[0], out[1]),
                   visible=int(out[0].sum()))
    elif method in ("numpy-cone", "numba-cone"):
        d64 = np.ascontiguousarray(d[:, :3], dtype=np.float64)
        cos_r = float(np.cos(np.radians(14.5)))  # the 20° × 20° field's half-diagonal is 14.1°
        if method == "numpy-cone":
            fn = lambda: numpy_cone(d64, cams, cos_r)  # noqa: E731
        else:
            count, fill = numba_kernels()
            R = np.stack([c.R for c in cams])
            K = np.stack([c.K for c in cams])
            wh = np.array([[c.width, c.height] for c in cams], np.float64)

            def fn():
                counts = np.zeros(m, np.int64)
                count(d64, R, K, wh, cos_r, counts)
                offsets = np.concatenate([[0], np.cumsum(counts)])
                idx, uv = np.empty(offsets[-1], np.int64), np.empty((offsets[-1], 2))
                fill(d64, R, K, wh, cos_r, offsets, idx, uv)
                return counts, idx
        base = rss_mb()
        reset_peak()
        med, times, out = timed(fn, repeats)
        res.update(median_s=med, times_s=times, peak_extra_mb=hwm_mb() - base, rss_before_mb=base,
                   counts_digest=digest(out[0], out[1]), visible=int(out[0].sum()))
    return res


def numba_installed() -> str | None:
    try:
        import numba
    except ImportError:
        return None
    return numba.__version__


def hipparcos(args) -> None:
    m, dev = args.cameras, args.device
    result = {"case": "Hipparcos-2 x star-tracker attitudes along an orbit, 20 deg field, 1024^2, compact=True",
              "device": dev, "cores": os.cpu_count(), "load_avg_at_start": os.getloadavg(), "methods": {}}
    methods = ["sky-cube", "sky-healpix", "brute"] + (["numpy-cone", "numba-cone"] if dev == "cpu" else [])
    for meth in methods:
        if meth == "sky-healpix" and not _has("healpy"):
            result["methods"][meth] = "skipped: healpy not installed"
            continue
        if meth == "numba-cone" and numba_installed() is None:
            result["methods"][meth] = "skipped: numba not installed"
            continue
        print("hipparcos", meth, flush=True)
        result["methods"][meth] = child(["hipparcos", meth, str(m), dev, str(args.repeats)])
    brute = result["methods"]["brute"]
    for k, r in result["methods"].items():
        if isinstance(r, dict) and k != "brute":
            r["identical_to_brute"] = r.get("digest", r["counts_digest"]) == (
                brute["digest"] if "digest" in r else brute["counts_digest"])
            r["counts_and_indices_equal_brute"] = r["counts_digest"] == brute["counts_digest"]
            if "digest_out" in r:
                r["out_identical_to_brute"] = r["digest_out"] == brute["digest"]
    result["numba"] = numba_installed()
    result["load_avg_at_end"] = os.getloadavg()
    write(dev, f"hipparcos_{m}", result)


def _has(mod: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(mod) is not None


# --------------------------------------------------------------------------------------------------- terrain
MOON_R = 1737400.0


def terrain_store(path: Path, n_side: int, seed: int = 7) -> None:
    """A lunar height map (2560² procedural, bilinearly upsampled to n_side²) draped on the Moon over
    ±5° × ±5° (≈ 300 km square), written row block by row block as float32 (N, 3) into an .npy file."""
    from warpcam.geometry.bodies import MOON, ecef_from_geodetic
    from warpcam.terrain import lunar_heightmap

    base_n = 2560
    h0 = lunar_heightmap(base_n, seed=seed, craters=3000) * (300e3 / base_n)  # metres (120 m per base pixel)
    out = np.lib.format.open_memmap(path, mode="w+", dtype=np.float32, shape=(n_side * n_side, 3))
    lat = np.linspace(5.0, -5.0, n_side)
    lon = np.linspace(-5.0, 5.0, n_side)
    src = np.linspace(0, base_n - 1, n_side)
    c0 = np.minimum(src.astype(int), base_n - 2)
    fc = src - c0
    rows = 256
    for r0 in range(0, n_side, rows):
        rr = src[r0:r0 + rows]
        i0 = np.minimum(rr.astype(int), base_n - 2)
        fr = (rr - i0)[:, None]
        top = h0[i0][:, c0] * (1 - fc) + h0[i0][:, c0 + 1] * fc
        bot = h0[i0 + 1][:, c0] * (1 - fc) + h0[i0 + 1][:, c0 + 1] * fc
        h = top * (1 - fr) + bot * fr
        pts = ecef_from_geodetic(lat[r0:r0 + rows, None], lon[None, :], h, MOON)
        out[r0 * n_side:(r0 + len(rr)) * n_side] = pts.reshape(-1, 3)
    out.flush()
    del out


def low_orbit_cameras(m: int):
    """m cameras 100 km up along a ground track across the patch (lon −6° → 6° at lat 0.5°), 20° field, 1024²,
    alternately nadir and 30° forward-oblique (whose view runs to the horizon)."""
    import warpcam as wc
    from warpcam.geometry.bodies import MOON, ecef_from_geodetic

    K = wc.K_from_fov(20.0, 1024, 1024)
    cams = []
    for j, lon in enumerate(np.linspace(-6.0, 6.0, m)):
        C = ecef_from_geodetic(0.5, lon, 100e3, MOON).reshape(3)
        ahead = 0.0 if j % 2 == 0 else 1.5  # degrees of longitude ahead of the nadir point
        target = ecef_from_geodetic(0.5, lon + ahead, 0.0, MOON).reshape(3)
        cams.append(wc.Camera.look_at(C, target, [0.0, 0.0, 1.0], K, 1024, 1024))
    return cams


def terrain_one(method: str, path: str, brute_cams: int, n_cams: int) -> dict:
    import warpcam as wc
    from warpcam.geometry.bodies import MOON
    from warpcam.index import PointTiles, plain_engine

    pts = np.load(path, mmap_mode="r")
    cams = low_orbit_cameras(n_cams)
    res: dict = {"method": method, "n_points": len(pts), "n_cameras": n_cams}
    if method == "tiles":
        pts = np.array(pts)  # in memory: 1.2 GB for 1e8 float32 (N, 3)
        base = rss_mb()
        reset_peak()
        t = time.perf_counter()
        tiles = PointTiles(pts)
        res["build_s"] = time.perf_counter() - t
        res["n_tiles"] = tiles.n_tiles
        t = time.perf_counter()
        out = tiles.project(cams, body=MOON)
        res["project_s"] = time.perf_counter() - t
        res["peak_extra_mb"] = hwm_mb() - base
        res["rss_before_mb"] = base
        sub = out.offsets[brute_cams]
        res["digest_first_cams"] = digest(out.counts[:brute_cams], out.point_index[:sub], out.uv[:sub],
                                          out.depth[:sub])
        res["visible"] = int(out.counts.sum())
        res["visible_per_camera_mean"] = float(out.counts.mean())
    else:  # brute force: the engine over every point, chunk by chunk, for the first brute_cams cameras
        chunk = 10_000_000
        base = rss_mb()
        reset_peak()
        t = time.perf_counter()
        per_cam = [[] for _ in range(brute_cams)]
        with plain_engine():
            for s in range(0, len(pts), chunk):
                block = np.array(pts[s:s + chunk])
                for c0 in range(0, brute_cams, 10):
                    r = wc.project(block, cams[c0:c0 + 10], compact=True, body=MOON)
                    for j in range(len(r.counts)):
                        lo, hi = r.offsets[j], r.offsets[j + 1]
                        per_cam[c0 + j].append((np.asarray(r.point_index[lo:hi]) + s, np.asarray(r.uv[lo:hi]),
                                                np.asarray(r.depth[lo:hi])))
        res["project_s"] = time.perf_counter() - t
        res["peak_extra_mb"] = hwm_mb() - base
        res["rss_before_mb"] = base
        res["chunk_points"] = chunk
        counts = np.array([sum(len(p[0]) for p in pc) for pc in per_cam], np.int64)
        cat = [np.concatenate([p[k] for pc in per_cam for p in pc]) for k in range(3)]
        res["digest_first_cams"] = digest(counts, *cat)
        res["visible"] = int(counts.sum())
    res["brute_cameras"] = brute_cams
    return res


def terrain(args) -> None:
    n_side = round(np.sqrt(float(args.points)))
    path = Path(args.workdir) / f"terrain_{n_side}.npy"
    result = {"case": f"lunar height map, {n_side}^2 points (float32), {args.cameras} cameras 100 km up, body=MOON",
              "device": "cpu", "cores": os.cpu_count(), "load_avg_at_start": os.getloadavg()}
    if not path.exists():
        t = time.perf_counter()
        terrain_store(path, n_side)
        result["generate_s"] = time.perf_counter() - t
    try:
        print("terrain tiles", flush=True)
        result["tiles"] = child(["terrain", "tiles", str(path), str(args.brute_cameras), str(args.cameras)])
        print("terrain brute", flush=True)
        result["brute"] = child(["terrain", "brute", str(path), str(args.brute_cameras), str(args.cameras)])
        result["identical_on_brute_cameras"] = (result["tiles"]["digest_first_cams"]
                                                == result["brute"]["digest_first_cams"])
        bc = args.brute_cameras
        result["brute_s_per_camera"] = result["brute"]["project_s"] / bc
        result["tiles_s_per_camera"] = result["tiles"]["project_s"] / args.cameras
    finally:
        if not args.keep:
            path.unlink(missing_ok=True)
    result["load_avg_at_end"] = os.getloadavg()
    write("cpu", "terrain", result)


# ------------------------------------------------------------------------------------------------------ dask
def star_chunk(seed: int, i: int, rows: int) -> np.ndarray:
    """Chunk i of the synthetic sky: float32 unit vectors (w implicit = 0), from its own seed."""
    rng = np.random.default_rng([seed, i])
    v = rng.standard_normal((rows, 3), dtype=np.float32)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    return v


def dask_cameras():
    import warpcam as wc

    return [wc.star_tracker_camera(8.0, 1024, 1024, 5.5, 83.8, -5.4, 0.0),
            wc.star_tracker_camera(8.0, 1024, 1024, 5.5, 266.4, -29.0, 30.0)]


def dask_case(args) -> None:
    import dask
    import dask.array as da
    import zarr
    from distributed import Client, LocalCluster

    import warpcam.dask as wdask

    n, rows = int(float(args.stars)), int(args.chunk_rows)
    n_chunks = -(-n // rows)
    n = n_chunks * rows
    store = Path(args.workdir) / "stars.zarr"
    cams = dask_cameras() if args.device == "cpu" else dask_cameras()[:1]  # GPU: 1e9 stars through one camera
    result = {"case": f"{n:.3g} synthetic stars (zarr, float32 (N, 3), w = 0 implicit, {rows} rows a chunk), "
              f"{len(cams)} cameras 8 deg 1024^2", "device": args.device, "cores": os.cpu_count(),
              "load_avg_at_start": os.getloadavg(), "disk_free_gb_before": shutil.disk_usage(args.workdir).free / 1e9}
    try:
        if args.device == "cpu":
            t = time.perf_counter()
            z = zarr.create_array(str(store), shape=(n, 3), chunks=(rows, 3), dtype="f4", compressors=None,
                                  overwrite=True)
            for i in range(n_chunks):
                z[i * rows:(i + 1) * rows] = star_chunk(args.seed, i, rows)
            result["generate_s"] = time.perf_counter() - t
            result["store_gb"] = sum(f.stat().st_size for f in store.rglob("*") if f.is_file()) / 1e9
        # single process: the same chunks, one engine call each, in this process
        t = time.perf_counter()
        counts = np.zeros(len(cams), np.int64)
        images = np.zeros((len(cams), 1024, 1024), np.float32)
        kept = []
        engine_s = 0.0
        for i in range(n_chunks):
            block = (np.asarray(zarr.open_array(str(store))[i * rows:(i + 1) * rows]) if args.device == "cpu"
                     else star_chunk(args.seed, i, rows))
            t_e = time.perf_counter()
            r = wdask.project_chunk(block, i * rows, cams, {"w": 0.0, "project": {"device": args.device},
                                                           "star_images": True, "sigma_px": 1.0,
                                                           "depth_images": False, "flux": None})
            engine_s += time.perf_counter() - t_e
            counts += r["counts"]
            images += r["star_images"]
            kept.append((r["camera_index"], r["point_index"]))
        result["single_process_s"] = time.perf_counter() - t
        result["single_process_engine_s"] = engine_s
        result["counts"] = counts.tolist()
        cam = np.concatenate([k[0] for k in kept])
        pidx = np.concatenate([k[1] for k in kept])
        ref_order = np.lexsort((pidx, cam))
        ref_digest = digest(counts, pidx[ref_order])
        if args.device != "cpu":
            result["note"] = "GPU: chunks generated on the host (not timed in engine_s), no store, no cluster"
            return
        x = da.from_zarr(str(store))
        for workers in (1, 2):
            with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                              silence_logs=40) as cluster, Client(cluster) as client:
                client.run(lambda: __import__("warpcam").project)  # workers import Warp before the clock starts
                res = wdask.project(x, cams, w=0.0, threads=1, star_images=True)
                t = time.perf_counter()
                c, imgs, cam_d, pidx_d = dask.compute(res.counts, res.star_images, res.camera_index,
                                                      res.point_index)
                el = time.perf_counter() - t
                order = np.lexsort((pidx_d, cam_d))
                diff = float(max(np.abs(a - b).max() for a, b in zip(imgs, images, strict=True)))
                entry = {"s": el, "counts_equal": bool(np.array_equal(c, counts)),
                         "visible_sets_equal": digest(c, pidx_d[order]) == ref_digest,
                         "image_max_abs_diff": diff,
                         "image_max": float(images.max())}
                if workers == 2:  # kill one worker process mid-run: its chunks are recomputed elsewhere
                    import psutil

                    res = wdask.project(x, cams, w=0.0, threads=1, star_images=True)
                    futs = client.compute([res.counts, *res.star_images, res.camera_index, res.point_index])
                    pids = client.run(os.getpid)
                    time.sleep(max(2.0, 0.4 * el))
                    victim = sorted(pids.values())[0]
                    psutil.Process(victim).kill()
                    out = client.gather(futs)
                    c2, imgs2, cam2, pidx2 = out[0], out[1:-2], out[-2], out[-1]
                    order2 = np.lexsort((pidx2, cam2))
                    diff2 = float(max(np.abs(a - b).max() for a, b in zip(imgs2, images, strict=True)))
                    entry["killed_worker"] = {
                        "killed_pid_after_s": max(2.0, 0.4 * el), "counts_equal": bool(np.array_equal(c2, counts)),
                        "visible_sets_equal": digest(c2, pidx2[order2]) == ref_digest,
                        "image_max_abs_diff": diff2}
                result[f"workers_{workers}"] = entry
                print(workers, entry, flush=True)
    finally:
        shutil.rmtree(store, ignore_errors=True)
        result["load_avg_at_end"] = os.getloadavg()
        write(args.device, f"dask_{n:.0e}".replace("+", ""), result)


# ------------------------------------------------------------------------------------------------------ plot
def plot(_args) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = device_dir("cpu")
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    hip = sorted(out.glob("scale_hipparcos_*.json"))
    if hip:
        r = json.loads(hip[-1].read_text())
        names = [k for k, v in r["methods"].items() if isinstance(v, dict)]
        vals = [r["methods"][k]["median_s"] for k in names]
        axes[0].bar(names, vals, color="#3b7dd8")
        axes[0].set_yscale("log")
        axes[0].set_ylabel("seconds (median)")
        axes[0].set_title(f"Hipparcos-2 x {r['methods']['brute']['n_cameras']} attitudes", fontsize=9)
        for i, v in enumerate(vals):
            axes[0].text(i, v, f"{v:.2f}", ha="center", va="bottom", fontsize=8)
        axes[0].tick_params(axis="x", labelsize=7)
    ter = out / "scale_terrain.json"
    if ter.exists():
        r = json.loads(ter.read_text())
        vals = [r["tiles_s_per_camera"], r["brute_s_per_camera"]]
        axes[1].bar(["tiles", "no tiles"], vals, color=["#3b7dd8", "#999999"])
        axes[1].set_ylabel("seconds per camera")
        axes[1].set_title(f"terrain {r['tiles']['n_points']:.2g} points, {r['tiles']['n_cameras']} cameras "
                          f"(tile build {r['tiles']['build_s']:.0f} s)", fontsize=9)
        for i, v in enumerate(vals):
            axes[1].text(i, v, f"{v:.3g}", ha="center", va="bottom", fontsize=8)
    dk = sorted(out.glob("scale_dask_*.json"))
    if dk:
        r = json.loads(dk[-1].read_text())
        names, vals = ["1 process"], [r["single_process_s"]]
        for w in (1, 2):
            if f"workers_{w}" in r:
                names.append(f"{w} worker(s)")
                vals.append(r[f"workers_{w}"]["s"])
        axes[2].bar(names, vals, color="#3b7dd8")
        axes[2].set_ylabel("seconds")
        axes[2].set_title(r["case"][:60], fontsize=8)
        for i, v in enumerate(vals):
            axes[2].text(i, v, f"{v:.1f}", ha="center", va="bottom", fontsize=8)
    fig.suptitle(f"benchmarks/scale.py on this {os.cpu_count()}-core CPU (shared, loaded)", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "scale.png", dpi=110)
    print("wrote", out / "scale.png")


# ----------------------------------------------------------------------------------------------------- stars
def stars_case(args) -> None:
    """10⁹ star directions (w = 0) on the GPU through one star tracker, ``compact=True``: the whole call timed with
    the device synchronised, and its visible set checked against a float64 PyTorch reference on the same data."""
    import torch

    import warpcam as wc

    n, dev = int(args.stars), args.device
    cam = orbit_cameras(7)[3]
    g = torch.Generator(device="cuda").manual_seed(args.seed)
    d = torch.empty((n, 4), dtype=torch.float32, device="cuda")
    step = 50_000_000
    for s in range(0, n, step):  # unit vectors, uniform on the sphere, generated in slices (no float64 copy)
        v = torch.randn((min(step, n - s), 3), generator=g, device="cuda")
        d[s:s + len(v), :3] = v / v.norm(dim=1, keepdim=True)
    d[:, 3] = 0.0

    def call():
        r = wc.project(d, cam, compact=True, device=dev)
        torch.cuda.synchronize()
        return r

    med, times, r = timed(call, args.repeats)
    idx = torch.as_tensor(r.point_index, device="cuda").long()  # the caller's kind: a torch tensor on the GPU
    P = torch.as_tensor(np.array(cam.P[:, :3]), dtype=torch.float64, device="cuda")
    ref = []
    for s in range(0, n, step):  # float64 reference: x = P[:, :3] d, inside the sensor, in front
        x = d[s:s + step, :3].double() @ P.T
        z = x[:, 2]
        u, v = x[:, 0] / z, x[:, 1] / z
        ok = (z > 0) & (u >= 0) & (u < cam.width) & (v >= 0) & (v < cam.height)
        ref.append(torch.nonzero(ok).flatten() + s)
    ref = torch.cat(ref)
    ours = torch.unique(idx)
    only_ours = ours[~torch.isin(ours, ref)]
    only_ref = ref[~torch.isin(ref, ours)]
    edge = []
    for k in torch.cat([only_ours, only_ref]).tolist()[:1000]:  # distance of each disagreement from the sensor edge
        x = P @ d[k, :3].double()
        u, v = float(x[0] / x[2]), float(x[1] / x[2])
        edge.append(min(abs(u), abs(v), abs(u - cam.width), abs(v - cam.height)))
    result = {"case": f"{n:.0e} synthetic star directions (w = 0, float32 (N, 4) on the GPU), one star tracker "
                      "20 deg 1024^2, wc.project(compact=True)",
              "device": dev, "n_stars": n, "median_s": med, "times_s": times, "visible": len(idx),
              "visible_float64_reference": len(ref), "only_warpcam": len(only_ours),
              "only_reference": len(only_ref), "indices_unique": len(ours) == len(idx),
              "disagreements_max_px_from_edge": max(edge, default=0.0),
              "Gstars_per_s": n / med / 1e9, "input_GB": d.numel() * 4 / 1e9}
    print(json.dumps({k: v for k, v in result.items() if k != "times_s"}), flush=True)
    write(dev, f"stars_{n:.0e}".replace("+", ""), result)


def main() -> int:
    if len(sys.argv) > 1 and sys.argv[1] == "_one":
        case, rest = sys.argv[2], sys.argv[3:]
        if case == "hipparcos":
            res = hipparcos_one(rest[0], int(rest[1]), rest[2], int(rest[3]))
        else:
            res = terrain_one(rest[0], rest[1], int(rest[2]), int(rest[3]))
        print(json.dumps(res))
        return 0
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("case", choices=["hipparcos", "terrain", "dask", "stars", "plot"])
    p.add_argument("--device", default="cpu", help="cpu or cuda (hipparcos, dask)")
    p.add_argument("--cameras", type=int, default=None)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--points", type=float, default=1e8)
    p.add_argument("--brute-cameras", type=int, default=100)
    p.add_argument("--stars", type=float, default=1e9)
    p.add_argument("--chunk-rows", type=int, default=10_000_000)
    p.add_argument("--seed", type=int, default=15)
    p.add_argument("--workdir", default="/tmp")
    p.add_argument("--keep", action="store_true", help="keep the terrain .npy")
    args = p.parse_args()
    if args.case == "hipparcos":
        args.cameras = args.cameras or 10_000
        hipparcos(args)
    elif args.case == "terrain":
        args.cameras = args.cameras or 100
        args.brute_cameras = min(args.brute_cameras, args.cameras)
        terrain(args)
    elif args.case == "dask":
        dask_case(args)
    elif args.case == "stars":
        stars_case(args)
    else:
        plot(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
