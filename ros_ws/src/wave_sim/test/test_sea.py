"""Sea presets, config validation, wave synthesis statistics and measured records."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad

from wave_sim import spectra as sp
from wave_sim.sea import (
    PRESETS,
    MeasuredRecord,
    SeaConfig,
    SeaError,
    WaveField,
    load_record,
    resample,
    resolved_hs_tp,
    spreading_function,
)
from wavecomp_common.config import ConfigError, from_mapping

BUOY = Path('/work/shared/data/datawell_dwr_2005/heave.csv')


# ------------------------------------------------------------------ presets and config


def test_presets_cover_beaufort_and_wmo_codes():
    assert [f'beaufort_{i}' for i in range(9)] + [f'wmo_{i}' for i in range(7)] == list(PRESETS)
    assert PRESETS['beaufort_4'].hs_m == pytest.approx(1.0)
    assert 1.25 <= PRESETS['wmo_4'].hs_m <= 2.5
    for name, p in PRESETS.items():
        assert p.tp_s > 0 and p.source
        if p.hs_m > 0:  # Tp = fully developed ITTC/PM peak, 5.00 sqrt(Hs), rounded to 0.01 s
            assert p.tp_s == pytest.approx(5.003 * math.sqrt(p.hs_m), abs=0.01), name
    hs = [PRESETS[f'beaufort_{i}'].hs_m for i in range(9)]
    assert hs == sorted(hs)


def test_resolved_hs_tp():
    assert resolved_hs_tp(SeaConfig()) == (1.0, pytest.approx(sp.ittc_single_tp(1.0)))
    assert resolved_hs_tp(SeaConfig(hs_m=2.0)) == (2.0, pytest.approx(sp.ittc_single_tp(2.0)))
    assert resolved_hs_tp(SeaConfig(spectrum='jonswap', preset='wmo_4')) == (1.875, 6.85)
    assert resolved_hs_tp(SeaConfig(spectrum='jonswap', tp_s=9.0)) == (1.0, 9.0)
    assert resolved_hs_tp(
        SeaConfig(preset='custom', spectrum='pierson_moskowitz', hs_m=0.7, tp_s=4.0)
    ) == (0.7, 4.0)


@pytest.mark.parametrize(
    'kwargs,words',
    [
        ({'preset': 'beaufort_9'}, ['preset', "'beaufort_9'", 'beaufort_8']),
        ({'hs_m': 25.0}, ['hs_m', '25.0', '[0.0, 20.0] m']),
        ({'n_components': 8}, ['n_components', '8', '[16, 8192]']),
        ({'gamma': 0.5}, ['gamma', '0.5', '[1.0, 7.0]']),
        ({'tp_s': 6.0}, ['tp_s', '6.0', 'ittc_single']),
        ({'preset': 'custom'}, ['hs_m', 'custom']),
        ({'preset': 'custom', 'hs_m': 1.0, 'spectrum': 'jonswap'}, ['tp_s', 'custom']),
        ({'omega_min_rad_s': 2.0, 'omega_max_rad_s': 1.0}, ['omega_min_rad_s', 'omega_max_rad_s']),
    ],
)
def test_invalid_config_names_field_value_range(kwargs, words):
    with pytest.raises(SeaError) as ei:
        SeaConfig(**kwargs)
    assert isinstance(ei.value, ConfigError)
    for w in words:
        assert w in str(ei.value)


def test_config_from_mapping():
    cfg = from_mapping(SeaConfig, {'preset': 'wmo_3', 'spectrum': 'jonswap', 'n_components': 300})
    assert cfg.n_components == 300
    with pytest.raises(ConfigError, match='sea.hs_m'):
        from_mapping(SeaConfig, {'hs_m': -1.0}, 'sea')


# ------------------------------------------------------------------ synthesis


def test_equal_energy_strata_and_band_match_closed_form_cdf():
    # Eq. 26 has the closed-form cumulative energy F(w) = exp(-B/w^4) (B = 3.11/Hs^2).
    cfg = SeaConfig(n_components=256)
    f = WaveField.from_config(cfg, seed=7)
    b = 3.11
    lo, hi = ((b / -math.log(q)) ** 0.25 for q in (0.001, 0.999))
    assert f.band == (pytest.approx(lo, rel=1e-3), pytest.approx(hi, rel=1e-3))
    # one frequency inside each equal-energy stratum (position in stratum in [0, 1]; 1e-3 slack
    # for the numerically integrated CDF)
    pos = (np.exp(-b / np.sort(f.omegas) ** 4) - 0.001) / (0.998 / 256) - np.arange(256)
    assert np.all(pos > -1e-3) and np.all(pos < 1 + 1e-3)
    # equal amplitudes carrying the band energy 0.998 m0, m0 = A/(4B)
    np.testing.assert_allclose(f.amplitudes, f.amplitudes[0])
    assert np.sum(f.amplitudes**2) / 2 == pytest.approx(0.998 * 0.78 / (4 * b), rel=1e-3)
    np.testing.assert_allclose(f.wavenumbers, f.omegas**2 / sp.G)


@pytest.mark.parametrize(
    'cfg',
    [
        SeaConfig(),
        SeaConfig(spectrum='jonswap', preset='wmo_4'),
        SeaConfig(spectrum='pierson_moskowitz', preset='beaufort_6', spreading_s=10.0),
    ],
    ids=['ittc_single', 'jonswap', 'pm_spread'],
)
def test_three_hour_record_hs_within_3_percent(cfg):
    # Acceptance: 4*std of a seeded 3-hour time series within 3% of the target Hs. With equal
    # amplitudes and incommensurate frequencies the sample variance converges to sum(a^2)/2 as
    # 1/T; the remaining terms are the 0.2% band cut and Eq. 26's +0.16% constant.
    f = WaveField.from_config(cfg, seed=2024)
    eta = f.elevation(np.arange(0.0, 3 * 3600.0, 0.5))
    hs, _ = resolved_hs_tp(cfg)
    assert 4 * eta.std() == pytest.approx(hs, rel=0.03)
    assert abs(eta.mean()) < 0.01 * hs


def _autocorr(x: np.ndarray) -> np.ndarray:
    """Unbiased normalised autocorrelation of x at lags 0..len-1 (FFT, zero padded)."""
    x = x - x.mean()
    n = x.size
    spec = np.fft.rfft(x, 2 * n)
    r = np.fft.irfft(spec * np.conj(spec))[:n] / np.arange(n, 0, -1)
    return r / r[0]


def test_no_repetition_within_an_hour():
    # A 2-hour record; its autocorrelation at lags 2 min .. 1 h. For incommensurate frequencies
    # rho(tau) = sum cos(w_i tau)/n is a sum of n random-phase terms: std 1/sqrt(2n) = 0.044 for
    # n = 256, so the max over ~2000 independent lags is ~4 std = 0.18; 0.3 is ~7 std. A repeating
    # record has rho = 1 at its period, which the control case below shows the check detects.
    dt = 0.5
    t = np.arange(0.0, 7200.0, dt)
    f = WaveField.from_config(SeaConfig(), seed=11)
    rho = _autocorr(f.elevation(t))
    lags = slice(int(120 / dt), int(3600 / dt) + 1)
    assert np.max(np.abs(rho[lags])) < 0.3
    # control: a grid w_i = i dw (0.21-2.9 rad/s, dw = 2 pi/600 s) repeats exactly after 600 s
    w = 2 * math.pi / 600.0 * np.arange(20, 276)
    rep = WaveField(np.full(256, 0.02), w, np.random.default_rng(1).uniform(0, 2 * np.pi, 256))
    rho_rep = _autocorr(rep.elevation(t))
    assert rho_rep[int(600 / dt)] == pytest.approx(1.0, abs=1e-9)
    assert np.max(np.abs(rho[lags])) < 0.3 < np.max(np.abs(rho_rep[lags]))


def test_seeded_and_deterministic():
    t = np.linspace(0.0, 100.0, 11)
    a = WaveField.from_config(SeaConfig(), 5).elevation(t)
    b = WaveField.from_config(SeaConfig(), 5).elevation(t)
    c = WaveField.from_config(SeaConfig(), 6).elevation(t)
    assert np.array_equal(a, b) and not np.allclose(a, c)


def test_elevation_shapes_and_slopes_are_the_gradient():
    f = WaveField.from_config(SeaConfig(n_components=64), seed=3)
    assert f.elevation(1.0).shape == ()
    assert f.elevation(np.zeros((2, 5))).shape == (2, 5)
    assert f.elevation(np.zeros(4), x=np.arange(4.0)).shape == (4,)
    t = np.linspace(0.0, 60.0, 50)
    x, y, h = 3.0, -2.0, 1e-4
    sx, sy = f.slopes(t, x, y)
    # central differences, error O(h^2 k^3 a) ~ 1e-9; tolerance 1e-7
    np.testing.assert_allclose(
        sx, (f.elevation(t, x + h, y) - f.elevation(t, x - h, y)) / (2 * h), atol=1e-7
    )
    np.testing.assert_allclose(
        sy, (f.elevation(t, x, y + h) - f.elevation(t, x, y - h)) / (2 * h), atol=1e-7
    )
    # a wave travelling toward +x: eta(t, x) = eta(t - x/c) for one component, c = g/w
    one = WaveField([0.5], [1.2], [0.3])
    c = sp.G / 1.2
    assert one.elevation(10.0, 7.0) == pytest.approx(
        float(one.elevation(10.0 - 7.0 / c)), abs=1e-12
    )


def test_spreading_directions_follow_cos_2s():
    # For D ∝ cos^2s(dθ/2) the mean of cos(dθ) is s/(s+1) (closed form). n = 4096 draws: the
    # standard error of the sample mean is < 0.01; tolerance 0.02.
    s, theta0 = 4.0, math.radians(30.0)
    f = WaveField.from_config(
        SeaConfig(spreading_s=s, direction_deg=30.0, n_components=4096), seed=9
    )
    d = f.directions - theta0
    assert np.mean(np.cos(d)) == pytest.approx(s / (s + 1), abs=0.02)
    assert abs(np.mean(np.sin(d))) < 0.02
    assert quad(lambda th: float(spreading_function(th, s)), -math.pi, math.pi)[0] == pytest.approx(
        1.0, rel=1e-9
    )
    long_crested = WaveField.from_config(SeaConfig(direction_deg=30.0), seed=9)
    assert np.all(long_crested.directions == theta0)


def test_calm_sea_and_array_field():
    f = WaveField.from_config(SeaConfig(preset='beaufort_0'), seed=1)
    assert np.all(f.amplitudes == 0.0) and f.hs_m == 0.0
    assert np.all(f.elevation(np.arange(10.0)) == 0.0)
    g = WaveField([0.1, 0.2], [1.0, 2.0], [0.0, 1.0])
    assert g.hs_m == pytest.approx(4 * math.sqrt((0.01 + 0.04) / 2))
    with pytest.raises(SeaError, match='no target spectrum'):
        g.target_spectrum(1.0)
    with pytest.raises(SeaError):
        WaveField([0.1], [0.0], [0.0])
    with pytest.raises(SeaError):
        WaveField([0.1, 0.2], [1.0], [0.0])


def test_user_band_is_honoured():
    f = WaveField.from_config(SeaConfig(omega_min_rad_s=0.9, omega_max_rad_s=3.0), seed=1)
    assert f.band == (pytest.approx(0.9, rel=1e-6), pytest.approx(3.0, rel=1e-6))
    assert f.omegas.min() >= 0.9 and f.omegas.max() <= 3.0
    m0_band = math.exp(-3.11 / 3.0**4) - math.exp(-3.11 / 0.9**4)  # F(hi) - F(lo), times A/(4B)
    assert np.sum(f.amplitudes**2) / 2 == pytest.approx(m0_band * 0.78 / (4 * 3.11), rel=1e-3)
    with pytest.raises(SeaError, match='holds no wave energy'):
        WaveField.from_config(SeaConfig(omega_min_rad_s=0.01, omega_max_rad_s=0.02), seed=1)


# ------------------------------------------------------------------ measured records


@pytest.fixture(scope='module')
def buoy() -> MeasuredRecord:
    return load_record(BUOY)


def test_buoy_record_loads_with_count_rate_and_boundaries(buoy):
    # README.txt: 110,557 rows at 1.28 Hz, std 0.818 m, steps of 0.78-2.34 s at half-hour file
    # boundaries only. t_s is written to 0.1 ms, so the median step is 0.7813 s (rate to 1e-4).
    assert buoy.t_s.size == buoy.heave_m.size == 110_557
    assert buoy.roll_rad is None and buoy.pitch_rad is None
    assert buoy.median_rate_hz == pytest.approx(1.28, rel=1e-4)
    assert buoy.heave_m.std() == pytest.approx(0.818, abs=5e-4)
    d = np.diff(buoy.t_s)
    irregular = d > 0.79
    assert irregular.any() and d.max() == pytest.approx(3 / 1.28, abs=1e-3)
    starts = buoy.t_s[1:][irregular] / 1800.0
    np.testing.assert_allclose(starts, np.round(starts), atol=1e-9)  # each one starts a new file


def test_resampling_preserves_samples_and_std(buoy):
    # Cubic spline: passes through every sample and keeps the std of the 12 s swell to O((w dt)^4);
    # linear interpolation would lose ~(1 - rho1)/3 of the variance (~1.4% of std here).
    # Tolerance 0.5% on std over two hours (7200 s ≈ 600 waves).
    r = resample(buoy, 10.0, 0.0, 7200.0)
    assert r.t_s.size == 72001 and np.allclose(np.diff(r.t_s), 0.1)
    raw = buoy.heave_m[buoy.t_s <= 7200.0]
    assert r.heave_m.std() == pytest.approx(raw.std(), rel=5e-3)
    on_samples = resample(MeasuredRecord(buoy.t_s[:400], buoy.heave_m[:400], None, None), 1.28)
    np.testing.assert_allclose(
        on_samples.heave_m[:200], buoy.heave_m[:200], atol=2e-3
    )  # t_s rounded to 0.1 ms
    with pytest.raises(SeaError, match='outside the record'):
        resample(buoy, 1.0, 86000.0, 1000.0)


def test_small_record_with_angles(tmp_path):
    p = tmp_path / 'rec.csv'
    p.write_text(
        't_s,heave_m,roll_deg,pitch_deg\n0,0.1,1.0,-2.0\n0.5,0.2,2.0,0.0\n1.0,0.0,0.0,1.0\n1.5,-0.1,-1.0,3.0\n'
    )
    r = load_record(p)
    np.testing.assert_allclose(r.roll_rad, np.radians([1.0, 2.0, 0.0, -1.0]))
    np.testing.assert_allclose(r.pitch_rad, np.radians([-2.0, 0.0, 1.0, 3.0]))
    q = tmp_path / 'other.csv'
    q.write_text('heave_x,t_s\n0.5,0\n0.6,1\n0.7,2\n0.8,3\n')
    assert load_record(q, column='heave_x').heave_m.tolist() == [0.5, 0.6, 0.7, 0.8]


@pytest.mark.parametrize(
    'text,words',
    [
        ('t_s,z\n0,1\n1,2\n2,3\n3,4\n', ["'heave_m'"]),
        ('t_s,heave_m\n0,1\n1,2\n1,3\n3,4\n', ['strictly increasing', 'line 4']),
        ('t_s,heave_m\n0,1\n1,2\n', ['at least 4']),
        ('t_s,heave_m\n0,1\n1,x\n2,3\n3,4\n', ['unparsable']),
    ],
)
def test_bad_records_raise(tmp_path, text, words):
    p = tmp_path / 'bad.csv'
    p.write_text(text)
    with pytest.raises(SeaError) as ei:
        load_record(p)
    for w in words:
        assert w in str(ei.value)
    with pytest.raises(SeaError, match='cannot read'):
        load_record(tmp_path / 'missing.csv')
