"""Terrain: height maps, placement on a plane and a sphere, z-buffered rendering and the limb."""

import numpy as np
import OpenImageIO as oiio
import pytest

import warpcam as wc
from warpcam.io.heightmaps import heightmap_from_image
from warpcam.terrain import lunar_heightmap, render_terrain, terrain_on_plane, terrain_on_sphere


def test_plane_points_and_normals_of_a_tilted_plane():
    rows, cols = 20, 30
    r, c = np.mgrid[0:rows, 0:cols]
    h = 0.5 * c + 0.25 * r  # z = 0.5 x/s... with spacing s = 2: dz/dx = 0.25, dz/dy = −0.125
    t = terrain_on_plane(h, spacing_m=2.0)
    np.testing.assert_allclose(t.points[cols + 1], [2.0, -2.0, 0.75])
    n_expected = np.array([-0.25, 0.125, 1.0]) / np.linalg.norm([-0.25, 0.125, 1.0])
    np.testing.assert_allclose(t.normals, np.broadcast_to(n_expected, t.normals.shape), atol=1e-12)


def test_sphere_with_flat_height_is_the_sphere():
    t = terrain_on_sphere(np.zeros((11, 13)), 1737.4e3, center=[1.0, 2.0, 3.0], lat_deg=(-5, 5), lon_deg=(10, 20))
    rel = t.points - [1.0, 2.0, 3.0]
    np.testing.assert_allclose(np.linalg.norm(rel, axis=1), 1737.4e3, rtol=1e-12)
    np.testing.assert_allclose(t.normals, rel / 1737.4e3, atol=1e-9)
    lat = np.degrees(np.arcsin(rel[:, 2] / 1737.4e3))
    assert lat[0] == pytest.approx(5.0) and lat[-1] == pytest.approx(-5.0)  # row 0 is the northern edge


def test_render_depth_is_the_zbuffer_of_the_reference_projection():
    h = lunar_heightmap(96, seed=3, craters=20)
    t = terrain_on_plane(h, spacing_m=10.0, height_scale_m=300.0)
    cam = wc.Camera.look_at([480, -1400, 700], [480, -480, 0], [0, 0, 1], wc.K_from_fov(55, 160, 120), 160, 120)
    img = render_terrain(t, cam, [0.3, 0.2, 1.0])
    uv = wc.project_points(cam.P, t.points)
    depth = wc.depth_from_P(cam.P, t.points)
    inside = (depth > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < 160) & (uv[:, 1] >= 0) & (uv[:, 1] < 120)
    edge = np.min(np.abs(np.stack([uv[:, 0], uv[:, 0] - 160, uv[:, 1], uv[:, 1] - 120])), axis=0)
    assert np.all(edge[inside] > 1e-4)
    idx = np.nonzero(inside)[0]
    pix = np.floor(uv[idx]).astype(int)
    flat = pix[:, 1] * 160 + pix[:, 0]
    expect = np.full(160 * 120, np.inf)
    np.minimum.at(expect, flat, depth[idx])
    # a point within 1e-4 px of a pixel border may land either side in float32: leave its 3 × 3 block out
    near_border = np.any(np.abs(uv[idx] - np.round(uv[idx])) < 1e-4, axis=1)
    sure = np.ones((120, 160), bool)
    for x, y in pix[near_border]:
        sure[max(y - 1, 0):y + 2, max(x - 1, 0):x + 2] = False
    assert sure.mean() > 0.9
    np.testing.assert_allclose(img.depth[sure], expect.reshape(120, 160)[sure], rtol=1e-6)
    # shading: Lambert of the winning point
    hit = img.point_index >= 0
    s = np.array([0.3, 0.2, 1.0]) / np.linalg.norm([0.3, 0.2, 1.0])
    np.testing.assert_allclose(img.shaded[hit], 0.12 * np.clip(t.normals[img.point_index[hit]] @ s, 0, None),
                               rtol=1e-6)
    assert np.isinf(img.depth[~hit]).all() and (img.shaded[~hit] == 0).all()


