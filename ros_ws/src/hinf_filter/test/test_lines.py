"""The default 'lines' form (issue 13): DC passed, exact notches at the interference lines, close to
a pure delay over the wave band, the delay the lead time uses, and announced online redesigns.

Tolerances: F(0) and the notch zeros are exact in exact arithmetic (internal models of a constant
and of undamped sinusoids, prewarped onto the discrete lines); 1e-9 leaves room for the Schur
solution and the Tustin map (~1e-12 seen). The in-band bound 0.035 (3.5 % of the signal) is what the
design promises in docs/hinf_filter.md (3.2 % worst seen, at f0 = 0.3 Hz and 0.5 Hz); the time-domain
checks allow for the notch's finite settling time (they start after 20 s) and state their bound
at each assert.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg as sla

from hinf_filter.design import (
    BAND_HZ,
    HinfConfig,
    StateSpace,
    band_delay_s,
    design,
    filter_delay_s,
    line_time_constants_s,
    pass_band_max_hz,
    plant_ss,
    prewarp_hz,
    solve_hinf_riccati,
)
from hinf_filter.filter import HinfFilterBank
from wavecomp_common.filter_delay import DelayChange, scheduled_delay_s

DT = 0.02
#: dominant deck frequencies the design must serve: Beaufort 3-6 vessel and buoy-like seas [Hz]
F0S_HZ = (0.12, 0.18, 0.2532, 0.30)


def _cfg(f0_hz: float, **kw: object) -> HinfConfig:
    return HinfConfig(omega0_rad_s=2 * math.pi * f0_hz, adaptive_omega0=False, **kw)


@pytest.mark.parametrize('f0', F0S_HZ)
def test_dc_is_passed_exactly_and_every_line_is_a_zero(f0: float) -> None:
    d = design(_cfg(f0))
    assert abs(d.response(0.0)[0] - 1.0) <= 1e-9
    lines = np.array(d.cfg.lines_hz)
    assert np.all(np.abs(d.response(lines)) <= 1e-9)
    # and only there: 10 % beside each line more than half the signal is back (a narrow notch)
    assert np.all(np.abs(d.response(lines * 1.1)) >= 0.5)


@pytest.mark.parametrize('f0', F0S_HZ)
def test_over_the_wave_band_the_filter_is_a_pure_delay_within_3_5_percent(f0: float) -> None:
    """The band is 0.05 Hz to 2.5 f0 (at most 0.5 Hz): where a deck peaked at f0 has its energy."""
    cfg = _cfg(f0)
    tau = filter_delay_s(cfg)
    f = np.linspace(BAND_HZ[0], min(BAND_HZ[1], 2.5 * f0), 181)
    h = design(cfg).response(f)
    err = np.abs(h * np.exp(2j * math.pi * f * tau) - 1.0)
    assert np.max(err) <= 0.035
    assert 0.0 <= tau <= 0.05  # tens of milliseconds, not the band-pass's seconds


def test_band_delay_of_a_pure_discrete_delay_is_that_delay() -> None:
    """Closed form: F(z) = z^-3 has phase delay exactly 3 dt at every frequency."""
    d = design(_cfg(0.2532))
    a = np.diag(np.ones(2), -1)
    b = np.array([[1.0], [0.0], [0.0]])
    c = np.array([[0.0, 0.0, 1.0]])
    pure = dataclasses.replace(d, discrete=StateSpace(a, b, c, np.zeros((1, 1))))
    assert band_delay_s(pure) == pytest.approx(3 * DT, rel=1e-12)


def test_lines_plant_kalman_limit_matches_scipy_care() -> None:
    """gamma -> inf: the H-infinity gain of the lines plant equals the Kalman gain of scipy's CARE."""
    p = plant_ss(_cfg(0.2532))
    c2 = p.C2n * p.sigma_v
    rn = np.array([[p.sigma_v**2]])
    pc = sla.solve_continuous_are(p.A.T, c2.T, p.B1 @ p.B1.T, rn)
    l_care = pc @ c2.T / p.sigma_v**2
    x = solve_hinf_riccati(p.A, p.B1, p.C1, p.C2n, 1e8)
    np.testing.assert_allclose(
        x @ p.C2n.T / p.sigma_v, l_care, rtol=1e-6, atol=1e-9 * np.abs(l_care).max()
    )


