"""The engine's fast paths: wc.Projector (prepared cameras, recorded launches), compaction without the dense result
(count pass → scan → write pass), and out= reuse of every result kind — each against wc.project's dense result and
the float64 reference."""

import re

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from strategies import intrinsics, rotations
from test_engine import _check_against_reference, _mixed_points, _random_camera

import warpcam as wc


def _cams(rng, m, W=240, H=160):
    return [wc.Camera.look_at(rng.normal(size=3) * 5, rng.normal(size=3) * 0.3, [0, 0, 1], wc.K_from_fov(70, W, H),
                              W, H) for _ in range(m)]


def _np(a) -> np.ndarray:
    """NumPy values of a result array of any kind (Warp arrays on a CUDA device included)."""
    return a.numpy() if hasattr(a, "numpy") and not isinstance(a, np.ndarray) else np.asarray(a)


def _assert_same(a, b):
    for f in ("uv", "depth", "culled"):
        np.testing.assert_array_equal(_np(getattr(a, f)), _np(getattr(b, f)))


def _assert_compact_is_nonzero_of(c, dense):
    """``c`` holds exactly the visible entries of ``dense``, in np.nonzero order (camera-major, then point)."""
    vis = _np(dense.culled) == 0
    cam_i, pt_i = np.nonzero(vis)
    np.testing.assert_array_equal(_np(c.camera_index), cam_i)
    np.testing.assert_array_equal(_np(c.point_index), pt_i)
    np.testing.assert_array_equal(_np(c.uv), _np(dense.uv)[cam_i, pt_i])
    np.testing.assert_array_equal(_np(c.depth), _np(dense.depth)[cam_i, pt_i])
    np.testing.assert_array_equal(c.counts, vis.sum(axis=1))
    np.testing.assert_array_equal(c.offsets, np.concatenate([[0], np.cumsum(vis.sum(axis=1))]))


@settings(max_examples=30, deadline=None)
@given(intrinsics(), rotations(), st.integers(0, 2**32 - 1), st.booleans(),
       st.sampled_from([np.float32, np.float64]), st.sampled_from([3, 4]), st.sampled_from([None, 1, 2]),
       st.integers(1, 9000))
def test_projector_equals_project_equals_reference(K, R, seed, inside, dtype, width, threads, n):
    rng = np.random.default_rng(seed)
    cam = _random_camera(K, R, rng, inside)
    Xh = _mixed_points(rng, max(n, 4))[:n]
    X = (Xh[Xh[:, 3] == 1, :3] if width == 3 else Xh).astype(dtype)
    proj = wc.Projector(cam, device="cpu", threads=threads)
    got = proj(X)
    _assert_same(got, wc.project(X, cam, device="cpu", threads=threads))
    _check_against_reference(got.uv[0], got.depth[0], got.culled[0], X.astype(np.float64), cam)
    _assert_same(proj(X), got)  # the recorded launches replay the same


def test_projector_many_cameras_options_and_every_path():
    """Many cameras with near/far, margin and a body; dense, compact, z-buffer and strided input through one
    Projector equal wc.project with the same options."""
    rng = np.random.default_rng(3)
    cams = _cams(rng, 5)
    X = rng.normal(size=(30_001, 4)) * [2, 2, 2, 0]
    X[:, 3] = rng.integers(0, 2, len(X))  # points and directions
    opts = {"near": 0.5, "far": 9.0, "margin_px": 3.0, "body": wc.Ellipsoid.sphere([0.2, 0.0, 0.0], 1.0)}
    proj = wc.Projector(cams, device="cpu", **opts)
    _assert_same(proj(X), wc.project(X, cams, device="cpu", **opts))
    _assert_same(proj(X[::2]), wc.project(X[::2], cams, device="cpu", **opts))  # strided view
    for m, cam in enumerate(cams):
        r = proj(X)
        _check_against_reference(r.uv[m], r.depth[m], r.culled[m] & ~np.uint8(wc.CULL_BITS["body"]), X, cam,
                                 near=0.5, far=9.0, margin=3.0)
    zb, zp = proj(X, zbuffer=True), wc.project(X, cams, device="cpu", zbuffer=True, **opts)
    _assert_same(zb, zp)
    c = proj(X, compact=True)
    _assert_compact_is_nonzero_of(c, wc.project(X, cams, device="cpu", **opts))
    assert repr(proj).startswith("Projector(5 camera")


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("body", [False, True])
def test_compaction_without_dense_is_nonzero_order(device, threads, body):
    """The count/write passes over blocks (CPU: 4096 points a task, GPU: 256 a thread; the last block partial) give
    np.nonzero(visible) of the dense result, many cameras and a body included."""
    rng = np.random.default_rng(7)
    cams = _cams(rng, 7)
    X = rng.normal(size=(4096 * 3 + 17, 3)).astype(np.float32)
    kw = {"body": wc.Ellipsoid.sphere([0.0, 0.3, 0.0], 1.2)} if body else {}
    dense = wc.project(X, cams, device=device, threads=threads, **kw)
    _assert_compact_is_nonzero_of(wc.project(X, cams, device=device, compact=True, threads=threads, **kw), dense)