def test_limb_hides_the_far_side():
    R = 1737.4e3
    t = terrain_on_sphere(np.zeros((90, 180)), R, lat_deg=(-89, 89), lon_deg=(-179, 179))
    C = np.array([R + 100e3, 0.0, 0.0])
    cam = wc.Camera.look_at(C, [0.0, 0.0, 0.0], [0, 0, 1], wc.K_from_fov(170, 512, 512), 512, 512)
    body = wc.Ellipsoid.sphere([0, 0, 0], R)
    r = wc.project(t.points, cam, device="cpu", body=body)
    visible = r.visible[0]
    facing = np.einsum("ij,ij->i", t.normals, C - t.points) > 0
    assert visible.any() and not np.any(visible & ~facing)  # nothing on the far side is seen
    in_view = (r.culled[0] & (wc.CULL_BITS["outside"] | wc.CULL_BITS["behind"])) == 0
    assert np.all(visible[in_view & facing] | (np.abs(np.einsum("ij,ij->i", t.normals, C - t.points)) < 1e3)[
        in_view & facing])


def test_heightmap_16bit_png_round_trip(tmp_path):
    data = (np.arange(40 * 30, dtype=np.uint32).reshape(30, 40) * 53 % 65536).astype(np.uint16)
    path = tmp_path / "h.png"
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(40, 30, 1, "uint16"))
    out.write_image(data[..., None])
    out.close()
    h = heightmap_from_image(path)
    np.testing.assert_array_equal(h, data / 65535.0)


def test_heightmap_errors(tmp_path):
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not a png")
    with pytest.raises(ValueError, match="cannot read height map"):
        heightmap_from_image(bad)
    with pytest.raises(ValueError, match="cannot read height map"):
        heightmap_from_image(tmp_path / "missing.exr")
    with pytest.raises(ValueError, match="2-D grid"):
        terrain_on_plane(np.zeros(5), 1.0)
    with pytest.raises(ValueError, match="spacing_m"):
        terrain_on_plane(np.zeros((3, 3)), 0.0)


def test_lunar_heightmap_is_deterministic_and_cratered():
    a = lunar_heightmap(128, seed=7, craters=50)
    b = lunar_heightmap(128, seed=7, craters=50)
    np.testing.assert_array_equal(a, b)
    flat = lunar_heightmap(128, seed=7, craters=0)
    assert a.min() < flat.min() - 0.05  # bowls go deeper than the noise
    assert a.shape == (128, 128) and np.all(np.isfinite(a))


def test_terrain_on_wgs84_matches_geodetic_and_ellipsoid_normals():
    from warpcam.terrain import terrain_on_body

    rng = np.random.default_rng(4)
    h = rng.uniform(0, 1, (21, 31))
    t = terrain_on_body(h, wc.WGS84, lat_deg=(40, 50), lon_deg=(-125, -115), height_scale_m=3000.0)
    lat = np.repeat(np.linspace(50, 40, 21), 31)
    lon = np.tile(np.linspace(-125, -115, 31), 21)
    np.testing.assert_allclose(t.points, wc.ecef_from_geodetic(lat, lon, 3000.0 * h.ravel()), rtol=0, atol=1e-6)
    flat = terrain_on_body(np.zeros((21, 31)), wc.WGS84, lat_deg=(40, 50), lon_deg=(-125, -115))
    a, b = wc.WGS84.radii[0], wc.WGS84.radii[2]
    q = flat.points / [a, a, b]
    np.testing.assert_allclose(np.einsum("ij,ij->i", q, q), 1.0, atol=1e-12)  # on the ellipsoid
    grad = flat.points / np.array([a, a, b]) ** 2  # ∇ of the implicit surface x²/a² + y²/a² + z²/b²
    np.testing.assert_allclose(flat.normals, grad / np.linalg.norm(grad, axis=1, keepdims=True), atol=1e-12)