def test_prewarp_lands_the_line_on_the_discrete_frequency() -> None:
    cfg = _cfg(0.2532)
    alpha = cfg.omega0_rad_s / math.tan(0.5 * cfg.omega0_rad_s * DT)
    for f in cfg.lines_hz:
        wc = 2 * math.pi * prewarp_hz(cfg, f)
        # the bilinear map s = alpha (z - 1)/(z + 1) sends j wc to exp(j 2 pi f dt)
        z = np.exp(2j * math.pi * f * DT)
        assert alpha * (z - 1) / (z + 1) == pytest.approx(1j * wc, rel=1e-12)


def test_pass_band_ends_below_the_lowest_line() -> None:
    assert pass_band_max_hz(_cfg(0.2532)) == pytest.approx(0.8 * 0.9)
    assert pass_band_max_hz(_cfg(0.2532, lines_hz=(2.5,))) == 1.0
    assert pass_band_max_hz(_cfg(0.2532, form='weighted')) == 0.5


def test_lines_inside_the_wave_band_are_refused_naming_both_fields() -> None:
    from hinf_filter.design import HinfError

    with pytest.raises(HinfError, match='lines_hz / omega0_rad_s'):
        _cfg(0.65)  # the 0.9 Hz line is below 1.5 x 0.65 Hz


def _bank_run(cfg: HinfConfig, u: np.ndarray) -> np.ndarray:
    bank = HinfFilterBank(cfg, gap_reset_s=0.5, n_channels=1)
    return np.array([bank.update(k * DT, u[k : k + 1])[0] for k in range(u.size)])


def test_a_step_goes_through_and_lines_are_removed_in_the_time_domain() -> None:
    cfg = _cfg(0.2532)
    t = np.arange(int(100 / DT)) * DT
    rng = np.random.default_rng(13)
    lines = sum(
        0.05 * np.sin(2 * math.pi * f * t + rng.uniform(0, 2 * math.pi)) for f in cfg.lines_hz
    )
    step = np.where(t >= 60.0, 0.5, 0.0)
    y = _bank_run(cfg, step + lines)
    late = t >= 80.0
    # the step settles to 0.5 (DC passed: mean within 1 %); the narrow notches ring after a step
    # (a step holds energy at the lines), within 5 % of it 20 s on
    assert abs(np.mean(y[late]) - 0.5) <= 0.005
    assert np.max(np.abs(y[late] - 0.5)) <= 0.05 * 0.5
    # before the step the lines (3 x 0.05) are removed to below 10 % of one line's amplitude once
    # the notches have settled (slowest: 12 s at 0.9 Hz; 40 s = 3.3 time constants)
    before = (t >= 40.0) & (t < 60.0)
    assert np.std(y[before]) <= 0.1 * 0.05


def test_a_line_from_rest_decays_with_the_stated_time_constant() -> None:
    """A unit line present from t = 0: the residual decays as e^(-t/tau), tau from the pole at the
    line (line_time_constants_s), which are the 12 / 6 / 3 s of docs/hinf_filter.md at f0 = 0.2532 Hz.

    The envelope is read by complex demodulation at the line (moving mean over ~10 periods) and
    fitted over [tau, 4 tau], where the line's own mode dominates (the others are faster or not
    excited at the line). 1 %: the fit agrees to 0.05 % here; the tail of the other modes and the
    slow beat between the pole frequency and the line (< 0.002 Hz) stay below that."""
    cfg = _cfg(0.2532)
    taus = line_time_constants_s(design(cfg))
    assert [round(x) for x in taus] == [12, 6, 3]
    assert line_time_constants_s(design(_cfg(0.2532, form='weighted'))) == ()
    for f_line, tau in zip(cfg.lines_hz, taus):
        t = np.arange(int((4 * tau + 5) / DT)) * DT
        y = _bank_run(cfg, np.sin(2 * math.pi * f_line * t))
        n = int(round(10 / f_line / DT))
        env = np.abs(np.convolve(y * np.exp(-2j * math.pi * f_line * t), np.ones(n) / n, 'same'))
        fit = (t >= tau) & (t <= 4 * tau)
        slope = np.polyfit(t[fit], np.log(env[fit]), 1)[0]
        assert -1.0 / slope == pytest.approx(tau, rel=0.01), f_line


