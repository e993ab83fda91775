"""Apparent star directions against pyerfa (eraAb, eraPmpx, eraEpv00), and the star-field renderer using them."""

import erfa
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from warpcam.data.catalogs import MAS_RAD, StarCatalog
from warpcam.geometry import star_tracker_camera
from warpcam.nav.aberration import (
    AU_M,
    C_M_S,
    apparent_directions,
    earth_state_approx,
    observed_from_barycentric,
    proper_from_natural,
)
from warpcam.render.starfield import render_starfield


def _unit(rng, n):
    u = rng.normal(size=(n, 3))
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def _angle(a, b):
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1))


@given(seed=st.integers(0, 2**32 - 1), speed=st.floats(0.0, 3e5))
def test_aberration_matches_erfa_ab(seed, speed):
    rng = np.random.default_rng(seed)
    u = _unit(rng, 8)
    v = _unit(rng, 1)[0] * speed
    b = v / C_M_S
    # eraAb's solar-potential term vanishes for an observer far from the Sun (s → ∞) ...
    ref = erfa.ab(u, b, 1e15, np.sqrt(1 - b @ b))
    assert _angle(proper_from_natural(u, v), ref).max() < 1e-14
    # ... and at 1 au is at most the Sun's Schwarzschild radius (1.97e-8 au) times β: < 1 µas.
    ref1 = erfa.ab(u, b, 1.0, np.sqrt(1 - b @ b))
    assert _angle(proper_from_natural(u, v), ref1).max() <= 2e-8 * np.linalg.norm(b) + 1e-15


def test_annual_aberration_size():
    """A star 90° from the apex moves by β/√(1−β²)... ≈ 20.49″ for 29.78 km/s; one at the apex not at all."""
    u = np.array([[1.0, 0, 0], [0, 1.0, 0]])
    out = proper_from_natural(u, [0.0, 29_780.0, 0.0])
    beta = 29_780.0 / C_M_S
    assert _angle(out[0], u[0]) == pytest.approx(np.arcsin(beta), rel=1e-9)  # exact: sin θ' = β at θ = 90°
    assert _angle(out[1], u[1]) < 1e-15


@given(seed=st.integers(0, 2**32 - 1))
def test_parallax_matches_erfa_pmpx(seed):
    rng = np.random.default_rng(seed)
    ra, dec = rng.uniform(0, 2 * np.pi, 10), rng.uniform(-1.5, 1.5, 10)
    plx = rng.uniform(0, 800, 10)
    pob = rng.normal(size=3) * 1.2
    u = np.column_stack([np.cos(dec) * np.cos(ra), np.cos(dec) * np.sin(ra), np.sin(dec)])
    ref = erfa.pmpx(ra, dec, 0.0, 0.0, plx / 1000.0, 0.0, 0.0, pob)
    assert _angle(observed_from_barycentric(u, plx, pob), ref).max() < 1e-15


def test_catalog_apparent_directions_match_erfa_chain():
    """Proper motion to 2026.5, parallax from the Earth's barycentric position, aberration with its velocity."""
    rng = np.random.default_rng(1)
    n = 200
    cat = StarCatalog(np.arange(n), rng.uniform(0, 2 * np.pi, n), np.arcsin(rng.uniform(-1, 1, n)),
                      rng.normal(scale=300, size=n), rng.normal(scale=300, size=n), rng.uniform(0, 500, n),
                      rng.uniform(0, 6, n), np.full(n, np.nan), epoch_jyear=1991.25)
    epoch = 2026.5
    jd = 2451545.0 + (epoch - 2000.0) * 365.25
    _, (pb, vb) = erfa.epv00(jd, 0.0)
    v_m_s = np.asarray(vb) * AU_M / 86400.0
    got = apparent_directions(cat, epoch_jyear=epoch, velocity_m_s=v_m_s, position_au=pb)[:, :3]
    pr = cat.pm_ra_mas_yr * MAS_RAD / np.cos(cat.dec_rad)  # eraPmpx takes dα/dt, not μα*
    p = erfa.pmpx(cat.ra_rad, cat.dec_rad, pr, cat.pm_dec_mas_yr * MAS_RAD, cat.parallax_mas / 1000.0, 0.0,
                  epoch - cat.epoch_jyear, pb)
    b = np.asarray(vb) / (C_M_S * 86400.0 / AU_M)
    ref = erfa.ab(p, b, np.linalg.norm(pb), np.sqrt(1 - b @ b))
    # eraPmpx adds the Rømer light-time correction to the interval (≤ 8 min of proper motion) and propagates
    # linearly; both are ≤ 0.01 mas here.
    assert _angle(got, ref).max() < 0.02 * MAS_RAD


@pytest.mark.parametrize("epoch", [1960.0, 1991.25, 2000.0, 2013.7, 2026.5, 2040.1, 2049.0])
def test_earth_velocity_approx_against_epv00(epoch):
    jd = 2451545.0 + (epoch - 2000.0) * 365.25
    _, (pb, vb) = erfa.epv00(jd, 0.0)
    pos, vel = earth_state_approx(epoch)
    v_ref = np.asarray(vb) * AU_M / 86400.0
    assert np.linalg.norm(vel - v_ref) < 0.001 * np.linalg.norm(v_ref)
    assert np.linalg.norm(pos - np.asarray(pb)) < 0.01
    # in aberration terms: < 0.03″ everywhere on the sky
    u = _unit(np.random.default_rng(0), 500)
    assert _angle(proper_from_natural(u, vel), proper_from_natural(u, v_ref)).max() < 30 * MAS_RAD


def test_renderer_uses_apparent_directions():
    rng = np.random.default_rng(3)
    n = 400
    dec = np.arcsin(rng.uniform(0.7, 1.0, n))
    cat = StarCatalog(np.arange(n), rng.uniform(0, 2 * np.pi, n), dec, np.zeros(n), np.zeros(n),
                      np.full(n, 100.0), np.full(n, 4.0), np.full(n, np.nan), epoch_jyear=2000.0)
    cam = star_tracker_camera(20.0, 512, 512, 5.5, 30.0, 80.0, 10.0)
    v = np.array([-25e3, 15e3, 5e3])
    sf0 = render_starfield(cat, cam, device="cpu")
    sf = render_starfield(cat, cam, device="cpu", observer_velocity_m_s=v, observer_position_au=[0.5, -0.8, 0.1])
    d = apparent_directions(cat, velocity_m_s=v, position_au=[0.5, -0.8, 0.1])[sf.catalog_index, :3]
    x = d @ cam.M.T
    np.testing.assert_allclose(sf.centroids, x[:, :2] / x[:, 2:], atol=1e-9)
    _, i0, i1 = np.intersect1d(sf0.ids, sf.ids, return_indices=True)
    shift = np.linalg.norm(sf.centroids[i1] - sf0.centroids[i0], axis=1)
    f_px = cam.K[0, 0]
    assert 5 * 1000 * MAS_RAD * f_px < shift.max() < 30 * 1000 * MAS_RAD * f_px  # ~20″ aberration, in pixels


def test_bad_input():
    with pytest.raises(ValueError, match="slower than light"):
        proper_from_natural([[1.0, 0, 0]], [C_M_S, 0, 0])
    with pytest.raises(ValueError, match="unit vectors"):
        proper_from_natural([[2.0, 0, 0]], [0, 0, 0])
    with pytest.raises(ValueError, match="parallax_mas must have shape"):
        observed_from_barycentric([[1.0, 0, 0]], [1.0, 2.0], [0, 0, 1])
    with pytest.raises(ValueError, match="shape"):
        proper_from_natural([1.0, 0, 0], [0, 0, 0])
