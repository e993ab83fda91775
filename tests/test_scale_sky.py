"""SkyIndex: the same visible set as brute force, bit for bit, on hostile catalogs and cameras."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scale_reference import assert_same, brute_force

import warpcam as wc
from warpcam.geometry.attitude import radec_from_unit_vector
from warpcam.index import SkyIndex, index_kind
from warpcam.index.cones import field_bounds_from_specs
from warpcam.index.sky import CubeGrid

GRIDS = ["cube"] + (["healpix"] if importlib.util.find_spec("healpy") else [])
# directions on the cube's edges and corners, the poles and the equator: cell and face boundaries
SPECIAL = np.array([[1, 1, 0], [1, -1, 0], [0, 1, 1], [1, 0, -1], [1, 1, 1], [-1, 1, -1], [0, 0, 1], [0, 0, -1],
                    [1, 0, 0], [0, -1, 0], [1, np.tan(np.pi / 16), 0], [1, 0, np.tan(np.pi / 8)]], float)


def catalog(seed: int, n: int, dtype) -> np.ndarray:
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n, 3))
    v[: len(SPECIAL)] = SPECIAL
    # scale without changing direction (the engine's u = x/z ignores it), and a few damaged rows
    v *= rng.uniform(0.5, 2.0, (n, 1))
    d = np.hstack([v, np.zeros((n, 1))]).astype(dtype)
    d[-1, :3] = 0.0  # the all-zero vector: invalid
    d[-2, 0] = np.nan
    return d


@st.composite
def sky_cameras(draw):
    """Star trackers anywhere (poles and cube edges included), wide and narrow, with off-centre K, and an
    orthographic camera now and then."""
    cams = []
    for _ in range(draw(st.integers(1, 12))):
        kind = draw(st.sampled_from(["tracker", "edge", "look_at", "ortho"]))
        fov = draw(st.sampled_from([0.5, 5.0, 20.0, 60.0, 120.0, 170.0]))
        w, h = draw(st.integers(8, 640)), draw(st.integers(8, 640))
        roll = draw(st.floats(-180, 180))
        if kind == "tracker":
            dec = draw(st.sampled_from([90.0, -90.0, 0.0, draw(st.floats(-90, 90))]))
            cams.append(wc.star_tracker_camera(fov, w, h, 5.5, draw(st.floats(0, 360)), dec, roll))
        elif kind == "edge":  # looking along a cube edge or corner, nudged
            v = SPECIAL[draw(st.integers(0, len(SPECIAL) - 1))] + draw(st.floats(-1e-3, 1e-3))
            ra, dec = radec_from_unit_vector(v)
            cams.append(wc.star_tracker_camera(fov, w, h, 5.5, np.degrees(ra), np.degrees(dec), roll))
        elif kind == "look_at":
            K = wc.K_from_params(draw(st.floats(20, 3000)), draw(st.floats(20, 3000)), draw(st.floats(-300, 900)),
                                 draw(st.floats(-300, 900)), draw(st.floats(-50, 50)))
            target = np.array([draw(st.floats(-1, 1)) for _ in range(3)]) + 1e-3
            cams.append(wc.Camera.look_at([0, 0, 0], target, [0.3, 0.1, 1.0], K, w, h))
        else:
            K = wc.K_from_params(10.0, 10.0, w / 2, h / 2)
            cams.append(wc.OrthographicCamera(K, wc.R_from_radec_roll(10.0, 20.0, 0.0), np.zeros(3), w, h))
    return cams


@settings(max_examples=40)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(20, 3000), cameras=sky_cameras(),
       dtype=st.sampled_from([np.float32, np.float64]), grid=st.sampled_from(GRIDS),
       cell_deg=st.sampled_from([None, 0.5, 2.0, 7.0]), margin=st.sampled_from([0.0, 3.5, 50.0]),
       group_deg=st.sampled_from([None, 0.1, 30.0]), occlude=st.booleans(), zbuffer=st.booleans())
def test_sky_index_equals_brute_force(seed, n, cameras, dtype, grid, cell_deg, margin, group_deg, occlude, zbuffer):
    d = catalog(seed, n, dtype)
    body = wc.Ellipsoid.sphere([2.0, 1.0, 0.5], 1.2) if occlude else None  # hides part of the sky from C = 0
    kw = {"margin_px": margin, "body": body, "zbuffer": zbuffer, "return_depth_image": zbuffer}
    ref, depth_images = brute_force(d, cameras, **kw)
    index = SkyIndex(d, grid=grid, cell_deg=cell_deg)
    assert_same(index.project(cameras, group_deg=group_deg, **kw), ref, depth_images)


def test_sky_index_hipparcos_orbit_with_p_stack():
    """Stars of a real catalog through a stack of P (image_size given), cameras in a smooth sweep (the
    slice-copy path of the merge) and per-camera margins."""
    cat = wc.synthetic_catalog(30000, seed=3)
    d = cat.directions()
    cams = [wc.star_tracker_camera(20.0, 320, 240, 5.5, 2.0 * i, 30.0 - i, 7.0 * i) for i in range(24)]
    P = np.stack([c.P for c in cams])
    margin = np.linspace(0, 10, len(cams))
    ref, _ = brute_force(d, P, image_size=(320, 240), margin_px=margin)
    assert_same(SkyIndex(d).project(P, image_size=(320, 240), margin_px=margin), ref)
    assert ref["counts"].min() > 100  # a real test: the fields hold stars


def test_field_cone_holds_the_corners():
    """The cone of a skewed, off-centre camera holds the rays through its sensor corners (float64 reference)."""
    K = wc.K_from_params(300.0, 250.0, 700.0, -40.0, 30.0)
    cam = wc.Camera(K, wc.R_from_radec_roll(40.0, 60.0, 25.0), np.zeros(3), 640, 480)
    b = field_bounds_from_specs(wc.engine.cameras.camera_specs([cam]), [0.0])
    for u, v in [(0, 0), (640, 0), (640, 480), (0, 480), (320, 240)]:
        ray = cam.R.T @ np.linalg.solve(K, [u, v, 1.0])
        ray /= np.linalg.norm(ray)
        assert np.arccos(np.clip(ray @ b.axis[0], -1, 1)) < b.radius_rad[0]
        assert np.all(b.planes[0] @ ray > 0)


def test_cube_grid_cells_hold_their_directions():
    rng = np.random.default_rng(5)
    v = np.vstack([SPECIAL, rng.normal(size=(20000, 3))])
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    g = CubeGrid(4)
    cell = g.cell_of(v)
    ang = np.arccos(np.clip(np.einsum("ij,ij->i", v, g.fine_center[cell]), -1, 1))
    assert np.all(ang <= g.fine_radius[cell])
    coarse = cell // g.children
    ang_c = np.arccos(np.clip(np.einsum("ij,ij->i", v, g.coarse_center[coarse]), -1, 1))
    assert np.all(ang_c <= g.coarse_radius[coarse])


def test_rule():
    assert index_kind(117955, 10000, all_directions=True, no_directions=False, visible_fraction=0.015) == "sky"
    assert index_kind(117955, 4, all_directions=True, no_directions=False, visible_fraction=0.015) is None
    assert index_kind(117955, 100, all_directions=True, no_directions=False, visible_fraction=0.3) is None
    assert index_kind(10**8, 300, all_directions=False, no_directions=True, visible_fraction=0.01) == "tiles"
    assert index_kind(10**8, 300, all_directions=False, no_directions=True, visible_fraction=0.5) is None
    assert index_kind(10**8, 100, all_directions=False, no_directions=True, visible_fraction=1.0) is None
    assert index_kind(10**8, 300, all_directions=False, no_directions=False, visible_fraction=1.0) is None
    assert index_kind(10**5, 100, all_directions=False, no_directions=True, visible_fraction=1.0) is None


def test_bad_input():
    with pytest.raises(ValueError, match="w = 0"):
        SkyIndex(np.ones((5, 4)))
    with pytest.raises(ValueError, match=r"\(N, 4\)"):
        SkyIndex(np.ones((5, 3)))
    with pytest.raises(ValueError, match="grid"):
        SkyIndex(np.zeros((5, 4)), grid="octree")
    with pytest.raises(ValueError, match="compact"):
        SkyIndex(np.zeros((5, 4))).project(wc.star_tracker_camera(20, 64, 64, 5.5, 0, 0, 0), compact=False)
    with pytest.raises(ValueError, match="dtype int64"):
        SkyIndex(np.zeros((5, 4), np.int64))


def test_big_endian_directions_project_as_native():
    """A big-endian catalog (FITS) is converted once: the same cells and projection as the native array."""
    d = catalog(5, 20_000, np.float64)
    cams = [wc.star_tracker_camera(20, 128, 128, 5.5, ra, dec, 30) for ra, dec in ((10, 80), (200, -30))]
    got, ref = SkyIndex(d.astype(">f8")).project(cams), wc.project(d, cams, compact=True)
    np.testing.assert_array_equal(got.point_index, ref.point_index)
    np.testing.assert_array_equal(got.uv, ref.uv)


@settings(max_examples=15)
@given(seed=st.integers(0, 2**32 - 1), roll_spread=st.sampled_from([0.0, 5.0, 180.0]),
       fov=st.sampled_from([2.0, 20.0, 90.0]))
def test_representative_cameras_of_a_large_group(seed, roll_spread, fov):
    """60 congruent cameras in one group: the cell test runs on 8 of them with the largest turn as slack."""
    rng = np.random.default_rng(seed)
    d = catalog(seed, 20000, np.float32)
    ra, dec = rng.uniform(0, 360), rng.uniform(-90, 90)
    cams = [wc.star_tracker_camera(fov, 120, 90, 5.5, ra + rng.uniform(-2, 2), np.clip(dec + rng.uniform(-2, 2),
                                   -90, 90), rng.uniform(-roll_spread, roll_spread) + 0.0) for _ in range(60)]
    ref, _ = brute_force(d, cams)
    assert_same(SkyIndex(d, cell_deg=1.0).project(cams, group_deg=30.0), ref)


@settings(max_examples=15)
@given(seed=st.integers(0, 2**32 - 1), margins=st.lists(st.sampled_from([0.0, 7.5, 300.0]), min_size=16,
                                                         max_size=16))
def test_representatives_stand_only_for_cameras_of_their_margin(seed, margins):
    """Congruent cameras with different margins: a wider margin is a wider field, so no camera stands for one of
    another margin (a stand-in of margin 0 lost every star in a 300 px margin); equal to brute force, also through
    the automatic choice of ``wc.project``."""
    rng = np.random.default_rng(seed)
    d = catalog(seed, 20000, np.float64)
    ra, dec = rng.uniform(0, 360), rng.uniform(-90, 90)
    cams = [wc.star_tracker_camera(10.0, 128, 96, 5.5, ra + rng.uniform(-1, 1), np.clip(dec + rng.uniform(-1, 1),
                                   -90, 90), rng.uniform(-5, 5)) for _ in range(16)]
    ref, _ = brute_force(d, cams, margin_px=np.array(margins))
    assert_same(SkyIndex(d, cell_deg=1.0).project(cams, margin_px=np.array(margins)), ref)
    auto = wc.project(np.concatenate([d] * 2), cams, compact=True, margin_px=np.array(margins))  # N ≥ 20,000
    ref2, _ = brute_force(np.concatenate([d] * 2), cams, margin_px=np.array(margins))
    assert_same(auto, ref2)


@settings(max_examples=25)
@given(seed=st.integers(0, 2**32 - 1), batch=st.sampled_from([1, 500, 1 << 25]), task_pairs=st.sampled_from(
       [1, 5000, 1 << 18]), threads=st.sampled_from([1, 2]), shuffle=st.booleans(), dtype=st.sampled_from(
       [np.float32, np.float64]), occlude=st.booleans())
def test_cpu_batches_and_tasks_equal_brute_force(seed, batch, task_pairs, threads, shuffle, dtype, occlude):
    """The CPU path (groups in batches, each batch in two passes over (group, block-range) tasks on the pool):
    any batch and task size, cameras in any order (groups that are not runs of the caller's order)."""
    import warpcam.engine.compact as compact
    import warpcam.index.batch as batch_mod

    rng = np.random.default_rng(seed)
    d = catalog(seed, 40000, dtype)
    cams = [wc.star_tracker_camera(25.0, 200, 150, 5.5, 40.0 + 3.0 * i, 10.0 + 0.5 * i, 11.0 * i) for i in range(30)]
    # wide fields: groups of several blocks of candidates (tasks split by block ranges)
    cams += [wc.star_tracker_camera(120.0, 64, 48, 5.5, rng.uniform(0, 360), rng.uniform(-90, 90), 0.0)
             for _ in range(5)]
    if shuffle:
        cams = [cams[i] for i in rng.permutation(len(cams))]
    body = wc.Ellipsoid.sphere([2.0, 1.0, 0.5], 1.2) if occlude else None
    ref, _ = brute_force(d, cams, body=body)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(batch_mod, "BATCH_CANDIDATES", batch)
        mp.setattr(compact, "TASK_PAIRS", task_pairs)
        got = SkyIndex(d, cell_deg=2.0).project(cams, threads=threads, body=body)
    assert_same(got, ref)


def test_out_reuses_the_arrays_of_an_earlier_result():
    d = catalog(7, 20000, np.float32)
    index = SkyIndex(d)
    wide = [wc.star_tracker_camera(40.0, 256, 256, 5.5, 10.0 * i, 20.0, 0.0) for i in range(12)]
    narrow = [wc.star_tracker_camera(15.0, 256, 256, 5.5, 10.0 * i + 3, 25.0, 5.0) for i in range(12)]
    first = index.project(wide)
    again = index.project(narrow, out=first)  # fewer visible stars: the same arrays hold them
    ref, _ = brute_force(d, narrow)
    assert_same(again, ref)
    assert np.shares_memory(np.asarray(again.uv), np.asarray(first.uv))
    more = [wc.star_tracker_camera(120.0, 256, 256, 5.5, 0.0, 0.0, 0.0)] * 12
    bigger = index.project(more, out=again)  # more than they hold: new arrays
    ref_more, _ = brute_force(d, more)
    assert_same(bigger, ref_more)
    with pytest.raises(TypeError, match="out must be an earlier CompactProjection"):
        index.project(narrow, out=np.zeros(3))