def test_a_broadband_deck_comes_out_delayed_by_the_stated_delay() -> None:
    """Irregular wave-band signal (PM-shaped, 80 components, seeded) + lines + white noise: the
    output matches the input's wave part delayed by filter_delay_s to within the white noise the
    filter leaves (bound: 1.5 x the white-noise std, i.e. the lines are gone)."""
    cfg = _cfg(0.2532)
    rng = np.random.default_rng(7)
    t = np.arange(int(200 / DT)) * DT
    f = np.linspace(0.08, 0.5, 80)
    s = f**-5 * np.exp(-1.25 * (0.25 / f) ** 4)
    amp = np.sqrt(2 * s * (f[1] - f[0]))
    amp *= 0.5 / math.sqrt(np.sum(amp**2) / 2)
    ph = rng.uniform(0, 2 * math.pi, f.size)
    tau = filter_delay_s(cfg)
    wave = np.sin(2 * math.pi * f[None, :] * t[:, None] + ph) @ amp
    wave_late = np.sin(2 * math.pi * f[None, :] * (t[:, None] - tau) + ph) @ amp
    noise_std = 0.005
    meas = (
        wave
        + sum(0.02 * np.sin(2 * math.pi * fl * t + rng.uniform(0, 6.3)) for fl in cfg.lines_hz)
        + rng.normal(0, noise_std, t.size)
    )
    y = _bank_run(cfg, meas)
    k0 = int(30 / DT)
    assert np.std(y[k0:] - wave_late[k0:]) <= 1.5 * noise_std
    assert np.std(meas[k0:] - wave[k0:]) >= 4 * noise_std  # the raw error is line-dominated


def test_scheduled_delay_is_piecewise_linear_across_a_cross_fade() -> None:
    ev = [DelayChange(0, 10.0, 2.0, 0.02, 0.03, 1.5), DelayChange(0, 20.0, 0.0, 0.03, 0.01, 1.6)]
    assert scheduled_delay_s(0.02, ev, 9.99) == 0.02
    assert scheduled_delay_s(0.02, ev, 11.0) == pytest.approx(0.025, rel=1e-12)
    assert scheduled_delay_s(0.02, ev, 12.5) == pytest.approx(0.03, rel=1e-12)
    assert scheduled_delay_s(0.02, ev, 20.0) == pytest.approx(0.01, rel=1e-12)
    assert scheduled_delay_s(0.02, (), 5.0) == 0.02


def test_an_online_redesign_is_announced_before_it_takes_effect() -> None:
    """Start at f0 = 0.18 Hz on a deck peaked at 0.30 Hz: after adapt_min_s the estimate moves,
    a DelayChange is recorded adapt_announce_s ahead, and the output does not change before it."""
    cfg = HinfConfig(
        omega0_rad_s=2 * math.pi * 0.18,
        adapt_min_s=30.0,
        adapt_period_s=5.0,
        adapt_announce_s=1.0,
        adapt_blend_s=2.0,
    )
    fixed = dataclasses.replace(cfg, adaptive_omega0=False)
    rng = np.random.default_rng(3)
    t = np.arange(int(45 / DT)) * DT
    f = np.linspace(0.25, 0.35, 30)
    u = (
        np.sin(2 * math.pi * f[None, :] * t[:, None] + rng.uniform(0, 6.3, f.size)).sum(axis=1)
        * 0.1
    )
    bank = HinfFilterBank(cfg, gap_reset_s=0.5, n_channels=1)
    ref = HinfFilterBank(fixed, gap_reset_s=0.5, n_channels=1)
    y, yr, seen_at = [], [], None
    for k, tk in enumerate(t):
        y.append(bank.update(tk, u[k : k + 1])[0])
        yr.append(ref.update(tk, u[k : k + 1])[0])
        if bank.delay_events and seen_at is None:
            seen_at = tk
    assert seen_at is not None and bank.stats.redesigns >= 1
    ev = bank.delay_events[0]
    assert ev.t_start_s == pytest.approx(seen_at + cfg.adapt_announce_s, abs=1e-9)
    assert ev.blend_s == pytest.approx(cfg.adapt_blend_s)
    assert ev.old_delay_s == pytest.approx(filter_delay_s(cfg))
    assert 2 * math.pi * 0.25 <= ev.omega0_rad_s <= 2 * math.pi * 0.35
    y, yr = np.array(y), np.array(yr)
    until = t <= ev.t_start_s + 1e-9
    np.testing.assert_array_equal(y[until], yr[until])  # nothing changes before t_start
    assert np.max(np.abs(np.diff(y[t > ev.t_start_s - 1]))) <= 3 * np.max(
        np.abs(np.diff(yr))
    )  # no jump
