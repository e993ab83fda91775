"""Star fields on CUDA against the CPU path (collected only where a CUDA device exists)."""

import numpy as np

from warpcam.data import synthetic_catalog
from warpcam.geometry.attitude import star_tracker_camera
from warpcam.render import Sensor, apply_sensor, render_starfield, splat_gaussians


def test_cuda_splat_matches_cpu(cuda_device):
    rng = np.random.default_rng(2)
    uv = rng.uniform(-5, 517, (50_000, 2))
    flux = rng.uniform(0, 1000, 50_000)
    cpu = splat_gaussians(uv, flux, 512, 512, sigma_px=1.7, device="cpu")
    gpu = splat_gaussians(uv, flux, 512, 512, sigma_px=1.7, device=cuda_device)
    np.testing.assert_allclose(gpu, cpu, rtol=1e-5, atol=1e-3)


def test_cuda_sensor_matches_cpu(cuda_device):
    img = np.random.default_rng(3).uniform(0, 200, (256, 300)).astype(np.float32)
    s = Sensor(read_noise_e=3.0, dark_current_e_s=40.0, full_well_e=150.0, bit_depth=10)
    e_cpu, a_cpu = apply_sensor(img, s, exposure_s=0.5, seed=5, device="cpu")
    e_gpu, a_gpu = apply_sensor(img, s, exposure_s=0.5, seed=5, device=cuda_device)
    # same per-pixel random streams; only the math libraries' last bits may differ
    np.testing.assert_allclose(e_gpu, e_cpu, rtol=0, atol=1e-2)
    assert np.mean(a_gpu != a_cpu) < 1e-3


def test_cuda_render_matches_cpu(cuda_device):
    cam = star_tracker_camera(15.0, 800, 600, 5.0, 200.0, -30.0, 40.0)
    cat = synthetic_catalog(20_000, seed=9, center_radec_deg=(200.0, -30.0), radius_deg=12.0)
    cpu = render_starfield(cat, cam, psf_sigma_px=1.2, device="cpu")
    gpu = render_starfield(cat, cam, psf_sigma_px=1.2, device=cuda_device)
    np.testing.assert_array_equal(np.sort(gpu.catalog_index), np.sort(cpu.catalog_index))
    np.testing.assert_allclose(gpu.electrons, cpu.electrons, rtol=1e-5, atol=1e-2)
