"""Star detection and centroids on warpcam's PSF images: bias, scatter at the Cramér–Rao bound, sep as a peer,
connected regions against scipy.ndimage.label, flags."""

import numpy as np
import pytest
import sep
from hypothesis import given
from hypothesis import strategies as st
from scipy import ndimage

from warpcam.nav.centroid import (
    FLAG_EDGE,
    FLAG_SATURATED,
    FLAG_SHAPE,
    cramer_rao_xy,
    detect_stars,
    estimate_background,
    label_pixels,
)
from warpcam.render.starfield import Sensor, apply_sensor, splat_gaussians

BKG_E, READ_E = 50.0, 5.0


def _grid_field(rng, flux, size=512, step=24, sigma=1.0):
    g = np.arange(20, size - 20, step, dtype=float)
    X, Y = np.meshgrid(g, g)
    uv = np.column_stack([X.ravel(), Y.ravel()]) + rng.uniform(0, 1, (X.size, 2))
    return uv, splat_gaussians(uv, np.full(len(uv), flux), size, size, sigma_px=sigma, device="cpu")


def _match(xy, uv):
    d = np.linalg.norm(xy[:, None] - uv[None], axis=2)
    j = d.argmin(axis=1)
    assert np.all(d[np.arange(len(xy)), j] < 1.0)
    return j


def test_noiseless_gaussian_fit_is_exact():
    uv, sig = _grid_field(np.random.default_rng(0), 2e4)
    st_ = detect_stars(sig + np.float32(BKG_E), k_sigma=3.0)
    assert len(st_) == len(uv)
    err = st_.xy - uv[_match(st_.xy, uv)]
    # the renderer renormalises a 4σ window: the model differs by < 1e-4 of the flux
    assert np.abs(err).max() < 2e-4


@pytest.mark.parametrize("flux", [1500.0, 8000.0])
def test_bias_and_scatter_at_cramer_rao_bound_and_against_sep(flux):
    """400 stars × 6 noise seeds (Poisson + 5 e⁻ read noise on 50 e⁻ sky): bias < 0.01 px, scatter within
    20 % of the CRB, reported σ within 20 % of the scatter; sep's windowed centroids are no better."""
    rng = np.random.default_rng(1)
    uv, sig = _grid_field(rng, flux)
    ours, sep_err, crb_n, rep = [], [], [], []
    for seed in range(6):
        img, _ = apply_sensor(sig + np.float32(BKG_E), Sensor(read_noise_e=READ_E), exposure_s=1.0, seed=seed,
                              device="cpu")
        s = detect_stars(img, k_sigma=5.0)
        assert np.mean((s.flags & FLAG_SHAPE) > 0) < 0.01  # isolated point sources: (almost) never flagged
        j = _match(s.xy, uv)
        e = s.xy - uv[j]
        crb = np.array([cramer_rao_xy(*uv[k], flux, 1.0, np.sqrt(BKG_E + READ_E**2)) for k in j])
        ours.append(e)
        crb_n.append(e / crb)
        rep.append(np.column_stack([s.sigma_x_px, s.sigma_y_px]) / crb)
        # sep: its own background and detection, then windowed positions (sep's pixel centers are integers)
        data = img.astype(np.float64)
        b = sep.Background(data)
        objs = sep.extract(data - b, 5.0, err=b.globalrms)
        xw, yw, _ = sep.winpos(data - b, objs["x"], objs["y"], np.full(len(objs), 1.0))
        sxy = np.column_stack([xw, yw]) + 0.5
        ok = np.linalg.norm(sxy[:, None] - uv[None], axis=2).min(axis=1) < 1.0
        sep_err.append(sxy[ok] - uv[_match(sxy[ok], uv)])
    ours, crb_n, rep, sep_err = np.vstack(ours), np.vstack(crb_n), np.vstack(rep), np.vstack(sep_err)
    assert np.abs(ours.mean(axis=0)).max() < 0.01
    np.testing.assert_allclose(crb_n.std(axis=0), 1.0, atol=0.2)
    np.testing.assert_allclose(np.median(rep, axis=0), 1.0, atol=0.2)
    assert np.sqrt(np.mean(ours**2)) <= np.sqrt(np.mean(sep_err**2))


def test_saturated_and_edge_stars_are_flagged_and_still_centered():
    uv = np.array([[100.3, 100.7], [1.2, 60.4], [200.6, 254.9]])
    sig = splat_gaussians(uv, np.array([2e5, 2e4, 2e4]), 256, 256, sigma_px=1.2, device="cpu")
    img, _ = apply_sensor(sig + np.float32(BKG_E), Sensor(read_noise_e=READ_E, full_well_e=2e4), exposure_s=1.0,
                          seed=3, device="cpu")
    s = detect_stars(img, saturation=2e4 - 1, psf_sigma_px=1.2)
    j = _match(s.xy, uv)
    flags = dict(zip(j.tolist(), s.flags.tolist(), strict=True))
    assert flags[0] & FLAG_SATURATED and not flags[0] & FLAG_EDGE
    assert flags[1] & FLAG_EDGE and flags[2] & FLAG_EDGE
    assert np.linalg.norm(s.xy[j == 0] - uv[0]) < 0.05  # the fit uses the unsaturated wings