def test_compaction_in_chunks_and_launch_slices(device, monkeypatch):
    """Chunks (one count pass each, one scan over (camera, chunk, block)) and the CPU's per-launch point limit
    change nothing."""
    from warpcam.engine import launch

    rng = np.random.default_rng(9)
    cams = _cams(rng, 3)
    X = rng.normal(size=(50_000, 3))
    dense = wc.project(X, cams, device=device)
    _assert_compact_is_nonzero_of(wc.project(X, cams, device=device, compact=True, chunk_size=7_777), dense)
    monkeypatch.setattr(launch, "MAX_SLICE", 10_000)
    _assert_compact_is_nonzero_of(wc.project(X, cams, device=device, compact=True), dense)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 6), st.integers(0, 5000), st.sampled_from([None, 999]))
def test_compaction_hypothesis(seed, m, n, chunk):
    rng = np.random.default_rng(seed)
    cams = _cams(rng, m)
    X = rng.normal(size=(n, 4)) * rng.choice([0.0, 1.0, np.nan], size=(n, 4), p=[0.05, 0.9, 0.05])
    X[:, 3] = rng.choice([0.0, 1.0, -2.0], size=n)
    dense = wc.project(X, cams, device="cpu") if m else None
    c = wc.project(X, cams, device="cpu", compact=True, chunk_size=chunk)
    if m:
        _assert_compact_is_nonzero_of(c, dense)
    else:
        assert len(c.camera_index) == 0 and c.counts.shape == (0,)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 30_000), st.sampled_from([1, 2, 3, 16]), st.sampled_from([3, 4]),
       st.sampled_from([np.float32, np.float64]), st.booleans(), st.sampled_from([None, "small", "large"]),
       st.booleans())
def test_one_camera_compaction_in_one_pass(seed, n, threads, width, dtype, body, out_kind, streamed):
    """One camera on the CPU: one pass, the blocks round-robin over the threads, each block writing after the one
    before it has published where it ends (blocks of 4096 points, the last partial; nothing, one block or many);
    an ``out`` too small for the visible points is rewritten by the two-pass write from the chain's offsets, a
    large one is written in place; ``streamed``: the rows go out by non-temporal stores (the size threshold
    lowered), starting anywhere in a line. Against np.nonzero of the dense result (itself checked against
    float64)."""
    from warpcam.engine import chain

    rng = np.random.default_rng(seed)
    cam = _cams(rng, 1)[0]
    X = rng.normal(size=(n, 4)) * rng.choice([0.0, 1.0, np.nan], size=(n, 4), p=[0.05, 0.9, 0.05])
    X[:, 3] = rng.choice([0.0, 1.0], size=n) if width == 4 else 1.0
    X = np.ascontiguousarray(X[:, :width], dtype=dtype)
    kw = {"body": wc.Ellipsoid.sphere(rng.normal(size=3) * 0.3, 0.8)} if body else {}
    dense = wc.project(X, cam, device="cpu", threads=threads, **kw)
    ok = np.isfinite(X).all(axis=1) & (np.abs(X[:, :3]).max(axis=1) > 0)  # what the float64 reference takes
    if ok.any() and not body:
        _check_against_reference(dense.uv[0][ok], dense.depth[0][ok], dense.culled[0][ok], X[ok].astype(np.float64),
                                 cam)
    out = None
    if out_kind is not None:
        k = 7 if out_kind == "small" else 2 * n + 1
        out = wc.project(rng.normal(size=(k, width)) * 0.1 + [0.0] * width, cam, device="cpu", compact=True)
    old = chain.STREAM_BYTES
    chain.STREAM_BYTES = 0 if streamed else old
    try:
        c = wc.project(X, cam, device="cpu", compact=True, threads=threads, out=out, **kw)
    finally:
        chain.STREAM_BYTES = old
    _assert_compact_is_nonzero_of(c, dense)
    if out_kind == "large":
        assert c._storage is out._storage


