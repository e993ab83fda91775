"""wc.project against the float64 geometry core: projection, culling masks, array kinds, chunks, threads."""

import numpy as np
import pytest
import warp as wp
from engine_reference import BITS, check_zbuffer, reference, zbuffer_reference
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies import intrinsics, rotations

import warpcam as wc
from warpcam.engine import zbands
from warpcam.index import plain_engine


def _random_camera(K, R, rng, inside_cloud: bool):
    C = rng.uniform(-0.3, 0.3, 3) if inside_cloud else -8.0 * R[2] + rng.uniform(-1, 1, 3)
    W, H = int(rng.integers(64, 4097)), int(rng.integers(64, 4097))
    K = K.copy()
    K[0, 2], K[1, 2] = rng.uniform(-0.2, 1.2) * W, rng.uniform(-0.2, 1.2) * H
    return wc.Camera(K, R, C, W, H)


def _mixed_points(rng, n=4000):
    """Points in a cloud (w = 1), homogeneous points at other scales, and unit directions (w = 0)."""
    X = rng.normal(size=(n, 3)) * 3
    Xh = np.hstack([X, np.ones((n, 1))])
    Xh[: n // 4] *= rng.uniform(-3, 3, (n // 4, 1))  # same points, other (also negative) homogeneous scales
    d = rng.normal(size=(n // 4, 3))
    Xh[-(n // 4):] = np.hstack([d / np.linalg.norm(d, axis=1, keepdims=True), np.zeros((n // 4, 1))])
    return Xh


def _check_against_reference(res_uv, res_depth, res_culled, X, cam, near=-np.inf, far=np.inf, margin=0.0,
                             uv_tol=1e-3):
    uv, depth, bits, edge = reference(X, cam, near, far, margin)
    vis = bits == 0
    away = edge > 1e-4
    T = X[:, 3] if X.shape[1] == 4 else np.ones(len(X))
    if near > -np.inf or far < np.inf:
        dz = np.minimum(np.abs(depth - near), np.abs(depth - far))
        away &= (T == 0) | (dz > 1e-6 * np.maximum(1, np.abs(depth)))
    np.testing.assert_array_equal(res_culled[away], bits[away])
    both = vis & (res_culled == 0)
    assert np.abs(res_uv[both] - uv[both]).max(initial=0) < uv_tol
    np.testing.assert_allclose(res_depth[both], depth[both], rtol=2e-7, atol=1e-30)
    assert np.all(np.isfinite(res_uv)) and np.all(np.isfinite(res_depth))


@settings(max_examples=40)
@given(intrinsics(), rotations(), st.integers(0, 2**32 - 1), st.booleans(), st.sampled_from([np.float32, np.float64]))
def test_random_cameras_match_reference(K, R, seed, inside, dtype):
    rng = np.random.default_rng(seed)
    cam = _random_camera(K, R, rng, inside)
    X = _mixed_points(rng).astype(dtype)
    r = wc.project(X, cam, device="cpu")
    _check_against_reference(r.uv[0], r.depth[0], r.culled[0], X.astype(np.float64), cam)


def test_many_cameras_negative_scale_P_stack(device):
    rng = np.random.default_rng(1)
    cams = [_random_camera(wc.K_from_params(900, 950, 0, 0, 5), wc.R_from_euler(rng.uniform(-3, 3, 3), "xyz"),
                           rng, inside_cloud=bool(i % 2)) for i in range(7)]
    Ps = np.stack([c.P * s for c, s in zip(cams, [1, -1, 3e-4, -2e5, 1, -7, 0.5], strict=True)])
    sizes = np.array([[c.width, c.height] for c in cams])
    X = _mixed_points(rng, 6000).astype(np.float32)
    r = wc.project(X, Ps, image_size=sizes, device=device, near=0.5, far=12.0, margin_px=3.0)
    for m, cam in enumerate(cams):
        _check_against_reference(r.uv[m], r.depth[m], r.culled[m], X.astype(np.float64), cam, 0.5, 12.0, 3.0)


def test_mirrored_P_culls_like_the_geometry_core():
    """A P whose M has det < 0 (a mirrored camera, or P at negative scale): the front is sign(det M)·m³."""
    cam = wc.Camera(wc.K_from_params(500, 500, 320, 240), np.eye(3), [0, 0, 0], 640, 480)
    P_mirror = np.diag([-1.0, 1.0, 1.0]) @ cam.P + np.outer([640, 0, 0], cam.P[2])  # u → 640 − u
    X = np.random.default_rng(2).normal(size=(2000, 3)) * [1, 1, 5]
    r = wc.project(X, P_mirror, image_size=(640, 480), device="cpu")
    front = wc.depth_from_P(P_mirror, X) > 0
    np.testing.assert_array_equal((r.culled[0] & BITS["behind"]) == 0, front)


def test_principal_plane_points_never_visible_and_finite(device):
    cam = wc.Camera(wc.K_from_params(500, 500, 320, 240), np.eye(3), [0, 0, 0], 640, 480)
    X = np.array([[1.0, 2.0, 0.0], [0.0, 0.0, 0.0], [1e-30, 0.0, 1e-40], [0.0, 0.0, 1.0]], np.float32)
    r = wc.project(X, cam, device=device)
    culled = np.asarray(r.culled)[0]
    assert culled[0] & BITS["behind"] and culled[1] & BITS["behind"]
    assert not r.visible[0][:3].any() and bool(r.visible[0][3])
    assert np.all(np.isfinite(np.asarray(r.uv))) and np.all(np.isfinite(np.asarray(r.depth)))


def test_orthographic_camera(device):
    rng = np.random.default_rng(3)
    R = wc.R_from_euler([20, -30, 110], "xyz", degrees=True)
    cam = wc.OrthographicCamera(wc.K_from_params(80, 60, 400, 300, 2), R, [1, 2, 3], 800, 600)
    X = np.vstack([rng.normal(size=(3000, 3)) * 6, [[0.0, 0.0, 1.0]]])
    Xh = np.hstack([X, np.ones((len(X), 1))])
    Xh[-1, 3] = 0.0  # a direction: no finite image in an affine camera
    r = wc.project(Xh, cam, device=device, near=0.1)
    _check_against_reference(np.asarray(r.uv)[0], np.asarray(r.depth)[0], np.asarray(r.culled)[0], Xh, cam, 0.1)
    # the affine P itself is consistent with the reference
    np.testing.assert_allclose(wc.project_points(cam.P, X), reference(X, cam)[0], atol=1e-9)
    assert abs(abs(wc.center_from_P(cam.P)[:3] @ R[2]) - 1.0) < 1e-12  # the center at infinity: ±direction


def test_affine_P_stack_is_refused_with_pointer():
    cam = wc.OrthographicCamera(np.eye(3), np.eye(3), [0, 0, 0], 10, 10)
    with pytest.raises(ValueError, match="OrthographicCamera"):
        wc.project(np.zeros((1, 3)), cam.P, image_size=(10, 10), device="cpu")


def test_threads_and_chunks_give_identical_results():
    rng = np.random.default_rng(4)
    cams = [wc.Camera.look_at(rng.normal(size=3) * 10, [0, 0, 0], [0, 0, 1], wc.K_from_fov(60, 320, 240), 320, 240)
            for _ in range(3)]
    X = rng.normal(size=(50_001, 3)).astype(np.float32)
    a = wc.project(X, cams, device="cpu", threads=1, zbuffer=True)
    b = wc.project(X, cams, device="cpu", threads=2, chunk_size=7_777, zbuffer=True)
    for f in ("uv", "depth", "culled"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    ca = wc.project(X, cams, device="cpu", compact=True)
    cb = wc.project(X, cams, device="cpu", compact=True, chunk_size=4_096, progress=False)
    for f in ("camera_index", "point_index", "uv", "depth", "counts", "offsets"):
        np.testing.assert_array_equal(getattr(ca, f), getattr(cb, f))


@pytest.mark.parametrize("threads", [1, 2])
def test_every_cpu_kernel_in_one_process(threads, monkeypatch):
    """The four CPU kernels ((N, 3) / (N, 4) × float32 / float64, built from one closure) each project right in the
    same process, strided input views included, and slicing at MAX_SLICE points changes nothing."""
    from warpcam.engine import launch

    rng = np.random.default_rng(11)
    cam = _random_camera(wc.K_from_params(700, 650, 0, 0, 3), wc.R_from_euler([10, 20, 30], "xyz", degrees=True),
                         rng, inside_cloud=False)
    Xh = _mixed_points(rng, 9000)
    wide = np.hstack([Xh, rng.normal(size=(len(Xh), 2))])
    results = []
    for dtype in (np.float32, np.float64):
        # (N, 3) w = 1, (N, 4) contiguous, and (N, 4) as a strided view of a wider array
        for x in (Xh[Xh[:, 3] == 1, :3].astype(dtype), Xh.astype(dtype), wide.astype(dtype)[:, :4]):
            r = wc.project(x, cam, device="cpu", threads=threads)
            _check_against_reference(r.uv[0], r.depth[0], r.culled[0], np.asarray(x, np.float64), cam)
            results.append(r)
    monkeypatch.setattr(launch, "MAX_SLICE", 1000)
    r = wc.project(Xh.astype(np.float32), [cam, cam], device="cpu", threads=threads)
    np.testing.assert_array_equal(r.uv[1], results[1].uv[0])
    np.testing.assert_array_equal(r.culled[1], results[1].culled[0])


@pytest.mark.parametrize("with_body", [False, True])
@pytest.mark.parametrize(("per_thread", "n"), [(1, 5000), (2, 5000), (2, 5001)])
def test_gpu_layout_kernels_match_reference_on_cpu(with_body, per_thread, n):
    """The CUDA kernels (camera rows staged in shared memory, one or two points a thread, or one camera by value)
    are plain Warp: run them on the CPU against the same reference, body occlusion included, so their code is
    checked where no GPU is (with an odd N the last thread of the two-point kernel has one point)."""
    from warpcam.engine import kernels
    from warpcam.engine.cameras import camera_data, camera_rows, camera_specs, camera_struct

    rng = np.random.default_rng(12)
    cams = [_random_camera(wc.K_from_params(800, 820, 0, 0, 2), wc.R_from_euler(rng.uniform(-3, 3, 3), "xyz"), rng,
                           inside_cloud=False) for _ in range(3)]
    X = _mixed_points(rng, n)
    body = wc.Ellipsoid.sphere([0.5, 0.0, 0.0], 1.0) if with_body else None
    table = camera_data(camera_specs(cams), None, None, 0.0, body, None)
    pts = wp.array(X.astype(np.float32), dtype=wp.vec4, device="cpu")
    uv = wp.empty((3, n), dtype=wp.vec2, device="cpu")
    depth = wp.empty((3, n), dtype=wp.float32, device="cpu")
    culled = wp.empty((3, n), dtype=wp.uint8, device="cpu")
    rows, rows32 = (wp.array(r, device="cpu") for r in camera_rows(table))  # one thread per block on the CPU
    uv.fill_(7.0)
    culled.fill_(77)
    wp.launch_tiled(kernels.project_table_kernels[(with_body, per_thread)], dim=[-(-n // per_thread)],
                    inputs=[pts, rows, rows32, n], outputs=[uv, depth, culled], block_dim=1, device="cpu")
    dense = wc.project(X.astype(np.float32), cams, device="cpu", body=body)  # the CPU kernel
    for m, cam in enumerate(cams):
        one = [wp.empty((1, n), dtype=t, device="cpu") for t in (wp.vec2, wp.float32, wp.uint8)]
        wp.launch(kernels.project_camera_kernel, dim=n, inputs=[pts, camera_struct(table[m])], outputs=one,
                  device="cpu")
        for got in ((uv.numpy()[m], depth.numpy()[m], culled.numpy()[m]), [o.numpy()[0] for o in one]):
            np.testing.assert_array_equal(got[2], dense.culled[m])
            both = got[2] == 0
            np.testing.assert_allclose(got[0][both], dense.uv[m][both], atol=1e-3)
            if not with_body:
                _check_against_reference(*got, X.astype(np.float32).astype(np.float64), cam)


def _fresh_cached_launches(seed: int):
    """An empty cache of the plain CUDA call's recorded launches (launch._cached_launch), and two random cameras
    outside a point cloud with their camera_data table: ``(rng, cams, table)``."""
    from warpcam.engine import launch
    from warpcam.engine.cameras import camera_data, camera_specs

    rng = np.random.default_rng(seed)
    cams = [_random_camera(wc.K_from_params(700, 720, 1, 3, 4), wc.R_from_euler(rng.uniform(-3, 3, 3), "xyz"), rng,
                           inside_cloud=False) for _ in range(2)]
    launch._CUDA_LOCAL.__dict__.clear()
    return rng, cams, camera_data(camera_specs(cams), None, None, 0.0, None, None)


@pytest.mark.parametrize("block_dim", [1, 128])
def test_cached_launch_sets_every_parameter_and_keeps_no_array(block_dim):
    """The plain CUDA call's recorded launches (launch._cached_launch), run here on the CPU: a second call with
    other points, cameras, size and outputs writes what a fresh launch writes (the float64 reference), a point
    type of its own gets its own launch, and the cache holds no reference to a call's arrays afterwards."""
    import gc
    import weakref

    from warpcam.engine import kernels, launch
    from warpcam.engine.cameras import camera_struct

    rng, cams, table = _fresh_cached_launches(31)
    refs = []
    for k, (n, dtype, vec) in enumerate([(3000, np.float32, wp.vec3), (1234, np.float32, wp.vec3),
                                          (2000, np.float64, wp.vec3d), (777, np.float32, wp.vec3)]):
        X = _mixed_points(rng, n)[:, :3].astype(dtype)
        cam = cams[k % 2]
        pts = wp.array(X, dtype=vec, device="cpu")
        outs = [wp.empty((1, n), dtype=t, device="cpu") for t in (wp.vec2, wp.float32, wp.uint8)]
        launch._cached_launch(kernels.project_camera_kernel, pts, [n],
                              [pts, camera_struct(table[k % 2]), *outs], block_dim, "cpu")
        _check_against_reference(outs[0].numpy()[0], outs[1].numpy()[0], outs[2].numpy()[0],
                                 X.astype(np.float64), cam)
        refs += [weakref.ref(a) for a in (pts, *outs)]
        del pts, outs
    assert len(launch._CUDA_LOCAL.__dict__) == 2  # one recorded launch per point type
    gc.collect()
    assert all(r() is None for r in refs)


def test_cached_launch_leaves_the_recording_calls_arrays_as_they_are():
    """Warp keeps each array's packed descriptor on the array (``array.__ctype__()``) and a recorded launch packs
    that very object, so the plain CUDA call's recorded launch (launch._cached_launch, run here on the CPU), whose
    descriptors later calls rewrite in place, must hold copies. Found on the H100: a Projector's reused outputs,
    recorded by the first plain call in the process, were re-aimed at a later call's outputs, and its replays
    wrote there. Here: after a second call into other arrays, a plain ``wp.launch`` into the first call's arrays
    writes them (the float64 reference) and leaves the second call's as they were."""
    from warpcam.engine import kernels, launch
    from warpcam.engine.cameras import camera_struct

    rng, cams, table = _fresh_cached_launches(41)
    calls = []
    for k, n in enumerate((2000, 1500)):
        X = _mixed_points(rng, n)[:, :3].astype(np.float32)
        pts = wp.array(X, dtype=wp.vec3, device="cpu")
        outs = [wp.empty((1, n), dtype=t, device="cpu") for t in (wp.vec2, wp.float32, wp.uint8)]
        launch._cached_launch(kernels.project_camera_kernel, pts, [n], [pts, camera_struct(table[k]), *outs], 1,
                              "cpu")
        calls.append((X, pts, outs))
    (X0, pts0, outs0), (_, _, outs1) = calls
    for a in (pts0, *outs0):
        assert a.__ctype__().data == a.ptr and tuple(a.__ctype__().shape[:a.ndim]) == a.shape
    second = [o.numpy().copy() for o in outs1]
    for o in outs0:
        o.zero_()
    wp.launch(kernels.project_camera_kernel, dim=len(X0), inputs=[pts0, camera_struct(table[0]), *outs0],
              device="cpu")
    _check_against_reference(*(o.numpy()[0] for o in outs0), X0.astype(np.float64), cams[0])
    for o, before in zip(outs1, second, strict=True):
        np.testing.assert_array_equal(o.numpy(), before)


@pytest.mark.parametrize("per_thread", [1, 2])
def test_cached_table_launch_rewrites_arrays_counts_and_tables_in_place(per_thread):
    """The plain CUDA call's recorded table-kernel launch (launch._cached_launch: array descriptors rewritten in
    place, the count and the camera tables set when they change), run here on the CPU with one thread a block:
    calls that change N, the cameras, the point type and write into row views of larger outputs (a data pointer
    that is not the allocation's) each equal the CPU engine's result, and rows outside the view stay untouched."""
    from warpcam.engine import kernels, launch
    from warpcam.engine.cameras import camera_data, camera_rows, camera_specs

    rng = np.random.default_rng(37)
    kernel = kernels.project_table_kernels[(False, per_thread)]
    launch._CUDA_LOCAL.__dict__.clear()
    for n, dtype, vec, m0 in [(3001, np.float32, wp.vec4, 1), (1500, np.float32, wp.vec4, 0),
                              (2222, np.float64, wp.vec4d, 2), (999, np.float32, wp.vec4, 1)]:
        cams = [_random_camera(wc.K_from_params(600, 640, 0.5, 2, 3), wc.R_from_euler(rng.uniform(-3, 3, 3), "xyz"),
                               rng, inside_cloud=False) for _ in range(3)]
        table = camera_data(camera_specs(cams), None, None, 0.0, None, None)
        rows, rows32 = (wp.array(r, device="cpu") for r in camera_rows(table))
        X = _mixed_points(rng, n).astype(dtype)
        pts = wp.array(X, dtype=vec, device="cpu")
        outs = [wp.full((5, n), value, dtype=t, device="cpu")
                for t, value in ((wp.vec2, wp.vec2(7.0, 7.0)), (wp.float32, 7.0), (wp.uint8, 77))]
        group = [o[m0:m0 + 3] for o in outs]
        launch._cached_launch(kernel, pts, [-(-n // per_thread), 1], [pts, rows, rows32, n, *group], 1, "cpu")
        dense = wc.project(X, cams, device="cpu")
        uv, depth, culled = (o.numpy() for o in outs)
        np.testing.assert_array_equal(culled[m0:m0 + 3], dense.culled)
        both = dense.culled == 0
        np.testing.assert_allclose(uv[m0:m0 + 3][both], dense.uv[both], atol=1e-3)
        np.testing.assert_allclose(depth[m0:m0 + 3][both], dense.depth[both], rtol=1e-6)
        others = [r for r in range(5) if not m0 <= r < m0 + 3]
        assert (culled[others] == 77).all() and (depth[others] == 7.0).all()
    assert len(launch._CUDA_LOCAL.__dict__) == 2  # one recorded launch per point type


def test_compaction_matches_nonzero_order(device):
    rng = np.random.default_rng(5)
    cams = [wc.Camera.look_at(rng.normal(size=3) * 5, [0, 0, 0], [0, 0, 1], wc.K_from_fov(70, 200, 100), 200, 100)
            for _ in range(4)]
    X = rng.normal(size=(20_000, 3))
    dense = wc.project(X, cams, device=device)
    c = wc.project(X, cams, device=device, compact=True)
    vis = np.asarray(dense.culled) == 0
    cam_i, pt_i = np.nonzero(vis)
    np.testing.assert_array_equal(np.asarray(c.camera_index), cam_i)
    np.testing.assert_array_equal(np.asarray(c.point_index), pt_i)
    np.testing.assert_array_equal(np.asarray(c.uv), np.asarray(dense.uv)[cam_i, pt_i])
    np.testing.assert_array_equal(np.asarray(c.depth), np.asarray(dense.depth)[cam_i, pt_i])
    np.testing.assert_array_equal(c.counts, vis.sum(axis=1))
    np.testing.assert_array_equal(c.offsets, np.concatenate([[0], np.cumsum(vis.sum(axis=1))]))


@pytest.mark.parametrize("split", [{}, {"threads": 2, "chunk_size": 7_777}, {"threads": 2, "margin_px": 6.0}])
def test_zbuffer_matches_sort_reference(device, split):
    """Against a lexsort over (pixel, depth, index); also with several threads (CPU point lanes and bands),
    chunks (CUDA: winners from earlier chunks) and a margin (visible points off the sensor have no pixel and
    stay visible)."""
    if device != "cpu" and "threads" in split:
        split = {k: v for k, v in split.items() if k != "threads"}
    margin = split.get("margin_px", 0.0)
    rng = np.random.default_rng(6)
    cams = [wc.Camera.look_at([0, -6, 1], [0, 0, 0], [0, 0, 1], wc.K_from_fov(60, 64, 48), 64, 48),
            wc.Camera.look_at([5, 1, 2], [0, 0, 0], [0, 0, 1], wc.K_from_fov(40, 40, 30), 40, 30),
            wc.Camera.look_at([1, 4, -3], [0, 0, 0], [0, 0, 1], wc.K_from_fov(50, 320, 240), 320, 240)]  # two bands
    X = rng.normal(size=(30_000, 3))
    X[::7] = X[::7 - 1][: len(X[::7])]  # exact duplicates: ties broken by index
    Xh = np.hstack([X, np.ones((len(X), 1))])
    d = rng.normal(size=(500, 3))
    Xh = np.vstack([Xh, np.hstack([d, np.zeros((500, 1))])])  # stars: behind any point in their pixel
    plain = wc.project(Xh, cams, device=device, margin_px=margin)
    z = wc.project(Xh, cams, device=device, zbuffer=True, return_depth_image=True, **split)
    np.testing.assert_array_equal(np.asarray(wc.project(Xh, cams, device=device, zbuffer=True, **split).culled),
                                  np.asarray(z.culled))
    ref = zbuffer_reference(Xh, plain, cams)
    assert margin == 0.0 or all(r[2] > 0 for r in ref)
    check_zbuffer(z, plain, ref)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 6000), threads=st.integers(1, 3),
       shift=st.sampled_from([0, 2, 6, 9, 16]), span=st.sampled_from([3, 9, 16]), sizes=st.lists(
           st.tuples(st.integers(1, 300), st.integers(1, 120)), min_size=1, max_size=3),
       spread=st.sampled_from([0.05, 1.0, 4.0]), depth_image=st.booleans())
def test_cpu_zbuffer_bands_match_sort_reference(seed, n, threads, shift, span, sizes, spread, depth_image):
    """The CPU z-buffer's bands, lanes and pages against the lexsort reference: bands of one pixel to many rows,
    bins of many pages (up to 6000 points in one band) and of none, sparse and dense bands (a point cloud of
    every spread), ties (duplicated points), directions; up to three lanes of points, bands shared out over
    up to three tasks."""
    rng = np.random.default_rng(seed)
    cams = [wc.Camera.look_at(rng.normal(size=3) * 2 + [0, -6, 0], [0, 0, 0], [0, 0, 1],
                              wc.K_from_fov(rng.uniform(20, 90), w, h), w, h) for w, h in sizes]
    X = rng.normal(size=(n, 3)) * spread
    X[rng.integers(0, n, n // 5)] = X[rng.integers(0, n, n // 5)]  # duplicates
    Xh = np.hstack([X, np.ones((n, 1))])
    stars = rng.random(n) < 0.1
    Xh[stars, 3] = 0.0
    plain = wc.project(Xh, cams, device="cpu")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(zbands, "ZBAND_SHIFT", shift)
        mp.setattr(zbands, "ZSPAN", span)
        mp.setattr(zbands, "ZLANE_POINTS", 64)  # up to 3 lanes of points
        z = wc.project(Xh, cams, device="cpu", zbuffer=True, return_depth_image=depth_image, threads=threads)
    check_zbuffer(z, plain, zbuffer_reference(Xh, plain, cams))


def test_cpu_zbuffer_refuses_too_many_points(monkeypatch):
    monkeypatch.setattr(zbands, "MAX_ZBUFFER_POINTS", 100)
    cam = wc.Camera.look_at([0, -6, 0], [0, 0, 0], [0, 0, 1], wc.K_from_fov(60, 64, 48), 64, 48)
    X = np.random.default_rng(0).normal(size=(101, 3))
    with pytest.raises(ValueError, match="CPU z-buffer takes at most 100 points a call, got 101"):
        wc.project(X, cam, device="cpu", zbuffer=True)
    assert wc.project(X[:100], cam, device="cpu", zbuffer=True).visible.any()


def test_warp_arrays_in_warp_arrays_out(device):
    X = np.random.default_rng(7).normal(size=(1000, 3)).astype(np.float32)
    X[:, 2] += 5
    cam = wc.Camera(wc.K_from_params(100, 100, 50, 50), np.eye(3), [0, 0, 0], 100, 100)
    dev = "cuda:0" if device == "cuda" else "cpu"
    Xw = wp.array(X, dtype=wp.vec3, device=dev)
    r = wc.project(Xw, cam)
    assert isinstance(r.uv, wp.array) and str(r.uv.device) == dev and r.uv.shape == (1, 1000, 2)
    uv, _, bits, _ = reference(X.astype(np.float64), cam)
    vis = bits == 0
    np.testing.assert_allclose(r.uv.numpy()[0][vis], uv[vis], atol=1e-3)
    np.testing.assert_array_equal(r.culled.numpy()[0], bits)
    r2 = wc.project(wp.array(X, dtype=wp.float32, device=dev), cam)  # (N, 3) float32 Warp array
    np.testing.assert_array_equal(r2.culled.numpy()[0], bits)
    np.testing.assert_array_equal(r2.visible.numpy()[0], vis)


def test_empty_inputs_and_single_point(device):
    cam = wc.Camera(wc.K_from_params(100, 100, 50, 50), np.eye(3), [0, 0, 0], 100, 100)
    r = wc.project(np.zeros((0, 3)), cam, device=device)
    assert np.asarray(r.uv).shape == (1, 0, 2) and np.asarray(r.culled).shape == (1, 0)
    r = wc.project(np.zeros((5, 4)) + np.array([0, 0, 1, 1]), [], device=device)
    assert np.asarray(r.uv).shape == (0, 5, 2)
    r = wc.project([[0.0, 0.0, 2.0]], cam, device=device)
    np.testing.assert_allclose(np.asarray(r.uv)[0, 0], [50, 50])
    assert bool(np.asarray(r.visible)[0, 0])
    c = wc.project(np.zeros((0, 3)), cam, device=device, compact=True)
    assert np.asarray(c.point_index).shape == (0,) and c.counts.tolist() == [0]


def test_nan_inf_points_are_flagged_never_propagated(device):
    cam = wc.Camera(wc.K_from_params(100, 100, 50, 50), np.eye(3), [0, 0, 0], 100, 100)
    X = np.array([[np.nan, 0, 1, 1], [0, np.inf, 1, 1], [0, 0, 1, -np.inf], [0, 0, 0, 0], [0, 0, 1, 1]], np.float64)
    r = wc.project(X, cam, device=device, zbuffer=True, compact=False)
    culled = np.asarray(r.culled)[0]
    assert culled[:4].tolist() == [BITS["invalid"]] * 4 and culled[4] == 0
    assert np.all(np.isfinite(np.asarray(r.uv))) and np.all(np.isfinite(np.asarray(r.depth)))


@pytest.mark.parametrize("w", [1e-50, 1e-310, -1e-45])
def test_a_w_below_float32s_range_is_a_far_point_not_a_direction(device, w):
    """float64 (x, y, z, w) with 0 < |w| < float32's smallest: a point |x / w| ≥ 1e38 away, beyond the float32
    outputs, not a direction (w rounded to 0): never visible, with or without a far plane — as a float64
    reference says (its depth overflows float32) and as PointTiles, which places it at x / w, culls it."""
    cam = wc.Camera.look_at([0, -10, 0], [0, 0, 0], [0, 0, 1], wc.K_from_fov(40, 64, 48), 64, 48)
    X = np.array([[0.01, 1.0, 0.005, w], [0.01, 1.0, 0.005, 0.0], [0.01, 1.0, 0.005, 1.0]])  # ahead (+y)
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        depth = (cam.R @ (X[:, :3] / X[:, 3:] - cam.C).T)[2]  # rows 0, 1: beyond float32, or no point
    assert abs(depth[0]) > np.finfo(np.float32).max
    for kw in ({}, {"far": 100.0}):
        r = wc.project(X, cam, device=device, **kw)
        vis = np.asarray(r.visible)[0]
        assert vis.tolist() == [False, True, True]  # the direction and the near point are seen
        assert np.asarray(r.culled)[0, 0] & (BITS["outside"] | BITS["behind"])
    with plain_engine():
        dense = wc.project(X, cam, device=device, compact=True, far=100.0)
    tiles = wc.PointTiles(X[[0, 2]], points_per_tile=1).project([cam], far=100.0, device=device)
    assert tiles.point_index.tolist() == [1] and dense.point_index.tolist() == [1, 2]


@pytest.mark.parametrize(("points", "exc", "match"), [
    (np.zeros((5, 2)), ValueError, r"\(N, 3\) or \(N, 4\)"),
    (np.zeros((5, 3, 1)), ValueError, r"\(N, 3\) or \(N, 4\)"),
    (np.zeros((5, 3), np.longdouble), TypeError, "float32 or float64"),
    (np.zeros((5, 3), complex), TypeError, "float32 or float64"),
    (np.zeros((5, 3), bool), TypeError, "float32 or float64"),
    ("points", TypeError, "numeric"),
])
def test_bad_points(points, exc, match):
    cam = wc.Camera(np.eye(3), np.eye(3), [0, 0, 0], 10, 10)
    with pytest.raises(exc, match=match):
        wc.project(points, cam, device="cpu")
    with pytest.raises(exc, match=match):
        wc.Projector(cam, device="cpu")(points)


@pytest.mark.parametrize("dtype", [">f8", ">f4", "<f2", ">f2", ">i4", "<u2"])
def test_points_of_other_byte_orders_and_exact_dtypes_are_converted(dtype):
    """Big-endian floats (FITS catalogs), float16 and integers project as their exact native float32/float64
    values, through every path: ``project`` (dense, compact, z-buffer), ``Projector`` and ``warpcam.dask``."""
    import dask
    import dask.array as da

    from warpcam.dask import project as project_dask

    rng = np.random.default_rng(3)
    cams = [wc.Camera.look_at(c, [0, 0, 0], [0, 0, 1], wc.K_from_fov(60, 64, 48), 64, 48)
            for c in ([0, -30, 5], [4, -25, -3])]
    X = np.round(rng.normal(scale=8, size=(3000, 3))).astype(dtype)
    native = X.astype(np.float64 if np.dtype(dtype).kind in "iu" else
                      np.float32 if np.dtype(dtype).itemsize <= 4 else np.float64)
    assert not (X.dtype.isnative and X.dtype == native.dtype)
    for kw in ({}, {"compact": True}, {"zbuffer": True}):
        ref = wc.project(native, cams, device="cpu", **kw)
        for got in (wc.project(X, cams, device="cpu", **kw), wc.Projector(cams, device="cpu")(X, **kw)):
            for name in ("uv", "depth", "culled", "point_index", "counts"):
                if hasattr(ref, name):
                    np.testing.assert_array_equal(np.asarray(getattr(got, name)), np.asarray(getattr(ref, name)))
    with dask.config.set(scheduler="synchronous"):
        lazy = project_dask(da.from_array(X, chunks=700), cams).compute_compact()
    ref = wc.project(native, cams, device="cpu", compact=True)
    np.testing.assert_array_equal(lazy.point_index, ref.point_index)
    np.testing.assert_array_equal(lazy.uv, ref.uv)


@pytest.mark.parametrize(("kwargs", "exc", "match"), [
    ({"device": "tpu"}, ValueError, "device"),
    ({"device": 3}, TypeError, "device"),
    ({"near": [1, 2]}, ValueError, "near"),
    ({"near": 5, "far": 1}, ValueError, "near must not exceed far"),
    ({"margin_px": -1}, ValueError, "margin_px"),
    ({"body": "earth"}, TypeError, "Ellipsoid"),
    ({"chunk_size": 0}, ValueError, "chunk_size"),
    ({"return_depth_image": True}, ValueError, "zbuffer"),
    ({"threads": 0}, ValueError, "threads"),
])
def test_bad_options(kwargs, exc, match):
    cam = wc.Camera(np.eye(3), np.eye(3), [0, 0, 0], 10, 10)
    with pytest.raises(exc, match=match):
        wc.project(np.zeros((3, 3)), cam, **kwargs)


def test_bad_cameras():
    with pytest.raises(ValueError, match=r"\(M, 3, 4\)"):
        wc.project(np.zeros((3, 3)), np.zeros((2, 4, 4)), image_size=(4, 4), device="cpu")
    with pytest.raises(ValueError, match="image_size"):
        wc.project(np.zeros((3, 3)), np.eye(3, 4), device="cpu")
    with pytest.raises(ValueError, match="rank 3"):
        wc.project(np.zeros((3, 3)), np.zeros((3, 4)), image_size=(4, 4), device="cpu")
    with pytest.raises(ValueError, match="image_size must be"):
        wc.project(np.zeros((3, 3)), np.stack([np.eye(3, 4)] * 2), image_size=np.ones((3, 2)), device="cpu")


def test_out_reuses_buffers_and_checks_them():
    rng = np.random.default_rng(8)
    cam = wc.Camera.look_at([0, -5, 0], [0, 0, 0], [0, 0, 1], wc.K_from_fov(60, 320, 240), 320, 240)
    X1, X2 = rng.normal(size=(2, 10_000, 3))
    first = wc.project(X1, cam, device="cpu")
    uv_buffer = first.uv
    again = wc.project(X2, cam, device="cpu", out=first)
    assert again.uv is uv_buffer
    fresh = wc.project(X2, cam, device="cpu")
    np.testing.assert_array_equal(again.uv, fresh.uv)
    np.testing.assert_array_equal(again.culled, fresh.culled)
    with pytest.raises(ValueError, match="shapes"):
        wc.project(X2[:10], cam, device="cpu", out=first)
    with pytest.raises(TypeError, match="Projection"):
        wc.project(X2, cam, device="cpu", out=np.zeros(3))


def test_camera_spans_split_where_warp_row_strides_wrap():
    """Warp packs an array's strides into int32s: an (M, N) vec2 output's camera rows, 8·N bytes apart, wrap from
    N = 2²⁸ on (the descriptor below: no memory behind it). There the kernels over (M, N) outputs go one camera a
    launch, into (1, N) views whose addresses Python computes; below, and for one camera, all in one launch."""
    from warpcam.engine.arrays import camera_spans, camera_views

    wide = wp.array(ptr=1 << 20, shape=(3, 1 << 28), dtype=wp.vec2, device="cpu")
    assert wide.strides[0] == 1 << 31 and wide.__ctype__().strides[0] != 1 << 31  # wrapped in the kernel's view
    assert camera_spans(wide) == [(0, 1), (1, 2), (2, 3)]
    row = camera_views([wide], 2, 3)[0]
    assert row.shape == (1, 1 << 28) and row.ptr == wide.ptr + 2 * (1 << 31)
    narrow = wp.array(ptr=1 << 20, shape=(3, (1 << 28) - 1), dtype=wp.vec2, device="cpu")
    assert narrow.__ctype__().strides[0] == narrow.strides[0] and camera_spans(narrow) == [(0, 3)]
    assert camera_views([narrow], 0, 3)[0] is narrow
    assert camera_spans(wp.array(ptr=1 << 20, shape=(1, 1 << 30), dtype=wp.vec2, device="cpu")) == [(0, 1)]
    # NumPy arrays (host outputs) by the same stride (a view with nothing behind it, never read)
    host = np.lib.stride_tricks.as_strided(np.zeros(1, np.float32), shape=(2, 1 << 28, 2), strides=(8 << 28, 8, 4))
    assert camera_spans(host) == [(0, 1), (1, 2)]


def test_rows_past_int32_strides_go_one_camera_a_launch(device, monkeypatch):
    """With the row-stride limit lowered to 8 · 4096 bytes every kernel over (M, N) outputs goes one camera a
    launch (CUDA: the projection's table kernel, the z-buffer's three passes; both devices: the compaction of a
    z-buffered result, whose camera index then comes from the launch): the plain projection against the float64
    reference, the z-buffer and its depth images against the lexsort reference, its compaction against the
    reference's visible points."""
    from warpcam.engine import arrays

    rng = np.random.default_rng(11)
    cams = [wc.Camera.look_at([0, -6, 1], [0, 0, 0], [0, 0, 1], wc.K_from_fov(60, 64, 48), 64, 48),
            wc.Camera.look_at([5, 1, 2], [0, 0, 0], [0, 0, 1], wc.K_from_fov(40, 40, 30), 40, 30),
            wc.Camera.look_at([1, 4, -3], [0, 0, 0], [0, 0, 1], wc.K_from_fov(50, 320, 240), 320, 240)]
    X = rng.normal(size=(20_000, 3))
    X[::5] = X[1::5][: len(X[::5])]  # exact duplicates: ties broken by index
    Xh = np.hstack([X, np.ones((len(X), 1))])
    Xh[::97, 3] = 0.0  # directions: behind every point in their pixel
    monkeypatch.setattr(arrays, "ROW_STRIDE_LIMIT", 8 * 4096)
    plain = wc.project(Xh, cams, device=device)
    assert arrays.camera_spans(np.asarray(plain.uv)) == [(0, 1), (1, 2), (2, 3)]
    for m, cam in enumerate(cams):
        uv, _, bits, edge = reference(Xh, cam)
        away = edge > 1e-4
        np.testing.assert_array_equal(np.asarray(plain.culled)[m][away], bits[away])
        seen = (bits == 0) & away
        np.testing.assert_allclose(np.asarray(plain.uv)[m][seen], uv[seen], atol=1e-3)
    z = wc.project(Xh, cams, device=device, zbuffer=True, return_depth_image=True)
    ref = zbuffer_reference(Xh, plain, cams)
    check_zbuffer(z, plain, ref)
    c = wc.project(Xh, cams, device=device, zbuffer=True, compact=True)
    keep = np.stack([r[0] for r in ref])
    cam_i, pt_i = np.nonzero(keep)
    np.testing.assert_array_equal(np.asarray(c.camera_index), cam_i)
    np.testing.assert_array_equal(np.asarray(c.point_index), pt_i)
    np.testing.assert_array_equal(np.asarray(c.uv), np.asarray(z.uv)[cam_i, pt_i])
    np.testing.assert_array_equal(np.asarray(c.depth), np.asarray(z.depth)[cam_i, pt_i])


def test_native_launchers_are_taken_only_with_the_signature_they_are_written_for():
    """The replays' native functions (launch._bare_native): Warp's own declaration must match the signature the
    caller passes ctypes values for, else none is taken; the one taken converts nothing (no ``argtypes``) and
    returns what Warp's returns. Their per-stream argument tuples (launch._stream_args) are built once a handle."""
    import ctypes

    from warpcam.engine import launch

    core = launch._warp_runtime().core
    vp, i32 = ctypes.c_void_p, ctypes.c_int
    kernel_sig = [vp, vp, ctypes.c_size_t, i32, i32, i32, i32, i32, ctypes.POINTER(vp), vp, vp]
    assert list(core.wp_cuda_launch_kernel.argtypes) == kernel_sig  # what DirectLaunch is written for
    bare = launch._bare_native(core, "wp_cuda_launch_kernel", kernel_sig, ctypes.c_size_t)
    assert bare is not None and bare.argtypes is None and bare.restype is ctypes.c_size_t
    assert launch._bare_native(core, "wp_cuda_launch_kernel", kernel_sig[:-1], ctypes.c_size_t) is None
    assert launch._bare_native(core, "wp_cuda_launch_kernel", kernel_sig, ctypes.c_int) is None
    assert launch._bare_native(core, "wp_no_such_function", [vp], ctypes.c_int) is None
    assert launch._bare_native(None, "wp_cuda_launch_kernel", kernel_sig, ctypes.c_size_t) is None
    cache, built = {}, []

    def build(h):
        built.append(h.value)
        return (h, None)

    first = launch._stream_args(cache, 1234, build)
    assert first[0].value == 1234 and launch._stream_args(cache, 1234, build) is first and built == [1234]
    for h in range(1, 70):
        launch._stream_args(cache, h, build)
    assert len(cache) <= 64 and launch._stream_args(cache, 69, build)[0].value == 69


def test_first_calls_from_many_threads_at_once():
    """Eight threads making their process's first engine calls together (Dask's threaded workers do): Warp
    defines modules on import and builds their hashes lazily, and a module defined or loaded in one thread while
    another loads failed inside Warp (KeyError in Module.load, about one process in five here). Each process
    checks that every kernel module was defined at the first use of Warp and that Module.load is serialised,
    and that all threads got the single-threaded result."""
    import subprocess
    import sys

    script = """
import sys, threading, numpy as np
import warpcam as wc
from warpcam.engine.device import WARP_MODULES
X = np.random.default_rng(0).normal(size=(100_000, 4)); X[:, 3] = 0
cams = [wc.star_tracker_camera(20, 128, 128, 5.5, ra, 10, 0) for ra in (0, 40)]
barrier, res, errs = threading.Barrier(8), [None] * 8, []
def go(i):
    barrier.wait()
    try:
        res[i] = wc.project(X, cams, compact=True, threads=2, device="cpu").point_index
    except Exception as exc:
        errs.append(repr(exc))
threads = [threading.Thread(target=go, args=(i,)) for i in range(8)]
[t.start() for t in threads]; [t.join() for t in threads]
from warp._src.context import Module
assert all(name in sys.modules for name in WARP_MODULES), [n for n in WARP_MODULES if n not in sys.modules]
assert getattr(Module.load, "_warpcam_serialised", False)
ref = wc.project(X, cams, compact=True, threads=1, device="cpu").point_index
assert not errs and all(np.array_equal(r, ref) for r in res), errs
print("ok")
"""
    for _ in range(3):
        r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
        assert r.returncode == 0 and r.stdout.strip().endswith("ok"), r.stderr[-2000:]


@pytest.mark.parametrize("size", [(639.9, 480), (640.0, 480), (True, True), ("640", "480"), (np.nan, 480)])
def test_image_size_of_a_stack_of_P_must_be_integers(size):
    """A non-integer size was cut to an integer (639.9 → 639, a point at u = 639.2 culled; True → 1 px)."""
    cam = wc.Camera.look_at([0, -5, 0], [0, 0, 0], [0, 0, 1], wc.K_from_fov(60.0, 640, 480), 640, 480)
    with pytest.raises(TypeError, match="width must be a positive integer number of pixels"):
        wc.project(np.zeros((1, 3)), cam.P, image_size=size, device="cpu")
    X = np.random.default_rng(1).normal(size=(200, 3))
    a = wc.project(X, cam.P, image_size=np.array([640, 480], np.uint16), device="cpu")
    b = wc.project(X, cam, device="cpu")
    np.testing.assert_array_equal(a.culled, b.culled)
    np.testing.assert_array_equal(a.uv, b.uv)


def test_cpu_zbuffer_of_large_images_needs_no_pixel_memory():
    """64 cameras of 8000 × 6000 px: the CPU z-buffer keeps no pixel buffer (refused before as needing 34 GiB);
    the points it keeps are the nearest per pixel, ties to the lower index (a lexsort per camera)."""
    W, H = 8000, 6000
    K = wc.K_from_fov(60.0, W, H)
    cams = [wc.Camera.look_at([0.1 * k, -10 - k, 0], [0, 0, 0], [0, 0, 1], K, W, H) for k in range(64)]
    X = np.random.default_rng(0).normal(size=(1000, 3))
    X = np.vstack([X, X[:200]])  # exact duplicates: equal depth in one pixel, the lower index wins
    z = wc.project(X, cams, zbuffer=True, device="cpu")
    plain = wc.project(X, cams, device="cpu")
    for m in range(len(cams)):
        idx = np.nonzero(np.asarray(plain.culled)[m] == 0)[0]
        pix = np.floor(np.asarray(plain.uv)[m][idx]).astype(np.int64)
        on = (pix[:, 0] >= 0) & (pix[:, 0] < W) & (pix[:, 1] >= 0) & (pix[:, 1] < H)
        flat = pix[on, 1] * W + pix[on, 0]
        ids = idx[on]
        order = np.lexsort((ids, np.asarray(plain.depth)[m][ids], flat))
        first = np.r_[True, flat[order][1:] != flat[order][:-1]]
        keep = np.zeros(len(X), bool)
        keep[ids[order][first]] = True
        keep[idx[~on]] = True
        np.testing.assert_array_equal(np.asarray(z.visible)[m], keep)
    assert not np.asarray(z.visible)[:, 1000:].any()  # every duplicate hidden by its original
