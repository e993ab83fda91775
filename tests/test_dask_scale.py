"""warpcam.dask: chunk-by-chunk results equal the single-process engine (zarr, .npy memory maps, a LocalCluster)."""

from __future__ import annotations

import dask
import dask.array as da
import numpy as np
import pytest
from scale_reference import assert_same, brute_force

import warpcam as wc
import warpcam.dask as wdask


def stars(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n, 3)).astype(np.float32)
    return v / np.linalg.norm(v, axis=1, keepdims=True)


CAMS = [wc.star_tracker_camera(30.0, 96, 64, 5.5, ra, dec, 10.0) for ra, dec in [(0, 0), (100, 60), (250, -89)]]


def test_directions_from_zarr_equal_the_engine(tmp_path):
    zarr = pytest.importorskip("zarr")
    v = stars(60000)
    z = zarr.open_array(str(tmp_path / "s.zarr"), mode="w", shape=v.shape, chunks=(7000, 3), dtype="f4")
    z[:] = v
    flux = da.from_array(np.random.default_rng(1).uniform(1, 100, len(v)), chunks=13000)
    r = wdask.project(da.from_zarr(str(tmp_path / "s.zarr")), CAMS, w=0.0, star_images=True, flux=flux,
                      sigma_px=1.3)
    counts, images = dask.compute(r.counts, r.star_images, scheduler="threads")
    full = np.hstack([v, np.zeros((len(v), 1), np.float32)])
    ref, _ = brute_force(full, CAMS)
    np.testing.assert_array_equal(counts, ref["counts"])
    assert_same(r.compute_compact(scheduler="threads"), ref)
    f = flux.compute()
    for m, img in enumerate(images):  # one splat of all the camera's stars: float32 rounding apart
        sel = ref["camera_index"] == m
        want = wc.splat_gaussians(ref["uv"][sel].astype(np.float64), f[ref["point_index"][sel]], 96, 64,
                                  sigma_px=1.3)
        np.testing.assert_allclose(img, want, rtol=1e-5, atol=1e-4 * want.max())
        assert want.sum() > 0


def test_points_from_npy_depth_images(tmp_path):
    rng = np.random.default_rng(2)
    pts = rng.uniform(-10, 10, (40000, 3))
    path = tmp_path / "p.npy"
    np.save(path, pts)
    cams = [wc.Camera.look_at([0, -40, 5 * k], [0, 0, 0], [0, 0, 1], wc.K_from_fov(40, 80, 60), 80, 60)
            for k in range(3)]
    r = wdask.project(wdask.points_from_npy(path, chunk_rows=9000), cams, depth_images=True, near=35.0)
    counts, depth = dask.compute(r.counts, r.depth_images, scheduler="sync")
    _, ref_depth = brute_force(pts, cams, near=35.0, zbuffer=True, return_depth_image=True)
    plain, _ = brute_force(pts, cams, near=35.0)
    np.testing.assert_array_equal(counts, plain["counts"])
    for a, b in zip(depth, ref_depth, strict=True):  # the minimum over chunks is the whole z-buffer's
        assert a.tobytes() == b.tobytes()
        assert np.isfinite(a).any()


def test_local_cluster_two_workers_equal_one_process():
    distributed = pytest.importorskip("distributed")
    v = stars(30000, seed=4)
    x = da.from_array(v, chunks=(5000, 3))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=40) as cluster, distributed.Client(cluster) as client:
        r = wdask.project(x, CAMS, w=0.0, threads=1)
        counts = client.compute(r.counts).result()
        compact = r.compute_compact()
    full = np.hstack([v, np.zeros((len(v), 1), np.float32)])
    ref, _ = brute_force(full, CAMS)
    np.testing.assert_array_equal(counts, ref["counts"])
    assert_same(compact, ref)


def test_bad_input():
    with pytest.raises(TypeError, match="Dask array"):
        wdask.project(np.zeros((4, 3)), CAMS)
    with pytest.raises(ValueError, match=r"\(N, 3\) or \(N, 4\)"):
        wdask.project(da.zeros((4, 5)), CAMS)
    with pytest.raises(ValueError, match="one image size"):
        wdask.project(da.zeros((4, 3)), [CAMS[0], wc.star_tracker_camera(20, 10, 10, 5.5, 0, 0, 0)], star_images=True)
    with pytest.raises(ValueError, match=r"radius_sigma · sigma_px = 80 px exceeds the kernel window"):
        wdask.project(da.zeros((4, 3)), CAMS, w=0.0, star_images=True, sigma_px=20.0)  # before any task runs
    with pytest.raises(ValueError, match=r"w is for \(N, 3\) points"):
        wdask.project(da.zeros((4, 4)), CAMS, w=0.0)  # (N, 4) rows carry their own w: not silently ignored


def test_chunks_of_unknown_size_are_refused_not_misnumbered():
    """A boolean selection leaves chunk sizes unknown (NaN): the rows' global indices cannot be known, so the
    call is refused (it numbered every chunk after the first from −2⁶³); with the sizes computed it equals the
    in-memory call on the same rows."""
    rng = np.random.default_rng(5)
    X = rng.normal(scale=4, size=(20_000, 3))
    cam = wc.Camera.look_at([0, -20, 2], [0, 0, 0], [0, 0, 1], wc.K_from_fov(50, 320, 240), 320, 240)
    a = da.from_array(X, chunks=3000)
    picked = a[a[:, 2] > 0]
    with pytest.raises(ValueError, match=r"unknown size.*compute_chunk_sizes"):
        wdask.project(picked, cam)
    picked.compute_chunk_sizes()
    with dask.config.set(scheduler="synchronous"):
        got = wdask.project(picked, cam).compute_compact()
    ref = wc.project(X[X[:, 2] > 0], cam, compact=True)
    np.testing.assert_array_equal(got.point_index, ref.point_index)
    np.testing.assert_array_equal(got.uv, ref.uv)


def test_without_dask_the_extra_is_named(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "dask", None)  # import dask raises ImportError, as without the extra
    monkeypatch.setitem(sys.modules, "dask.array", None)
    with pytest.raises(ModuleNotFoundError, match=r"pip install 'warpcam\[dask\]'"):
        wdask.project(np.zeros((3, 3)), wc.Camera(np.eye(3), np.eye(3), [0, 0, 0], 4, 4))