def test_compact_out_reuses_its_arrays(device):
    rng = np.random.default_rng(4)
    cams = _cams(rng, 3)
    X1, X2 = rng.normal(size=(2, 20_000, 3))
    first = wc.project(X1, cams, device=device, compact=True)
    big = wc.project(np.concatenate([X1, X1]), cams, device=device, compact=True)  # room for twice as many
    again = wc.project(X2, cams, device=device, compact=True, out=big)
    assert again._storage is big._storage  # written into the earlier arrays, no new ones
    fresh = wc.project(X2, cams, device=device, compact=True)
    for f in ("camera_index", "point_index", "uv", "depth", "counts", "offsets"):
        np.testing.assert_array_equal(_np(getattr(again, f)), _np(getattr(fresh, f)))
    grown = wc.project(np.concatenate([X1] * 3), cams, device=device, compact=True, out=first)  # too small: new
    assert grown._storage is not first._storage
    with pytest.raises(TypeError, match="CompactProjection"):
        wc.project(X2, cams, device=device, compact=True, out=wc.project(X2, cams, device=device))


def test_zbuffer_out_reuses_outputs_and_pixels(device):
    rng = np.random.default_rng(6)
    cams = _cams(rng, 2, 64, 48)
    X1, X2 = rng.normal(size=(2, 30_000, 3))
    first = wc.project(X1, cams, device=device, zbuffer=True, return_depth_image=True)
    again = wc.project(X2, cams, device=device, zbuffer=True, return_depth_image=True, out=first)
    assert again._dense[0] is first._dense[0]
    if device == "cpu":  # the binning's entry arrays
        assert again._zbuffers[2]["bins"][0] is first._zbuffers[2]["bins"][0]
    else:  # the pixel buffers
        assert again._zbuffers[0] is first._zbuffers[0]
    fresh = wc.project(X2, cams, device=device, zbuffer=True, return_depth_image=True)
    _assert_same(again, fresh)
    for a, b in zip(again.depth_images, fresh.depth_images, strict=True):
        np.testing.assert_array_equal(a, b)
    # the reused buffers hold the first call's points (X3 lands on fewer pixels and bands): none of them may
    # reach the second call
    X3 = X2 * 0.3
    stale = wc.project(X1, cams, device=device, zbuffer=True)
    reused = wc.project(X3, cams, device=device, zbuffer=True, out=stale)
    assert reused._zbuffers[0 if device != "cpu" else 2] is stale._zbuffers[0 if device != "cpu" else 2]
    _assert_same(reused, wc.project(X3, cams, device=device, zbuffer=True, return_depth_image=True))


