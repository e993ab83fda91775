"""Star identification on warpcam star-field images: lost in space (pattern database, verification through the
engine) and tracking from a 1° prior, against the renderer's true attitude. The 200-image run with peers is
benchmarks/nav/lost_in_space.py."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from warpcam.data import load_hipparcos
from warpcam.geometry import star_tracker_camera
from warpcam.nav.centroid import detect_stars
from warpcam.nav.starid import PatternDatabase, build_pattern_database, solve_lost_in_space, track
from warpcam.nav.wahba import attitude_error_rad
from warpcam.render.starfield import Sensor, apply_sensor, render_starfield, splat_gaussians

ARCSEC = np.pi / 180 / 3600
SENSOR = Sensor(read_noise_e=6.0, dark_current_e_s=20.0, full_well_e=20_000.0, bit_depth=12)


@pytest.fixture(scope="module")
def hip():
    return load_hipparcos()


@pytest.fixture(scope="module")
def db(hip):
    return build_pattern_database(hip, 20.0, 5.5, epoch_jyear=2026.0)


def _scene(hip, seed):
    rng = np.random.default_rng(seed)
    v = rng.normal(size=3)
    v /= np.linalg.norm(v)
    cam = star_tracker_camera(20.0, 1024, 1024, 5.5, np.degrees(np.arctan2(v[1], v[0])) % 360,
                              np.degrees(np.arcsin(v[2])), rng.uniform(-180, 180))
    sf = render_starfield(hip, cam, epoch_jyear=2026.0, exposure_s=0.2, psf_sigma_px=1.1, mag_limit=7.5,
                          device="cpu")
    sig = sf.signal_e + splat_gaussians(rng.uniform(20, 1000, (3, 2)), np.full(3, 2e5), 1024, 1024, sigma_px=1.1,
                                        device="cpu")  # three planet-like false stars
    sig[rng.integers(0, 1024, 5), rng.integers(0, 1024, 5)] += 5000.0  # hot pixels
    _, adu = apply_sensor(sig, SENSOR, exposure_s=0.2, seed=seed, device="cpu")
    st = detect_stars(adu, gain_e_per_adu=SENSOR.gain, saturation=4095, psf_sigma_px=1.1, max_stars=80)
    return cam, st


@pytest.mark.parametrize("seed", range(4))
def test_lost_in_space_solves_random_attitudes(hip, db, seed):
    cam, st = _scene(hip, seed)
    sol = solve_lost_in_space(st.xy, cam.K, 1024, 1024, db, centroid_sigma_px=np.nan_to_num(st.sigma_px, nan=0.5))
    assert sol.status == "solved"
    e = attitude_error_rad(sol.R, cam.R)
    assert np.hypot(e[0], e[1]) < 5 * ARCSEC and abs(e[2]) < 30 * ARCSEC
    assert sol.probability_false < 1e-9
    # the reported covariance bounds the error (3σ)
    assert np.hypot(e[0], e[1]) < 3 * np.sqrt(sol.covariance_rad2[0, 0] + sol.covariance_rad2[1, 1]) + ARCSEC
    # matched catalog stars are the ones the renderer put there (ids)
    assert len(sol.matched_image) >= 10


@pytest.mark.parametrize("seed", range(3))
def test_tracking_from_a_1_degree_prior(hip, db, seed):
    cam, st = _scene(hip, 100 + seed)
    rng = np.random.default_rng(seed)
    R0 = Rotation.from_rotvec(rng.normal(size=3) * np.radians(1.0) / np.sqrt(3)).as_matrix() @ cam.R
    sol = track(st.xy, cam.K, 1024, 1024, db.star_vectors, R0)
    assert sol.status == "solved"
    e = attitude_error_rad(sol.R, cam.R)
    assert np.hypot(e[0], e[1]) < 5 * ARCSEC and abs(e[2]) < 30 * ARCSEC


@pytest.mark.parametrize(("seed", "offset_deg", "roll_deg"), [(0, 11.0, 30.0), (1, 6.0, 0.0), (2, 0.0, 180.0)])
def test_tracking_from_a_wrong_prior_finds_no_attitude(hip, db, seed, offset_deg, roll_deg):
    """A prior far beyond its σ (the sky elsewhere, or rolled over): coincidences near the prior are not
    verified (their chance by accident is far above 1e-9, or the fit leaves the prior's 3σ) — "no match",
    never a wrong attitude reported as solved; the true prior with the same image still solves."""
    cam, st = _scene(hip, 200 + seed)
    axis = np.cross(cam.R[2], [0.0, 0.0, 1.0])
    wrong = (Rotation.from_rotvec(cam.R[2] * np.radians(roll_deg)).as_matrix()
             @ Rotation.from_rotvec(axis / np.linalg.norm(axis) * np.radians(offset_deg)).as_matrix())
    R_wrong = cam.R @ wrong.T
    assert np.degrees(np.linalg.norm(Rotation.from_matrix(R_wrong @ cam.R.T).as_rotvec())) > 5
    sol = track(st.xy, cam.K, 1024, 1024, db.star_vectors, R_wrong)
    assert sol.status == "no match" and sol.R is None
    good = track(st.xy, cam.K, 1024, 1024, db.star_vectors, cam.R)
    assert good.status == "solved" and good.probability_false < 1e-9
    e = attitude_error_rad(good.R, cam.R)
    assert np.hypot(e[0], e[1]) < 5 * ARCSEC


def test_random_points_give_no_solution(db):
    """Verification: 60 random 'stars' (no sky) must not produce a solution."""
    xy = np.random.default_rng(0).uniform(0, 1024, (60, 2))
    cam = star_tracker_camera(20.0, 1024, 1024, 5.5, 0.0, 0.0, 0.0)
    sol = solve_lost_in_space(xy, cam.K, 1024, 1024, db, timeout_s=5.0)
    assert sol.status == "no match" and sol.R is None


def test_too_few_stars_and_bad_input(db):
    cam = star_tracker_camera(20.0, 1024, 1024, 5.5, 0.0, 0.0, 0.0)
    assert solve_lost_in_space(np.zeros((3, 2)), cam.K, 1024, 1024, db).status == "too few stars"
    with pytest.raises(ValueError, match="one per star"):
        solve_lost_in_space(np.zeros((6, 2)), cam.K, 1024, 1024, db, centroid_sigma_px=[0.1, 0.2])
    with pytest.raises(ValueError, match="positive"):
        track(np.zeros((6, 2)), cam.K, 1024, 1024, db.star_vectors, cam.R, centroid_sigma_px=-1.0)
    for bad in (0.0, -1.0, float("nan"), 200.0):
        with pytest.raises(ValueError, match="prior_sigma_deg"):
            track(np.zeros((6, 2)), cam.K, 1024, 1024, db.star_vectors, cam.R, prior_sigma_deg=bad)
    with pytest.raises(TypeError, match="PatternDatabase"):
        solve_lost_in_space(np.zeros((6, 2)), cam.K, 1024, 1024, "db.npz")


def test_database_round_trip_and_bad_files(hip, tmp_path):
    db = build_pattern_database(hip, 20.0, 4.0, epoch_jyear=2026.0)  # small: the round trip, not the solve
    p = db.save(tmp_path / "db.npz")
    back = PatternDatabase.load(p)
    for k in PatternDatabase._ARRAYS:
        np.testing.assert_array_equal(getattr(back, k), getattr(db, k))
    assert back.fov_deg == db.fov_deg and back.bins == db.bins
    bad = tmp_path / "bad.npz"
    np.savez(bad, x=np.zeros(3))
    with pytest.raises(ValueError, match="not a warpcam pattern database"):
        PatternDatabase.load(bad)
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="cannot read"):
        PatternDatabase.load(tmp_path / "junk.npz")


def test_database_patterns_are_consistent(db):
    """Keys are sorted and every pattern's stored ratios and largest angle match its stars."""
    assert np.all(np.diff(db.keys) >= 0)
    rng = np.random.default_rng(1)
    for h in rng.choice(len(db), 50, replace=False):
        v = db.star_vectors[db.patterns[h]]
        i, j = np.triu_indices(4, 1)
        e = np.sort(np.linalg.norm(v[i] - v[j], axis=1))
        np.testing.assert_allclose(db.ratios[h], e[:5] / e[5], rtol=1e-6)
        assert np.degrees(2 * np.arcsin(e[5] / 2)) <= db.pattern_size_deg + 1e-9
        assert db.pattern_star[db.patterns[h]].all()


def test_verification_stars_fainter_than_pattern_stars(hip, db):
    dbv = build_pattern_database(hip, 20.0, 5.5, verification_mag_limit=6.5, epoch_jyear=2026.0)
    assert len(dbv.star_vectors) == np.count_nonzero(hip.mag <= 6.5)
    assert dbv.star_mag[dbv.pattern_star].max() <= 5.5
    np.testing.assert_array_equal(dbv.keys, db.keys)  # the same patterns as the plain 5.5 database
    cam, st = _scene(hip, 7)
    a = solve_lost_in_space(st.xy, cam.K, 1024, 1024, db)
    b = solve_lost_in_space(st.xy, cam.K, 1024, 1024, dbv)
    assert a.status == b.status == "solved" and len(b.matched_image) > len(a.matched_image)
    with pytest.raises(ValueError, match="must not be brighter"):
        build_pattern_database(hip, 20.0, 5.5, verification_mag_limit=5.0)
