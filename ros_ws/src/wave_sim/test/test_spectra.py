"""Spectra against closed forms: Eq. 26 in its ITTC form, PM-shape identities, Hs = 4√m0, JONSWAP A_γ."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import gamma as gamma_fn

from wave_sim import spectra as sp

G = sp.G
GRID = np.linspace(0.05, 6.0, 2000)  # rad/s, covers every peak used below


def around_peak(wp: float) -> np.ndarray:
    """[0.4, 6]·ωp: exp(−B/ω⁴) stays > 1e-22 there, so ratios never meet 0/0 underflow."""
    return np.linspace(0.4 * wp, 6.0 * wp, 2000)


def _quad_m0(fn) -> float:
    """m0 by adaptive quadrature (independent of the trapezoid rule in spectral_moment)."""
    val, _ = quad(lambda w: float(fn(np.array([w]))[0]), 0.0, np.inf, limit=400)
    return val


@pytest.mark.parametrize('hs', [0.3, 1.0, 2.5])
def test_ittc_single_equals_the_ittc_closed_form_typed_out(hs):
    # 0.78/w^5 exp(-3.11/(Hs^2 w^4)) typed out independently; only rounding differs -> 1e-9 relative.
    ref = 0.78 / GRID**5 * np.exp(-3.11 / (hs**2 * GRID**4))
    np.testing.assert_allclose(sp.ittc_single(GRID, hs), ref, rtol=1e-9, atol=0.0)
    # 0.78 is Phillips' alpha g^2 rounded: 8.1e-3 * g^2 = 0.7790 (g = 9.80665), 0.13% away
    assert 8.1e-3 * G**2 == pytest.approx(0.78, rel=2e-3)


@pytest.mark.parametrize('hs', [0.5, 1.0, 3.0])
def test_m0_is_hs2_over_16_only_for_b_equal_4a_so_3_11_is_0_32_percent_high(hs):
    """Which Eq. 26 constant makes Hs = 4√m0: m0 = A/(4B) = Hs²/16 needs B·Hs² = 4A = 3.12.

    By quadrature (independent of the closed form): the shape with 3.12 has m0 = Hs²/16 to 1e-9;
    the implemented ITTC constant 3.11 gives m0 = 4·0.78/3.11 × Hs²/16 = 1.0032 × Hs²/16.
    """
    assert 4 * sp.ITTC1_A == pytest.approx(3.12, rel=1e-12)
    m0_exact = _quad_m0(lambda w: sp._pm_shape(w, sp.ITTC1_A, 4 * sp.ITTC1_A / hs**2))
    assert m0_exact == pytest.approx(hs**2 / 16, rel=1e-9)
    m0 = _quad_m0(lambda w: sp.ittc_single(w, hs))
    assert sp.ITTC1_B == 3.11
    assert m0 / (hs**2 / 16) == pytest.approx(4 * 0.78 / 3.11, rel=1e-9)
    assert 100 * (m0 / (hs**2 / 16) - 1) == pytest.approx(0.32, abs=0.005)  # docs/sea_and_ship.md


@pytest.mark.parametrize('hs', [0.5, 1.0, 3.0])
def test_ittc_single_is_pm_and_ittc_two_with_matching_parameters(hs):
    # All three are A/w^5 exp(-B/w^4). Matching B = 3.11/Hs^2 makes the shapes identical, so the
    # ratio is the constant ratio of the A's (closed form), to 1e-9 on the grid.
    tp = sp.ittc_single_tp(hs)  # PM: B = 5/4 wp^4 = 3.11/Hs^2
    grid = around_peak(2 * math.pi / tp)
    assert (2 * math.pi / tp) ** 4 == pytest.approx(0.8 * 3.11 / hs**2, rel=1e-12)
    a_pm = 5.0 / 16.0 * hs**2 * (2 * math.pi / tp) ** 4  # = 3.11/4 = 0.7775
    np.testing.assert_allclose(
        sp.ittc_single(grid, hs) / sp.pierson_moskowitz(grid, hs, tp), 0.78 / a_pm, rtol=1e-9
    )
    assert 0.78 / a_pm == pytest.approx(0.78 / 0.7775, rel=1e-12)
    t1 = (691.0 * hs**2 / 3.11) ** 0.25  # ITTC-2: B = 691/T1^4 = 3.11/Hs^2
    np.testing.assert_allclose(
        sp.ittc_single(grid, hs) / sp.ittc_two(grid, hs, t1),
        0.78 / (173.0 * 3.11 / 691.0),
        rtol=1e-9,
    )


def test_ittc_two_and_pm_share_the_peak():
    # ittc_two_t1 converts Tp -> T1 so that B agrees: ratio constant = 4*173/691.
    hs, tp = 2.0, 7.0
    grid = around_peak(2 * math.pi / tp)
    ratio = sp.ittc_two(grid, hs, sp.ittc_two_t1(tp)) / sp.pierson_moskowitz(grid, hs, tp)
    np.testing.assert_allclose(ratio, 4 * 173.0 / 691.0, rtol=1e-9)
    assert tp / sp.ittc_two_t1(tp) == pytest.approx(1.296, abs=1e-3)


@pytest.mark.parametrize(
    'name,hs,tp',
    [
        ('ittc_single', 1.0, 0.0),
        ('ittc_single', 3.0, 0.0),
        ('ittc_two', 1.0, 5.0),
        ('pierson_moskowitz', 2.0, 8.0),
        ('jonswap', 2.0, 8.0),
    ],
)
def test_every_spectrum_integrates_to_its_hs(name, hs, tp):
    # Acceptance: 4*sqrt(m0) within 1% of Hs (Eq. 26's rounded constants give +0.16%, ITTC-2 +0.07%).
    fn = (lambda w: sp.spectrum(name, w, hs, tp)) if tp else (lambda w: sp.ittc_single(w, hs))
    m0 = _quad_m0(fn)
    assert 4 * math.sqrt(m0) == pytest.approx(hs, rel=0.01)
    w = np.geomspace(0.05, 60.0, 200001)
    assert sp.hs_from_spectrum(w, fn(w)) == pytest.approx(4 * math.sqrt(m0), rel=1e-4)


def test_moments_match_closed_form():
    # m_n = A/4 B^((n-4)/4) Gamma((4-n)/4) for the PM shape; trapezoid on a fine grid to 1e-4.
    hs = 1.5
    a, b = 0.78, 3.11 / hs**2
    w = np.geomspace(0.05, 200.0, 400001)
    s = sp.ittc_single(w, hs)
    for n in (0, 1, 2):
        ref = a / 4 * b ** ((n - 4) / 4) * gamma_fn((4 - n) / 4)
        assert sp.spectral_moment(w, s, n) == pytest.approx(ref, rel=1e-4)
    assert sp.spectral_moment(w, s, 0) == pytest.approx(a / (4 * b), rel=1e-6)


@pytest.mark.parametrize('gam', [1.0, 2.0, 3.3, 5.0, 7.0])
def test_jonswap_normalisation_by_integration(gam):
    hs, tp = 2.0, 8.0
    wp = 2 * math.pi / tp

    def unnormalised(w):
        sig = np.where(w <= wp, 0.07, 0.09)
        return sp.pierson_moskowitz(w, hs, tp) * gam ** np.exp(-0.5 * ((w - wp) / (sig * wp)) ** 2)

    # the exact normaliser (Hs^2/16)/m0 vs DNV's 1 - 0.287 ln(gamma): DNV quotes it as an
    # approximation for 1 <= gamma <= 7. It is within 2% of the exact one (1.8% at gamma = 7),
    # i.e. within 1% in Hs = 4 sqrt(m0), the acceptance tolerance.
    exact = (hs**2 / 16) / _quad_m0(unnormalised)
    assert sp.jonswap_normalisation(gam) == pytest.approx(1 - 0.287 * math.log(gam), rel=1e-15)
    assert sp.jonswap_normalisation(gam) == pytest.approx(exact, rel=0.02)
    assert 4 * math.sqrt(_quad_m0(lambda w: sp.jonswap(w, hs, tp, gam))) == pytest.approx(
        hs, rel=0.01
    )


def test_jonswap_gamma_one_is_pm_and_peaks():
    np.testing.assert_allclose(
        sp.jonswap(GRID, 2.0, 8.0, 1.0), sp.pierson_moskowitz(GRID, 2.0, 8.0), rtol=1e-12
    )
    w = np.linspace(0.3, 3.0, 270001)
    assert w[np.argmax(sp.jonswap(w, 2.0, 8.0))] == pytest.approx(2 * math.pi / 8.0, abs=1e-3)
    # Eq. 26 peak: wp^4 = 4B/5 (closed form); grid step 1e-5 rad/s
    assert w[np.argmax(sp.ittc_single(w, 1.0))] == pytest.approx(
        2 * math.pi / sp.ittc_single_tp(1.0), abs=2e-5
    )
    assert sp.ittc_single_tp(1.0) == pytest.approx(5.003, abs=1e-3)


def test_edge_values_and_errors():
    w = np.array([-1.0, 0.0, 1.0])
    assert sp.ittc_single(w, 1.0)[:2].tolist() == [0.0, 0.0]
    assert np.all(sp.ittc_single(w, 0.0) == 0.0)
    assert sp.ittc_single(np.float64(1.0), 1.0).shape == ()
    with pytest.raises(ValueError, match='tp_s'):
        sp.pierson_moskowitz(w, 1.0, 0.0)
    with pytest.raises(ValueError, match='gamma'):
        sp.jonswap(w, 1.0, 5.0, gamma=0.5)
    with pytest.raises(ValueError, match='unknown spectrum'):
        sp.spectrum('bretschneider', w, 1.0, 5.0)