def test_projector_reuse_outputs_and_out():
    rng = np.random.default_rng(2)
    cams = _cams(rng, 2)
    X1, X2 = rng.normal(size=(2, 5000, 3)).astype(np.float32)
    proj = wc.Projector(cams, device="cpu", reuse_outputs=True)
    a = proj(X1)
    uv = a.uv
    b = proj(X2)
    assert b.uv is uv  # the same arrays, now holding X2's projection
    _assert_same(b, wc.project(X2, cams, device="cpu"))
    c = proj(X2[:100])  # another N: new arrays
    assert c.uv.shape == (2, 100, 2)
    _assert_same(c, wc.project(X2[:100], cams, device="cpu"))
    plain = wc.Projector(cams, device="cpu")
    d = plain(X1)
    e = plain(X2, out=d)
    assert e.uv is d.uv
    _assert_same(e, wc.project(X2, cams, device="cpu"))
    with pytest.raises(ValueError, match="shapes"):
        plain(X2[:10], out=d)
    cc = proj(X1, compact=True)
    assert proj(X1, compact=True)._storage is cc._storage
    f = proj(X1)  # after a compact call: the last dense result is used again
    g = proj(X2)
    assert g.uv is f.uv
    _assert_same(g, wc.project(X2, cams, device="cpu"))
    g.uv.flags.writeable = False  # a frozen last result is never written: new arrays
    h = proj(X1)
    assert h.uv is not g.uv
    _assert_same(h, wc.project(X1, cams, device="cpu"))
    np.testing.assert_array_equal(g.uv, wc.project(X2, cams, device="cpu").uv)
    k = proj(X2, out=h)  # an explicit out= after a reused call
    assert k.uv is h.uv
    _assert_same(k, wc.project(X2, cams, device="cpu"))


def test_projector_refuses_bad_input():
    cam = wc.Camera(np.eye(3), np.eye(3), [0, 0, 0], 10, 10)
    proj = wc.Projector(cam, device="cpu")
    with pytest.raises(ValueError, match=r"\(N, 3\) or \(N, 4\)"):
        proj(np.zeros((5, 2)))
    with pytest.raises(TypeError, match="float32 or float64"):
        proj(np.zeros((5, 3), np.complex64))
    with pytest.raises(ValueError, match="threads"):
        wc.Projector(cam, device="cpu", threads=0)
    with pytest.raises(TypeError, match="reuse_outputs"):
        wc.Projector(cam, device="cpu", reuse_outputs=1)
    with pytest.raises(ValueError, match="near must not exceed far"):
        wc.Projector(cam, device="cpu", near=3, far=1)
    assert proj(np.zeros((0, 3))).uv.shape == (1, 0, 2)
    # result options are validated as wc.project validates them (the lean dense path takes only the defaults)
    X = np.zeros((5, 3), np.float32)
    for kw, err in (({"return_depth_image": True}, ValueError), ({"zbuffer": 1}, TypeError),
                    ({"compact": 0}, TypeError), ({"zbuffer": np.bool_(False)}, TypeError)):
        with pytest.raises(err) as theirs:
            wc.project(X, cam, device="cpu", **kw)
        with pytest.raises(err, match=re.escape(str(theirs.value))):
            proj(X, **kw)


@pytest.mark.parametrize("m", [1, 4])
@pytest.mark.parametrize("cpu_blocks", [False, True])
@pytest.mark.parametrize(("chunk", "streamed"), [(None, False), (6_000, False), (6_000, True), (None, True)])
def test_gpu_compaction_kernels_on_cpu(monkeypatch, chunk, streamed, cpu_blocks, m):
    """The CUDA compaction (a block of threads per (camera, GPU_COUNT_SPAN blocks of points) in the count kernel,
    each block's count a tile sum, per (camera, block) in the write kernel, one point per thread: device scan, the
    cameras' first rows and the total read back at once, write kernel with an exclusive tile scan; chunked, and
    host data streamed chunk by chunk; one camera by value, several as a table) is plain Warp: run it on the CPU
    against np.nonzero of the dense result — with Warp's CPU blocks, the tile sums and scans over blocks of
    GPU_COMPACT_BLOCK threads as on the GPU. 20,001 points: the last thread block's spans run past the end."""
    import warp as wp

    monkeypatch.setattr(wp.config, "enable_cpu_blocks", cpu_blocks, raising=False)
    from warpcam.engine.arrays import points_in
    from warpcam.engine.buffers import Buffers
    from warpcam.engine.cameras import camera_data, camera_specs
    from warpcam.engine.compact import _host_copy, compact_project

    rng = np.random.default_rng(13)
    cams = _cams(rng, 4)[:m]
    X = rng.normal(size=(20_001, 3)).astype(np.float32)
    body = wc.Ellipsoid.sphere([0.0, 0.0, 0.5], 0.8)
    dense = wc.project(X, cams, device="cpu", body=body)
    pts = points_in(X)
    if not streamed:
        import warp as wp

        pts.device_array = wp.array(X, dtype=wp.vec3, device="cpu")
    table = camera_data(camera_specs(cams), None, None, 0.0, body, None)
    arrays, counts, offsets, _ = compact_project(pts, table, "cpu", Buffers.chunk_ranges(len(X), chunk or len(X)),
                                                 1, streamed, gpu_layout=True)
    c = wc.CompactProjection(*(_host_copy(a) for a in arrays), counts, offsets, dense.cameras)
    _assert_compact_is_nonzero_of(c, dense)


