"""The automatic rule: wc.project(..., compact=True) indexes on its own when index_kind says so, with the same
result as brute force; and not otherwise."""

from __future__ import annotations

from unittest import mock

import numpy as np
from scale_reference import assert_same, brute_force

import warpcam as wc
from warpcam.index import PointTiles, SkyIndex, auto_project, plain_engine


def narrow_cameras(m: int):
    return [wc.star_tracker_camera(10.0, 200, 150, 5.5, 3.0 * i, 40.0 - 2 * i, 5.0 * i) for i in range(m)]


def test_auto_project_takes_the_sky_index_when_it_pays():
    d = wc.synthetic_catalog(40000, seed=8).directions()
    cams = narrow_cameras(12)
    ref, _ = brute_force(d, cams, margin_px=4.0)
    with mock.patch.object(SkyIndex, "project", autospec=True, side_effect=SkyIndex.project) as used:
        out = auto_project(d, cams, margin_px=4.0)
    assert used.call_count == 1
    assert_same(out, ref)
    with mock.patch.object(SkyIndex, "project", autospec=True, side_effect=SkyIndex.project) as used:
        assert auto_project(d, cams[:3]) is None  # too few cameras
        assert auto_project(d[:5000], cams) is None  # too few stars
        assert auto_project(d, cams, device="cuda:0") is None  # on a GPU brute force is faster
        wide = [wc.star_tracker_camera(120.0, 200, 150, 5.5, 3.0 * i, 0.0, 0.0) for i in range(12)]
        assert auto_project(d, wide) is None  # each sees a third of the sky
        mixed = d.copy()
        mixed[0, 3] = 1.0
        assert auto_project(mixed, cams) is None  # not all directions
        with plain_engine():
            assert auto_project(d, cams) is None
    assert used.call_count == 0


def test_auto_project_leaves_small_point_clouds_alone():
    pts = np.random.default_rng(0).uniform(-1, 1, (50000, 3))
    cams = [wc.Camera.look_at([0, -5, 0], [0, 0, 0], [0, 0, 1], wc.K_from_fov(30, 64, 64), 64, 64)] * 260
    with mock.patch.object(PointTiles, "project", autospec=True, side_effect=PointTiles.project) as used:
        assert auto_project(pts, cams) is None  # N · M = 1.3e7 < 2e8
    assert used.call_count == 0


def test_wc_project_indexes_on_its_own():
    """wc.project(..., compact=True) takes the sky index for many narrow cameras, with brute force's result."""
    d = wc.synthetic_catalog(40000, seed=9).directions()
    cams = narrow_cameras(10)
    ref, _ = brute_force(d, cams)
    with mock.patch.object(SkyIndex, "project", autospec=True, side_effect=SkyIndex.project) as used:
        out = wc.project(d, cams, compact=True)
        dense = wc.project(d, cams)  # dense results never go through an index
    assert used.call_count == 1
    assert_same(out, ref)
    np.testing.assert_array_equal((np.asarray(dense.culled) == 0).sum(axis=1), ref["counts"])


def test_point_tiles_only_where_each_camera_sees_a_small_part():
    """Tiles pay where each camera sees a small part of the points (terrain below low cameras): taken, with
    brute force's result; where the cameras see most of the points tiles cost more than brute force (256
    cameras seeing 65 % of 8·10⁵ points: 17 s against 1.2 s), so the plain engine runs. The visible fraction
    is measured on evenly spaced points (here against the brute force's own count)."""
    from warpcam.index import auto

    rng = np.random.default_rng(3)
    ground = np.column_stack([rng.uniform(-1000, 1000, (20000, 2)), np.zeros(20000)])
    K = wc.K_from_fov(10.0, 64, 48)
    low = [wc.Camera.look_at([x, y, 50.0], [x + 1, y, 0.0], [0, 0, 1], K, 64, 48)
           for x, y in rng.uniform(-900, 900, (256, 2))]
    wide = [wc.Camera.look_at([0, -3000.0, 1000.0], [0, 0, 0], [0, 0, 1], wc.K_from_fov(60.0, 64, 48), 64, 48)] * 256
    with mock.patch.object(auto, "TILES_MIN_PAIRS", 1e6):
        ref, _ = brute_force(ground, low)
        frac = auto.sampled_visible_fraction(ground, low)
        assert frac <= auto.TILES_MAX_FRACTION and abs(frac - ref["counts"].sum() / (20000 * 256)) < 0.01
        with mock.patch.object(PointTiles, "project", autospec=True, side_effect=PointTiles.project) as used:
            out = auto_project(ground, low)
            assert used.call_count == 1
            assert_same(out, ref)
            assert auto.sampled_visible_fraction(ground, wide) > 0.5
            assert auto_project(ground, wide) is None
            assert used.call_count == 1