def test_terrain_on_a_rotated_moved_body():
    from warpcam.terrain import terrain_on_body

    R_body = wc.R_from_euler([10, 20, 30], "xyz", degrees=True)
    body = wc.Ellipsoid([1e8, 2e7, -3e6], [1737.4e3] * 3, R_body)
    t = terrain_on_body(np.zeros((5, 6)), body, lat_deg=(-2, 2), lon_deg=(0, 3))
    rel = t.points - body.center
    np.testing.assert_allclose(np.linalg.norm(rel, axis=1), 1737.4e3, rtol=1e-12)
    np.testing.assert_allclose(t.normals, rel / 1737.4e3, atol=1e-9)
    np.testing.assert_allclose((rel @ R_body.T)[0], 1737.4e3 * np.array(
        [np.cos(np.radians(2)), 0.0, np.sin(np.radians(2))]), atol=1e-6)  # lat 2°, lon 0° in the body frame
    with pytest.raises(ValueError, match="revolution"):
        terrain_on_body(np.zeros((3, 3)), wc.Ellipsoid([0, 0, 0], [1, 2, 3]))


@pytest.mark.parametrize("size", [300, 1400])
def test_hole_filling_stays_inside_the_limb(size):
    """A flat patch on the Moon's sphere from 100 km, the demo's camera: every rendered pixel has a corner ray
    meeting the sphere (an analytic ray–sphere test), with ``fill_holes=3`` as without (it bled the patch
    2–3 px into the sky past the limb); and where points are sparser than pixels (size 300) the filling covers
    the patch's interior: no empty pixel whose four corner rays all meet the patch, away from its edges."""
    from warpcam import geometry as g
    from warpcam.demo import moon_scene

    R = float(g.MOON.radii[0])
    _, cam, body = moon_scene(64, 1, 100e3, 320, 180, 60.0)
    terrain = terrain_on_sphere(np.zeros((size, size)), R, lat_deg=(0.5, 22.5), lon_deg=(-11.0, 11.0))
    H, W = cam.height, cam.width
    Kinv = np.linalg.inv(cam.K)

    def ray_hits(du, dv, patch=True):  # (H, W): does the ray through (i + du, j + dv) meet the sphere (patch)?
        jj, ii = np.mgrid[0:H, 0:W]
        d = (np.stack([ii + du, jj + dv, np.ones_like(ii, float)], -1) @ Kinv.T) @ cam.R
        b, a, c = d @ cam.C, np.sum(d * d, -1), cam.C @ cam.C - R * R
        disc = b * b - a * c
        t = np.where(disc >= 0, (-b - np.sqrt(np.maximum(disc, 0))) / a, np.nan)
        X = cam.C + t[..., None] * d
        lat = np.degrees(np.arcsin(np.clip(X[..., 2] / R, -1, 1)))
        lon = np.degrees(np.arctan2(X[..., 1], X[..., 0]))
        in_patch = (lat > 0.5) & (lat < 22.5) & (lon > -11) & (lon < 11)
        return (disc >= 0) & in_patch if patch else disc >= 0

    some_corner = np.logical_or.reduce([ray_hits(du, dv, False) for du in (0, 1) for dv in (0, 1)])
    inside = np.logical_and.reduce([ray_hits(du, dv) for du in (-2, 0, 1, 3) for dv in (-2, 0, 1, 3)])
    for fill in (0, 3):
        img = render_terrain(terrain, cam, [0.25, -1.0, 0.1], body=body, device="cpu", fill_holes=fill)
        hit = np.isfinite(img.depth)
        assert hit.any() and not np.any(hit & ~some_corner)
        if fill:
            assert np.count_nonzero(inside & ~hit) == 0
    for bad in (1.7, -1, True):  # 1.7 was taken for 1
        with pytest.raises(ValueError, match="fill_holes must be a whole number of pixels"):
            render_terrain(terrain, cam, [0.25, -1.0, 0.1], body=body, device="cpu", fill_holes=bad)
    if size == 300:  # the sparse patch has holes to fill: the exact z-buffer leaves them
        exact = render_terrain(terrain, cam, [0.25, -1.0, 0.1], body=body, device="cpu")
        assert np.count_nonzero(inside & ~np.isfinite(exact.depth)) > 100