def test_projector_on_every_device(device):
    """A Projector on the device (cameras prepared there once) equals wc.project, for host data and Warp arrays on
    the device, dense (reusing its outputs), compact and z-buffered."""
    import warp as wp

    rng = np.random.default_rng(21)
    cams = _cams(rng, 3)
    X = rng.normal(size=(40_000, 3)).astype(np.float32)
    Xd = wp.array(X, dtype=wp.float32, device=device)
    proj = wc.Projector(cams, device=device, reuse_outputs=True)
    for pts in (X, Xd):
        want = wc.project(pts, cams, device=device)
        first = proj(pts)
        _assert_same(first, want)
        _assert_same(proj(pts), want)
        _assert_compact_is_nonzero_of(proj(pts, compact=True), want)
        _assert_same(proj(pts, zbuffer=True), wc.project(pts, cams, device=device, zbuffer=True))
    single = wc.Projector(cams[0], device=device)
    _assert_same(single(Xd), wc.project(Xd, cams[0], device=device))


def test_kept_camera_tables_are_keyed_by_camera_and_settings():
    """The kept tables of read-only cameras: the same camera and settings give the same table; another camera or
    another near/far/margin a new one, whose projection matches the reference; arrays that can change are never
    kept."""
    from warpcam.engine.cameras import camera_data, camera_specs

    rng = np.random.default_rng(31)
    a, b = _cams(rng, 2)
    t1 = camera_data(camera_specs(a), None, None, 0.0, None, None)
    assert camera_data(camera_specs(a), None, None, 0.0, None, None) is t1
    assert not t1.flags.writeable
    for specs, near, margin in ((camera_specs(b), None, 0.0), (camera_specs(a), 0.5, 0.0),
                                (camera_specs(a), None, 2.0)):
        t = camera_data(specs, near, None, margin, None, None)
        assert t is not t1
        assert camera_data(specs, near, None, margin, None, None) is t
    P = np.array(a.P)  # a writeable stack of P: never kept
    size = (a.width, a.height)
    t2 = camera_data(camera_specs(P, size), None, None, 0.0, None, None)
    assert t2.flags.writeable and camera_data(camera_specs(P, size), None, None, 0.0, None, None) is not t2
    X = rng.normal(size=(3000, 3))
    for cam in (a, b, a):
        r = wc.project(X, cam, device="cpu", near=0.5)
        _check_against_reference(r.uv[0], r.depth[0], r.culled[0], np.hstack([X, np.ones((len(X), 1))]), cam, near=0.5)


@pytest.mark.parametrize("n", [600_000, 2_000])
def test_host_outputs_start_on_a_cache_line(n):
    """Fresh dense, Projector and compact host outputs of ALIGN_MIN_BYTES or more start on a 64-byte line
    (whole-line vector stores; smaller ones are plain ``np.empty``, whose few µs of alignment a small call
    would feel) and hold the reference's values either way."""
    from warpcam.engine.arrays import ALIGN_MIN_BYTES

    rng = np.random.default_rng(8)
    cams = _cams(rng, 2)
    X = rng.normal(size=(n, 3)).astype(np.float32)
    dense = wc.project(X, cams, device="cpu")
    lean = wc.Projector(cams, device="cpu")(X)
    comp = wc.project(X, cams, device="cpu", compact=True)
    arrays = [np.asarray(a) for a in (dense.uv, dense.depth, dense.culled, lean.uv, lean.depth, lean.culled, comp.uv,
                                      comp.depth, comp.point_index, comp.camera_index)]
    large = [a for a in arrays if a.nbytes >= ALIGN_MIN_BYTES]
    assert len(large) == (len(arrays) if n > 100_000 else 0)  # both sides of the threshold are exercised
    for a in large:
        assert a.ctypes.data % 64 == 0
    for a, b in zip((dense.uv, dense.depth, dense.culled), (lean.uv, lean.depth, lean.culled), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.array(b, copy=True))
    Xh = np.hstack([X.astype(np.float64), np.ones((n, 1))])
    for m, cam in enumerate(cams):
        _check_against_reference(dense.uv[m], dense.depth[m], dense.culled[m], Xh, cam)
        np.testing.assert_array_equal(comp.point_index[comp.camera_index == m], np.nonzero(dense.culled[m] == 0)[0])


