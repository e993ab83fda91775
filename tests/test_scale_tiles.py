"""PointTiles: the same visible set as brute force, bit for bit (frusta, near/far, orthographic, body horizon)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scale_reference import assert_same, brute_force

import warpcam as wc
from warpcam.geometry.bodies import line_of_sight_blocked
from warpcam.index import PointTiles
from warpcam.index.batch import validate_call
from warpcam.index.tiles import grid_shape_from_extent
from warpcam.terrain import lunar_heightmap, terrain_on_sphere

MOON_R = 1737.4  # km: a small moon keeps the numbers readable


def scene(seed: int, n: int, dtype, homogeneous: bool) -> np.ndarray:
    """A cloud in a box, a cap of points on a sphere's surface (for the horizon), and damaged rows."""
    rng = np.random.default_rng(seed)
    box = rng.uniform(-200, 200, (n // 2, 3))
    lat, lon = np.radians(rng.uniform(-20, 20, n - n // 2)), np.radians(rng.uniform(-20, 20, n - n // 2))
    r = MOON_R + rng.uniform(0, 3, len(lat))
    surf = np.stack([r * np.cos(lat) * np.cos(lon), r * np.cos(lat) * np.sin(lon), r * np.sin(lat)], 1)
    pts = np.vstack([box, surf])
    pts[0] = np.nan
    if homogeneous:
        w = rng.choice([1.0, -2.0, 0.5], len(pts))
        pts = np.hstack([pts * w[:, None], w[:, None]])
    return pts.astype(dtype)


@st.composite
def cameras(draw):
    cams = []
    for _ in range(draw(st.integers(1, 6))):
        w, h = draw(st.integers(8, 400)), draw(st.integers(8, 400))
        kind = draw(st.sampled_from(["box", "orbit", "ortho", "inside"]))
        if kind == "box":
            eye = np.array([draw(st.floats(-600, 600)) for _ in range(3)]) + [0, 0, 700.0]
            target = np.array([draw(st.floats(-150, 150)) for _ in range(3)])
        elif kind == "inside":  # in the middle of the cloud: points all around, behind included
            eye, target = np.array([1.0, 2.0, 3.0]), np.array([draw(st.floats(-5, 5)), 50.0, 0.0])
        else:  # a low orbit over the cap, looking down or at the limb
            lon = np.radians(draw(st.floats(-30, 30)))
            eye = (MOON_R + draw(st.floats(20, 400))) * np.array([np.cos(lon), np.sin(lon), 0.1])
            target = MOON_R * np.array([np.cos(lon + draw(st.floats(-0.3, 0.3))),
                                        np.sin(lon + draw(st.floats(-0.3, 0.3))), 0.0])
        K = wc.K_from_fov(draw(st.sampled_from([5.0, 30.0, 90.0, 150.0])), w, h)
        if kind == "ortho":
            Ko = wc.K_from_params(draw(st.floats(0.05, 5.0)), draw(st.floats(0.05, 5.0)), w / 2, h / 2)
            cam = wc.Camera.look_at(eye, target, [0.2, 0.3, 1.0], K, w, h)
            cams.append(wc.OrthographicCamera(Ko, cam.R, cam.C, w, h))
        else:
            cams.append(wc.Camera.look_at(eye, target, [0.2, 0.3, 1.0], K, w, h))
    return cams


@settings(max_examples=40)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(10, 4000), cams=cameras(),
       dtype=st.sampled_from([np.float32, np.float64]), homogeneous=st.booleans(),
       ppt=st.sampled_from([1, 16, 300, 5000]), clip=st.booleans(), occlude=st.booleans(), zbuffer=st.booleans(),
       margin=st.sampled_from([0.0, 20.0]))
def test_tiles_equal_brute_force(seed, n, cams, dtype, homogeneous, ppt, clip, occlude, zbuffer, margin):
    pts = scene(seed, n, dtype, homogeneous)
    kw = {"margin_px": margin, "zbuffer": zbuffer, "return_depth_image": zbuffer,
          "body": wc.Ellipsoid.sphere([0, 0, 0], MOON_R) if occlude else None}
    if clip:
        kw.update(near=np.linspace(10.0, 300.0, len(cams)), far=np.linspace(400.0, 2500.0, len(cams)))
    ref, depth_images = brute_force(pts, cams, **kw)
    assert_same(PointTiles(pts, points_per_tile=ppt).project(cams, **kw), ref, depth_images)


def test_tiles_cull_most_of_a_terrain():
    """A terrain seen from a low orbit: the kept tiles hold a small part of it, and the result is exact."""
    h = lunar_heightmap(256, seed=2)
    pts = terrain_on_sphere(h, MOON_R, lat_deg=(-10, 10), lon_deg=(-10, 10), height_scale_m=2.0).points
    cam = wc.Camera.look_at([MOON_R + 30, 0, 0], [MOON_R, 5, 0], [0, 0, 1], wc.K_from_fov(20, 200, 200), 200, 200)
    tiles = PointTiles(pts, points_per_tile=256)
    body = wc.Ellipsoid.sphere([0, 0, 0], MOON_R)
    ref, _ = brute_force(pts, [cam], body=body)
    assert_same(tiles.project([cam], body=body), ref)
    call = validate_call([cam], None, None, None, 0.0, body, None, False, False, None, None)
    kept = tiles.tiles_for(call)[:, 0]
    assert 0 < ref["counts"][0] and tiles.candidates(np.flatnonzero(kept)).size < 0.2 * len(pts)


def test_tiles_behind_the_horizon_are_culled():
    """A camera low over the surface: the body hides the far side; those tiles are not visited (float64 check
    with the geometry core's line-of-sight reference)."""
    rng = np.random.default_rng(1)
    lat, lon = np.radians(rng.uniform(-80, 80, 20000)), rng.uniform(0, 2 * np.pi, 20000)
    lon[:10000] = np.radians(rng.uniform(60, 80, 10000))  # half of them about the limb (seen from +x: 70.5°)
    lat[:10000] = np.radians(rng.uniform(-5, 5, 10000))
    pts = MOON_R * np.stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)], 1)
    body = wc.Ellipsoid.sphere([0, 0, 0], MOON_R * 0.999)
    cam = wc.Camera.look_at([3 * MOON_R, 0, 0], [0, 0, 0], [0, 0, 1], wc.K_from_fov(60, 300, 300), 300, 300)
    tiles = PointTiles(pts, points_per_tile=4)
    call = validate_call([cam], None, None, None, 0.0, body, None, False, False, None, None)
    kept = tiles.tiles_for(call)[:, 0]
    far_side = (tiles.hi[:, 0] < -0.6 * MOON_R)
    assert not kept[far_side].any() and far_side.any()
    blocked = line_of_sight_blocked(body, cam.C, pts)
    assert blocked[tiles.candidates(np.flatnonzero(~kept))].all()  # every culled point is truly hidden
    ref, _ = brute_force(pts, [cam], body=body)
    assert_same(tiles.project([cam], body=body), ref)


def test_grid_shape():
    assert grid_shape_from_extent([100.0, 100.0, 0.0], 64) == (8, 8, 1)
    assert grid_shape_from_extent([0.0, 0.0, 0.0], 64) == (1, 1, 1)
    assert np.prod(grid_shape_from_extent([10.0, 20.0, 30.0], 1000)) <= 1000


def test_bad_input():
    with pytest.raises(ValueError, match="w ≠ 0"):
        PointTiles(np.array([[1.0, 2.0, 3.0, 0.0]]))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        PointTiles([[1.0, 2.0, 3.0]])
    with pytest.raises(ValueError, match="points_per_tile"):
        PointTiles(np.zeros((3, 3)), points_per_tile=0)
    with pytest.raises(ValueError, match=r"native byte order.*dtype >f8; convert it first: points.astype\('float64'\)"):
        PointTiles(np.zeros((3, 3), ">f8"))  # kept (a memory map is not copied): the caller converts