def test_hot_pixels_and_cosmic_rays_are_not_stars():
    rng = np.random.default_rng(5)
    uv, sig = _grid_field(rng, 5000.0, size=256)
    img = sig + np.float32(BKG_E)
    hot = rng.integers(0, 256, (30, 2))
    img[hot[:, 1], hot[:, 0]] += 3000.0
    streak = np.array([[100 + k, 131 + k // 3] for k in range(12)])  # a cosmic-ray track between grid stars
    img[streak[:, 1], streak[:, 0]] += 3000.0
    img, _ = apply_sensor(img, Sensor(read_noise_e=READ_E), exposure_s=1.0, seed=1, device="cpu")
    s = detect_stars(img, min_pixels=3)
    assert len(s) == len(uv) + 1  # hot pixels dropped; the streak is detected ...
    d = np.linalg.norm(s.xy[:, None] - uv[None], axis=2).min(axis=1)
    odd = (s.flags & FLAG_SHAPE) > 0
    assert odd[d > 1.0].all()  # ... and flagged as no point source;
    # stars are flagged only where a hot pixel or the track falls in their 7 × 7 fit window
    junk = np.vstack([hot, streak]) + 0.5
    near = np.abs(s.xy[:, None] - junk[None]).max(axis=2).min(axis=1) < 4.0
    assert not (odd & (d <= 1.0) & ~near).any()


@given(seed=st.integers(0, 2**32 - 1), density=st.floats(0.05, 0.6))
def test_labels_match_scipy_ndimage(seed, density):
    rng = np.random.default_rng(seed)
    m = rng.random((23, 31)) < density
    idx = np.flatnonzero(m.ravel())
    lab = label_pixels(idx, 31)
    ref, n = ndimage.label(m, structure=np.ones((3, 3)))
    ref_l = ref.ravel()[idx]
    assert len(np.unique(lab)) == n
    # the same partition: each of our labels maps to exactly one scipy label and vice versa
    pairs = np.unique(np.column_stack([lab, ref_l]), axis=0)
    assert len(pairs) == n


def test_background_on_a_gradient():
    yy, xx = np.mgrid[0:256, 0:256]
    truth = 40.0 + 0.1 * xx + 0.05 * yy
    img, _ = apply_sensor(truth.astype(np.float32), Sensor(read_noise_e=3.0), exposure_s=1.0, seed=2, device="cpu")
    b = estimate_background(img, tile=32)
    centers = (np.arange(8) + 0.5) * 32 - 0.5  # tile centers in pixel indices
    ref = 40.0 + 0.1 * centers[None, :] + 0.05 * centers[:, None]
    sd_ref = np.sqrt(ref + 9.0 + (0.1 * 32) ** 2 / 12 + (0.05 * 32) ** 2 / 12)  # noise + the in-tile ramp
    np.testing.assert_allclose(b.mean, ref, atol=4 * sd_ref.max() / 32)  # 4σ of a 1024-pixel mean
    assert abs(np.mean(b.mean - ref)) < 0.2
    np.testing.assert_allclose(b.std, sd_ref, rtol=0.1)
    assert np.median(b.std / sd_ref) == pytest.approx(1.0, abs=0.03)


def test_empty_sky_gives_no_stars():
    img, _ = apply_sensor(np.full((128, 128), 50.0, np.float32), Sensor(read_noise_e=5.0), exposure_s=1.0, seed=0,
                          device="cpu")
    assert len(detect_stars(img, k_sigma=6.0)) == 0
    assert len(detect_stars(np.zeros((64, 64)))) == 0


def test_bad_input():
    with pytest.raises(ValueError, match="non-empty"):
        detect_stars(np.zeros(5))
    with pytest.raises(ValueError, match="finite"):
        detect_stars(np.full((16, 16), np.nan))
    with pytest.raises(ValueError, match="method"):
        detect_stars(np.zeros((16, 16)), method="psf")
    with pytest.raises(ValueError, match="tile"):
        estimate_background(np.zeros((16, 16)), tile=4)


@given(seed=st.integers(0, 2**32 - 1), h=st.integers(8, 64), w=st.integers(8, 64),
       kind=st.sampled_from(["noise", "spikes", "constant", "huge", "negative", "stripes"]))
def test_hostile_images_never_crash(seed, h, w, kind):
    """Odd images (spikes, constant, huge or negative values, stripes): no exception, detections on the image
    or flagged."""
    rng = np.random.default_rng(seed)
    img = {"noise": lambda: rng.normal(100, 10, (h, w)),
           "spikes": lambda: np.where(rng.random((h, w)) < 0.05, 1e6, 0.0),
           "constant": lambda: np.full((h, w), 7.0),
           "huge": lambda: rng.uniform(0, 3e38, (h, w)),
           "negative": lambda: -rng.exponential(50, (h, w)),
           "stripes": lambda: np.tile((np.arange(w) % 3 == 0) * 1000.0, (h, 1))}[kind]().astype(np.float32)
    s = detect_stars(img, tile=8, k_sigma=3.0)
    assert len(s.x_px) == len(s.flags) == len(s.n_pixels)
    assert np.all(s.n_pixels >= 3)
    ok = np.isfinite(s.x_px) & (s.x_px >= -1) & (s.x_px <= w + 1) & np.isfinite(s.y_px) & (s.y_px >= -1) & (
        s.y_px <= h + 1)
    assert np.all(ok | (s.flags != 0))
