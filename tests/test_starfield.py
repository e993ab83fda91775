"""Star-field rendering: PSF splatting against the float64 analytic PSF, sensor noise statistics, saturation and
quantisation, determinism, and end-to-end renders of synthetic and Hipparcos skies."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.special import erf

import warpcam as wc
from warpcam.data import StarCatalog, load_hipparcos, synthetic_catalog
from warpcam.geometry.attitude import radec_roll_from_R, star_tracker_camera
from warpcam.render import Sensor, apply_sensor, render_starfield, splat_gaussians


def reference_psf(u, v, flux, width, height, sigma, radius_sigma=4.0):
    """Float64 pixel-integrated Gaussian, truncated at c ± radius_sigma · σ and renormalised (the documented
    model)."""
    half = radius_sigma * sigma
    img = np.zeros((height, width))

    def weights(c):
        lo, hi = math.floor(c - half), math.floor(c + half)
        edges = np.clip(np.arange(lo, hi + 2) - c, -half, half)
        w = np.diff(0.5 * erf(edges / (sigma * math.sqrt(2))))
        return lo, w / w.sum()

    xlo, wx = weights(u)
    ylo, wy = weights(v)
    for j, fy in enumerate(wy):
        for i, fx in enumerate(wx):
            if 0 <= ylo + j < height and 0 <= xlo + i < width:
                img[ylo + j, xlo + i] += flux * fy * fx
    return img


def centroid(img):
    j, i = np.indices(img.shape)
    s = img.sum(dtype=np.float64)
    return (img * (i + 0.5)).sum(dtype=np.float64) / s, (img * (j + 0.5)).sum(dtype=np.float64) / s


@pytest.mark.parametrize("sigma", [1.0, 1.5, 2.5])
@pytest.mark.parametrize("u, v", [(32.0, 40.0), (32.5, 40.5), (32.3, 40.71), (31.97, 39.02), (32.8125, 40.25)])
def test_single_star_flux_centroid_and_pixels(device, sigma, u, v):
    flux = 12345.0
    img = splat_gaussians([[u, v]], [flux], 64, 80, sigma_px=sigma, device=device)
    assert img.shape == (80, 64) and img.dtype == np.float32
    assert abs(img.sum(dtype=np.float64) / flux - 1) < 1e-4
    cu, cv = centroid(img)
    assert abs(cu - u) < 1e-3 and abs(cv - v) < 1e-3
    np.testing.assert_allclose(img, reference_psf(u, v, flux, 64, 80, sigma), rtol=0, atol=2e-6 * flux)


@settings(max_examples=60)
@given(st.floats(20, 44), st.floats(20, 60), st.floats(1.0, 3.0))
def test_sub_pixel_positions_property(u, v, sigma):
    img = splat_gaussians([[u, v]], [1000.0], 64, 80, sigma_px=sigma)
    assert abs(img.sum(dtype=np.float64) / 1000.0 - 1) < 1e-4
    cu, cv = centroid(img)
    assert abs(cu - u) < 1e-3 and abs(cv - v) < 1e-3


def test_edge_star_loses_only_the_off_image_light():
    u, v, flux = -1.3, 10.2, 5000.0
    img = splat_gaussians([[u, v]], [flux], 32, 32, sigma_px=1.5)
    ref = reference_psf(u, v, flux, 32, 32, 1.5)
    assert 0 < img.sum() < 0.5 * flux
    np.testing.assert_allclose(img, ref, rtol=0, atol=2e-6 * flux)
    assert splat_gaussians([[-20.0, 10.0], [10.0, 100.0]], [1.0, 1.0], 32, 32).sum() == 0  # fully off


def test_many_stars_sum_and_threads_are_bitwise_equal():
    rng = np.random.default_rng(5)
    uv = rng.uniform(-5, 261, (20_000, 2))
    flux = rng.uniform(0, 100, 20_000)
    one = splat_gaussians(uv, flux, 256, 256, sigma_px=1.2, threads=1, device="cpu")
    for threads in (2, 3, 8):
        assert np.array_equal(splat_gaussians(uv, flux, 256, 256, sigma_px=1.2, threads=threads, device="cpu"), one)
    subset = np.flatnonzero(rng.random(20_000) < 0.002)
    ref = sum(reference_psf(*uv[k], flux[k], 256, 256, 1.2) for k in subset)
    part = splat_gaussians(uv[subset], flux[subset], 256, 256, sigma_px=1.2)
    np.testing.assert_allclose(part, ref, rtol=0, atol=1e-4)


def test_splat_errors():
    with pytest.raises(ValueError, match=r"uv must have shape \(N, 2\)"):
        splat_gaussians([1.0, 2.0], [1.0], 8, 8)
    with pytest.raises(ValueError, match="flux_e must be non-negative"):
        splat_gaussians([[1.0, 2.0]], [-1.0], 8, 8)
    with pytest.raises(ValueError, match="uv must be finite"):
        splat_gaussians([[np.nan, 2.0]], [1.0], 8, 8)
    with pytest.raises(ValueError, match="sigma_px must be positive"):
        splat_gaussians([[1.0, 2.0]], [1.0], 8, 8, sigma_px=0)
    with pytest.raises(ValueError, match="exceeds the kernel window"):
        splat_gaussians([[1.0, 2.0]], [1.0], 8, 8, sigma_px=10.0)
    with pytest.raises(ValueError, match="threads must be a positive integer"):
        splat_gaussians([[1.0, 2.0]], [1.0], 8, 8, threads=0)


# ---------------------------------------------------------------------------------------------------
# sensor


def test_quantisation_rounds_and_clips():
    e = np.array([[0.0, 0.9, 1.1, 2.9, 3.1, 507.0, 508.0, 511.0, 1000.0]], np.float32)
    out_e, adu = apply_sensor(e, Sensor(shot_noise=False, bit_depth=8, gain_e_per_adu=2.0), exposure_s=1.0)
    assert adu.dtype == np.uint8
    assert adu.tolist() == [[0, 0, 1, 1, 2, 254, 254, 255, 255]]  # round half up (e / 2), clipped at 2⁸ − 1
    np.testing.assert_array_equal(out_e, e)
    _, adu16 = apply_sensor(e, Sensor(shot_noise=False, bit_depth=16), exposure_s=1.0)
    assert adu16.dtype == np.uint16 and adu16.tolist() == [[0, 1, 1, 3, 3, 507, 508, 511, 1000]]
    _, adu12 = apply_sensor(e, Sensor(shot_noise=False, bit_depth=12, gain_e_per_adu=0.1), exposure_s=1.0)
    assert adu12.dtype == np.uint16 and adu12.max() == 4095


def test_full_well_saturates_to_the_top_code():
    e = np.array([[10.0, 50_000.0, 1e9]], np.float32)
    out_e, adu = apply_sensor(e, Sensor(shot_noise=False, full_well_e=20_000.0, bit_depth=16), exposure_s=1.0)
    assert out_e.tolist() == [[10.0, 20_000.0, 20_000.0]]
    assert adu.tolist()[0][1:] == [65535, 65535]
    assert apply_sensor(e, Sensor(shot_noise=False), exposure_s=1.0)[1] is None


def test_noise_statistics(device):
    flat = np.full((512, 512), 100.0, np.float32)
    shot, _ = apply_sensor(flat, Sensor(shot_noise=True), exposure_s=1.0, seed=1, device=device)
    assert np.all(shot == np.round(shot))  # Poisson counts are integers
    assert abs(shot.mean() - 100) < 0.1 and abs(shot.var() / 100 - 1) < 0.02
    read, _ = apply_sensor(flat, Sensor(shot_noise=False, read_noise_e=5.0), exposure_s=1.0, seed=2, device=device)
    assert abs(read.mean() - 100) < 0.05 and abs(read.std() / 5 - 1) < 0.01
    dark, _ = apply_sensor(np.zeros((512, 512), np.float32), Sensor(dark_current_e_s=20.0), exposure_s=0.5, seed=3,
                           device=device)
    assert abs(dark.mean() - 10) < 0.05 and abs(dark.var() / 10 - 1) < 0.02  # Poisson on the dark signal
    bright, _ = apply_sensor(np.full((64, 64), 4e7, np.float32), Sensor(), exposure_s=1.0, device=device)
    assert abs(bright.mean() / 4e7 - 1) < 1e-5 and abs(bright.std() / math.sqrt(4e7) - 1) < 0.05


@pytest.mark.parametrize("lam", [3e3, 2e4, 1e5, 5e5, 1e6, 5e6, 9.99e6, 1.5e7])
def test_shot_noise_is_poisson_at_every_level(lam):
    """Mean and variance λ (Poisson) at every signal level; Warp's own sampler drifts above ~1e4 electrons
    (var/λ 1.006 at 1e5, 1.29 at 1e7). 10⁶ pixels: the standard error of var/λ is 0.0014."""
    flat = np.full((1000, 1000), lam, np.float32)
    shot, _ = apply_sensor(flat, Sensor(), exposure_s=1.0, seed=11)
    ref = np.random.default_rng(11).poisson(lam, flat.shape)  # NumPy's exact sampler, the same statistic
    assert abs(shot.mean(dtype=np.float64) / lam - 1) < 6 / np.sqrt(lam * shot.size)  # 6 standard errors
    assert abs(shot.var(dtype=np.float64) / lam - 1) < 0.007 and abs(ref.var() / lam - 1) < 0.007
    assert np.all(shot == np.round(shot))


def test_noise_is_reproducible_and_thread_independent():
    img = np.random.default_rng(0).uniform(0, 50, (300, 200)).astype(np.float32)
    s = Sensor(read_noise_e=3.0, dark_current_e_s=5.0, bit_depth=12, full_well_e=80.0)
    a = apply_sensor(img, s, exposure_s=0.2, seed=7, threads=1)
    b = apply_sensor(img, s, exposure_s=0.2, seed=7, threads=2)
    c = apply_sensor(img, s, exposure_s=0.2, seed=8, threads=2)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])


def test_sensor_errors():
    with pytest.raises(ValueError, match=r"bit_depth must be an integer in 1\.\.16"):
        Sensor(bit_depth=17)
    with pytest.raises(ValueError, match="read_noise_e must be non-negative"):
        Sensor(read_noise_e=-1)
    with pytest.raises(ValueError, match="full_well_e must be positive"):
        Sensor(full_well_e=0)
    # a gain whose reciprocal (the quantiser's float32 factor) overflows: the full well's, or a given one
    with pytest.raises(ValueError, match=r"gain in use, 0\.0 e/ADU .* too small to quantise"):
        Sensor(full_well_e=5e-324, bit_depth=12)
    with pytest.raises(ValueError, match=r"gain in use, 1e-45 e/ADU .* too small to quantise"):
        Sensor(gain_e_per_adu=1e-45, bit_depth=8)
    assert Sensor(full_well_e=5e-324).gain == 1.0  # no quantisation: the full well only clips
    assert Sensor(full_well_e=4095.0, bit_depth=12).gain == 1.0
    with pytest.raises(ValueError, match=r"electrons must be a \(H, W\) float32 array"):
        apply_sensor(np.zeros((4, 4)), Sensor(), exposure_s=1.0)
    with pytest.raises(ValueError, match="seed must be an integer"):
        apply_sensor(np.zeros((4, 4), np.float32), Sensor(), exposure_s=1.0, seed=-1)


# ---------------------------------------------------------------------------------------------------
# end to end


def test_render_synthetic_field_truth(device):
    cam = star_tracker_camera(12.0, 640, 480, 4.8, 45.0, 20.0, 15.0)
    cat = synthetic_catalog(3000, seed=4, center_radec_deg=(45.0, 20.0), radius_deg=10.0, mag_min=2, mag_max=9)
    sf = render_starfield(cat, cam, exposure_s=0.2, psf_sigma_px=1.3, device=device)
    assert sf.electrons is sf.signal_e and sf.adu is None and sf.electrons.shape == (480, 640)
    # truth: float64 projection of the visible stars, all inside the image
    d = cat.directions()
    uv = wc.project_points(cam.P, d[sf.catalog_index])
    np.testing.assert_allclose(sf.centroids, uv, rtol=0, atol=1e-9)
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < 640) & (uv[:, 1] >= 0) & (uv[:, 1] < 480)
    assert inside.all() and len(sf.x_px) > 100
    all_uv = wc.project_points(cam.P, d)
    front = (d[:, :3] @ cam.R[2]) > 0
    expected = front & (all_uv[:, 0] >= 0) & (all_uv[:, 0] < 640) & (all_uv[:, 1] >= 0) & (all_uv[:, 1] < 480)
    assert sorted(sf.catalog_index) == sorted(np.flatnonzero(expected))
    np.testing.assert_allclose(sf.flux_e, 2.0e6 * 0.2 * 10 ** (-0.4 * sf.mag))
    np.testing.assert_array_equal(sf.ids, cat.ids[sf.catalog_index])
    # light: stars well inside deposit all their flux; the image sum counts them all, plus part of edge stars
    far = (sf.x_px > 8) & (sf.x_px < 632) & (sf.y_px > 8) & (sf.y_px < 472)
    total = sf.electrons.sum(dtype=np.float64)
    assert sf.flux_e[far].sum() * (1 - 1e-5) <= total <= sf.flux_e.sum() * 1.01 + 1e-3 * total


def test_render_hipparcos_sirius_at_the_center():
    hip = load_hipparcos()
    (i,) = np.flatnonzero(hip.ids == 32349)
    d = hip.directions(2024.0)[i, :3]
    ra, dec = math.degrees(math.atan2(d[1], d[0])) % 360, math.degrees(math.asin(d[2]))
    cam = star_tracker_camera(20.0, 1024, 1024, 5.5, ra, dec, 0.0)
    assert abs(radec_roll_from_R(cam.R)[0] - ra) < 1e-9
    sensor = Sensor(read_noise_e=4.0, dark_current_e_s=2.0, full_well_e=1e12, bit_depth=16)
    sf = render_starfield(hip, cam, epoch_jyear=2024.0, mag_limit=6.5, psf_sigma_px=1.5, sensor=sensor, seed=11)
    k = int(np.argmin(sf.mag))
    assert sf.ids[k] == 32349
    assert abs(sf.x_px[k] - 512) < 1e-6 and abs(sf.y_px[k] - 512) < 1e-6
    cut = sf.electrons[500:525, 500:525].astype(np.float64)
    cu, cv = centroid(cut)
    assert abs(cu + 500 - 512) < 0.01 and abs(cv + 500 - 512) < 0.01  # noisy centroid of the brightest star
    assert sf.adu.dtype == np.uint16 and np.all(sf.mag <= 6.5)


def test_render_errors():
    cam = star_tracker_camera(12.0, 64, 48, 4.8, 0, 0, 0)
    cat = StarCatalog([1], [0.0], [0.0], [0.0], [0.0], [np.nan], [1.0], [np.nan])
    with pytest.raises(TypeError, match="catalog must be a StarCatalog"):
        render_starfield(np.zeros((1, 4)), cam)
    with pytest.raises(TypeError, match="camera must be a warpcam Camera"):
        render_starfield(cat, cam.P)
    with pytest.raises(ValueError, match="exposure_s must be non-negative"):
        render_starfield(cat, cam, exposure_s=-1)
    sf = render_starfield(cat, cam)
    assert len(sf.x_px) == 1 and abs(sf.x_px[0] - 32) < 1e-9 and abs(sf.y_px[0] - 24) < 1e-9


@pytest.mark.parametrize(("sigma", "radius_sigma", "tol_px"), [(3.0, 1.0, 1e-3), (3.0, 2.0, 3e-4), (1.0, 2.0, 2e-3),
                                                            (2.0, 3.0, 1e-4)])
def test_short_truncation_keeps_the_centroid(sigma, radius_sigma, tol_px):
    """A PSF truncated at 1–3 σ is symmetric about the star wherever it falls in its pixel: the intensity
    centroid stays within the pixel-phase effect of the star (a window of whole pixels, renormalised, moved
    it 0.31 px at σ = 3 px, 1 σ), the flux is exact, and the pixels are the float64 model's."""
    worst = 0.0
    for u in np.linspace(30.0, 31.0, 21):
        img = splat_gaussians([[u, 40.37]], [1000.0], 64, 80, sigma_px=sigma, radius_sigma=radius_sigma)
        assert abs(img.sum(dtype=np.float64) / 1000.0 - 1) < 1e-5
        worst = max(worst, abs(centroid(img)[0] - u))
        np.testing.assert_allclose(img, reference_psf(u, 40.37, 1000.0, 64, 80, sigma, radius_sigma), rtol=0,
                                   atol=2e-6 * 1000.0)
    assert worst < tol_px