def _misaligned(shape, dtype, shift: int) -> np.ndarray:
    """An empty C-contiguous array whose data starts ``shift`` bytes after a cache line."""
    nbytes = int(np.prod(shape)) * np.dtype(dtype).itemsize
    raw = np.empty(nbytes + 128, np.uint8)
    start = -raw.ctypes.data % 64 + shift
    return raw[start:start + nbytes].view(dtype).reshape(shape)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 3), st.integers(1, 20_000), st.sampled_from([None, 1, 2, 3]),
       st.sampled_from([3, 4]), st.sampled_from([np.float32, np.float64]), st.booleans(), st.integers(0, 15),
       st.integers(0, 63))
def test_streamed_outputs_equal_plain_stores_and_reference(seed, m, n, threads, width, dtype, body, shift, cshift):
    """Dense CPU outputs written with non-temporal stores (the size threshold lowered so every call streams), into
    outputs starting anywhere in a cache line (ragged first and last lines, slices of 2 or 3 threads meeting
    inside a line), hold the values of plain stores and of the float64 reference."""
    from warpcam.engine import launch

    rng = np.random.default_rng(seed)
    cams = _cams(rng, m)
    Xh = _mixed_points(rng, max(n, 4))[:n]
    X = (Xh[Xh[:, 3] == 1, :3] if width == 3 else Xh).astype(dtype)
    assume(len(X) > 0)
    kw = {"body": wc.Ellipsoid.sphere([0.0, 0.3, 0.0], 1.2)} if body else {}
    plain = wc.project(X, cams, device="cpu", threads=threads, **kw)  # 13·M·N < STREAM_BYTES: plain stores
    k = len(X)
    outs = (_misaligned((m, k, 2), np.float32, 4 * shift), _misaligned((m, k), np.float32, 4 * (15 - shift)),
            _misaligned((m, k), np.uint8, cshift))
    for a in outs:
        a.fill(0x7F)  # stale values that must all be overwritten
    out = wc.Projection(*outs, plain.cameras, None, outs)
    proj = wc.Projector(cams, device="cpu", threads=threads, **kw)
    old = launch.STREAM_BYTES
    launch.STREAM_BYTES = 0
    try:
        got = proj(X, out=out)
    finally:
        launch.STREAM_BYTES = old
    assert got.uv is outs[0]
    assert [items.items[0].params[10].value for items in proj._launches.values()] == [1]  # the call streamed
    _assert_same(got, plain)
    if not body:
        for i, cam in enumerate(cams):
            _check_against_reference(got.uv[i], got.depth[i], got.culled[i], X.astype(np.float64), cam)


def test_data_ptr_is_the_first_elements_address():
    """``data_ptr`` (the fast path of the CPU launches) gives NumPy's own ``a.ctypes.data`` for every layout:
    contiguous, offset and strided views, read-only, empty and 0-d arrays."""
    from warpcam.engine.arrays import data_ptr

    base = np.arange(4000, dtype=np.float32).reshape(1000, 4)
    ro = base.copy()
    ro.flags.writeable = False
    cases = [base, base[3:], base[:, :3], base[::2], base[::-1], base.T, ro, np.empty((0, 3), np.float32),
             np.zeros(()), np.frombuffer(bytes(64), np.uint8)]
    for a in cases:
        assert data_ptr(a) == a.ctypes.data
