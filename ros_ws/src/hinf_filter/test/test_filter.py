"""HinfFilterBank acceptance (issue 4): frequency response measured by sine sweeps through the
implementation, steady-state reset, gaps, bad-input guards, adaptive omega0.

Sweep tolerances: the slowest filter pole has tau ~ 5 s, so after 30 s of settling the start-up
transient is ~e^-6 of its (already small) initial size and the least-squares fit over >= 5 s leaks
< 1e-4 of it into the estimate; measured gains must match the matrices to 1e-3 absolute, far
below the 0.05 stop-band margin being tested.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from hinf_filter.design import HinfConfig as _HinfConfig
from hinf_filter.design import design, ss_response
from hinf_filter.filter import (
    ButterworthFilter,
    HinfFilterBank,
    butterworth_reference,
    spectral_peak_rad_s,
    steady_state,
)
from hinf_filter.report import butterworth_phase_delay, lag_deg, sine_response


def HinfConfig(**kw: object) -> _HinfConfig:  # noqa: N802 - stands in for the class
    """These tests are about the paper-form band-pass (form='weighted', fixed omega0) unless told otherwise;
    the default 'lines' form has its own module (test_lines.py)."""
    kw.setdefault('form', 'weighted')
    kw.setdefault('adaptive_omega0', False)
    return _HinfConfig(**kw)


DT = 0.02
F0_VESSEL_HZ = 0.2532  # deck-heave peak of wave_sim's default Beaufort-4 vessel run
CASES = {'f0_5.5s': HinfConfig(), 'f0_vessel': HinfConfig(omega0_rad_s=2 * math.pi * F0_VESSEL_HZ)}


def _stop_grid() -> np.ndarray:
    nyq = 0.5 / DT
    return np.unique(
        np.concatenate(
            [np.linspace(0.5, 2.0, 31), np.geomspace(2.0, 0.996 * nyq, 56), [0.9, 1.7, 3.3]]
        )
    )


@pytest.mark.parametrize('case', sorted(CASES))
def test_measured_stop_band_gain_at_most_005(case: str) -> None:
    cfg = CASES[case]
    f = _stop_grid()
    h = sine_response(lambda: HinfFilterBank(cfg), f, DT, settle_s=30.0, measure_s=5.0)
    np.testing.assert_allclose(np.abs(h), np.abs(design(cfg).response(f)), atol=1e-3)
    worst = int(np.argmax(np.abs(h)))
    print(
        f'{case}: max measured stop-band gain {abs(h[worst]):.4f} at {f[worst]:.2f} Hz '
        f'({f.size} frequencies 0.5-{f[-1]:.2f} Hz)'
    )
    assert np.all(np.abs(h) <= 0.05)


@pytest.mark.parametrize('case', sorted(CASES))
def test_measured_f0_gain_and_lag_vs_butterworth(case: str) -> None:
    cfg = CASES[case]
    f0 = cfg.f0_hz
    bw = butterworth_reference(DT, f0)
    h = sine_response(lambda: HinfFilterBank(cfg), [f0], DT)[0]
    hb = sine_response(lambda: ButterworthFilter(bw, DT), [f0], DT)[0]
    gain_db, lag = 20 * math.log10(abs(h)), lag_deg(h)
    # the Butterworth's lag can exceed 180 deg: validate the wrapped measurement against its
    # model, then take the unwrapped model value
    hb_model = ss_response(bw.discrete, np.exp(2j * math.pi * f0 * DT))[0]
    assert abs(hb - hb_model) <= 1e-3
    lag_b = butterworth_phase_delay(bw, DT, f0) * 360.0 * f0
    assert lag_deg(hb) == pytest.approx(((lag_b + 180.0) % 360.0) - 180.0, abs=0.1)
    print(
        f'{case}: f0 {f0:.4f} Hz, H-inf gain {gain_db:+.3f} dB lag {lag:+.2f} deg; '
        f'Butterworth order {bw.order} gain {20 * math.log10(abs(hb)):+.3f} dB lag {lag_b:.1f} deg'
    )
    assert abs(gain_db) <= 1.0
    assert lag < lag_b
    assert abs(lag) <= 10.0  # the goal is met as well
    assert abs(h - design(cfg).response(f0)[0]) <= 1e-3


def test_butterworth_reference_meets_the_same_stop_band() -> None:
    bw = butterworth_reference(DT, 1.0 / 5.5)
    assert bw.order == 4
    f = np.linspace(0.5, 24.99, 3000)
    h = ss_response(bw.discrete, np.exp(2j * math.pi * f * DT))
    assert np.max(np.abs(h)) <= 0.05


def test_reset_is_steady_state_for_a_constant() -> None:
    cfg = CASES['f0_5.5s']
    bank = HinfFilterBank(cfg)
    z0 = np.array([0.3, -0.02, 0.05])
    y0 = bank.reset(z0, t_s=0.0)
    x = steady_state(design(cfg).discrete, 1.0)
    np.testing.assert_allclose(
        design(cfg).discrete.A @ x + design(cfg).discrete.B[:, 0], x, atol=1e-12
    )
    ys = np.array([bank.update(k * DT, z0) for k in range(1, 500)])
    assert np.max(np.abs(ys - y0)) <= 1e-12
    assert np.max(np.abs(y0)) <= 1e-9  # DC is blocked (bias model): the output is ~0
    bw = ButterworthFilter(butterworth_reference(DT, cfg.f0_hz), DT)
    yb0 = bw.reset(z0, 0.0)
    np.testing.assert_allclose(yb0, z0, rtol=1e-9)  # unit DC gain: output = z0 at once
    yb = np.array([bw.update(k * DT, z0) for k in range(1, 200)])
    np.testing.assert_allclose(yb, np.tile(z0, (199, 1)), rtol=1e-9)


def _signal(n: int, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    z = np.column_stack(
        [
            np.sin(2 * math.pi * 0.2 * t),
            0.05 * np.sin(2 * math.pi * 0.17 * t + 1.0),
            0.03 * np.sin(2 * math.pi * 0.23 * t),
        ]
    ) + 0.01 * rng.standard_normal((n, 3))
    return t, z


def test_gap_longer_than_gap_reset_reinitialises_from_the_fresh_sample() -> None:
    cfg = CASES['f0_5.5s']
    t, z = _signal(1500)
    bank = HinfFilterBank(cfg, gap_reset_s=0.5)
    for k in range(1000):
        bank.update(t[k], z[k])
    y = bank.update(t[1000] + 2.0, z[1000])
    fresh = HinfFilterBank(cfg, gap_reset_s=0.5)
    np.testing.assert_allclose(y, fresh.update(0.0, z[1000]), atol=1e-15)
    assert bank.stats.gap_resets == 1
    for k in range(1001, 1010):  # and then it continues like the fresh filter
        np.testing.assert_allclose(
            bank.update(t[k] + 2.0, z[k]), fresh.update(t[k] - t[1000], z[k]), atol=1e-12
        )


def test_short_gap_is_bridged_on_interpolated_input() -> None:
    cfg = CASES['f0_5.5s']
    t, z = _signal(400)
    ref, gap = HinfFilterBank(cfg), HinfFilterBank(cfg)
    zi = z.copy()
    zi[200] = 0.5 * (z[199] + z[201])
    out_ref = [ref.update(t[k], zi[k]) for k in range(400)]
    out_gap = [gap.update(t[k], z[k]) for k in range(400) if k != 200]
    np.testing.assert_allclose(
        np.array(out_gap), np.delete(np.array(out_ref), 200, axis=0), atol=1e-12
    )
    assert gap.stats.bridged_steps == 3 and gap.stats.gap_resets == 0  # one per channel


def test_non_finite_values_and_bad_times_never_touch_the_state() -> None:
    cfg = CASES['f0_5.5s']
    t, z = _signal(400)
    clean, dirty = HinfFilterBank(cfg), HinfFilterBank(cfg)
    zc = z.copy()
    zc[150, 0] = 0.5 * (z[149, 0] + z[151, 0])  # the dirty bank bridges the NaN sample ...
    zc[250, 1] = 0.5 * (z[249, 1] + z[251, 1])  # ... and the Inf sample on interpolated input
    out_c = [clean.update(t[k], zc[k]) for k in range(400)]
    out_d = []
    for k in range(400):
        zk = z[k].copy()
        if k == 150:
            zk[0] = math.nan
        if k == 250:
            zk[1] = math.inf
        y = dirty.update(t[k], zk)
        if k == 150:
            assert y[0] == out_d[-1][0]  # held
            np.testing.assert_allclose(y[1:], out_c[k][1:], atol=1e-15)
        if k in (100, 300):  # stale / repeated / NaN time
            np.testing.assert_array_equal(dirty.update(t[k], z[k]), y)
            np.testing.assert_array_equal(dirty.update(t[k] - 1.0, z[k]), y)
            np.testing.assert_array_equal(dirty.update(math.nan, z[k]), y)
        out_d.append(y)
    out_d = np.array(out_d)
    out_c = np.array(out_c)
    held = np.zeros(out_d.shape, dtype=bool)
    held[150, 0] = held[250, 1] = True
    np.testing.assert_allclose(out_d[~held], out_c[~held], atol=1e-12)
    assert out_d[250, 1] == out_d[249, 1]
    assert np.all(np.isfinite(out_d))
    assert dirty.stats.held_value == 2 and dirty.stats.held_time == 6
    with pytest.raises(ValueError, match='expected 3 values'):
        dirty.update(100.0, np.zeros(2))


def test_spectral_peak_estimate() -> None:
    rng = np.random.default_rng(7)
    t = np.arange(int(180 / DT)) * DT
    x = (
        np.sin(2 * math.pi * 0.237 * t + 0.4)
        + 0.3 * np.sin(2 * math.pi * 1.7 * t)
        + 0.1 * rng.standard_normal(t.size)
    )
    w = spectral_peak_rad_s(x, DT, 2 * math.pi * 0.06, 2 * math.pi * 0.3)
    assert w == pytest.approx(2 * math.pi * 0.237, rel=5e-3)
    assert spectral_peak_rad_s(np.zeros(t.size), DT, 0.4, 2.0) is None


def test_adaptive_omega0_follows_the_sea_without_output_jumps() -> None:
    """Start designed for 1/5.5 Hz, the input peaks at 0.25 Hz: the bank converges, redesigns,
    and the cross-fade keeps every output step below the input sine's own largest step."""
    cfg = dataclasses.replace(
        CASES['f0_5.5s'],
        adaptive_omega0=True,
        adapt_window_s=60.0,
        adapt_period_s=5.0,
        adapt_smoothing=0.5,
        adapt_warmup_s=30.0,
        adapt_blend_s=2.0,
    )
    rng = np.random.default_rng(11)
    n = int(240 / DT)
    t = np.arange(n) * DT
    f_sea = 0.25
    base = np.sin(2 * math.pi * f_sea * t)
    z = np.column_stack([base + 0.05 * np.sin(2 * math.pi * 1.7 * t), 0.05 * base, 0.02 * base])
    z += 0.002 * rng.standard_normal(z.shape)
    bank = HinfFilterBank(cfg)
    y = np.array([bank.update(t[k], z[k]) for k in range(n)])
    assert bank.stats.redesigns >= 3
    np.testing.assert_allclose(bank.omega0_rad_s, 2 * math.pi * f_sea, rtol=0.03)
    steps = np.abs(np.diff(y[int(60 / DT) :, 0]))
    assert steps.max() <= 1.1 * 2 * math.pi * f_sea * DT
    tail = y[-int(20 / DT) :, 0]
    amp = math.sqrt(2.0) * float(np.std(tail))
    assert abs(20 * math.log10(amp)) <= 1.0  # passes the new f0 within 1 dB
