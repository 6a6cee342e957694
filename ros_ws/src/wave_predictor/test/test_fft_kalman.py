"""fft_kalman (Eq. 10-25): interpolation bound, convergence on sums of sinusoids (clean and SNR
20 dB), the discrete Riccati equation and observer stability (cross-checked with python-control),
smooth hand-over, bridging, validation. Seeded; no test depends on luck.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from wave_predictor.fft_kalman import (
    FREQ_BOUND_BINS,
    FREQ_BOUND_BINS_SINGLE,
    FftKalmanConfig,
    FftKalmanPredictor,
    identify_harmonics,
    ls_fit_state,
    observer_gain,
    oscillator_model,
    process_noise,
    reproject,
)
from wavecomp_common.config import ConfigError

DT = 0.02
FREQS = np.array([0.08, 0.15, 0.23])  # Hz: 4.8 and 4.2 resolutions 1/ΔT apart at ΔT = 60 s
AMPS = np.array([1.0, 0.6, 0.3])
OFFSET = 0.4


def _sines(t: np.ndarray, phases: np.ndarray) -> np.ndarray:
    return OFFSET + np.sum(
        AMPS[:, None] * np.cos(2 * np.pi * FREQS[:, None] * t[None, :] + phases[:, None]), axis=0
    )


def _run(
    seed: int,
    snr_db: float | None,
    duration_s: float = 240.0,
    score_s: float = 60.0,
    cfg: FftKalmanConfig | None = None,
) -> tuple[np.ndarray, FftKalmanPredictor]:
    """2 s forecast errors over the last ``score_s`` (one every 0.2 s) of a sum of 3 sinusoids."""
    rng = np.random.default_rng(seed)
    phases = rng.uniform(0, 2 * np.pi, 3)
    t = np.arange(int(duration_s / DT)) * DT
    y = _sines(t, phases)
    if snr_db is not None:
        y = y + rng.normal(0.0, np.sqrt(np.sum(AMPS**2) / 2 / 10 ** (snr_db / 10)), t.size)
    p = FftKalmanPredictor(DT, cfg)
    err = []
    for i in range(t.size):
        p.update(t[i], y[i : i + 1])
        if t[i] > duration_s - score_s and i % 10 == 0:
            err.append(p.predict(np.array([2.0]))[0, 0] - _sines(np.array([t[i] + 2.0]), phases)[0])
    return np.array(err), p


def test_single_tone_interpolation_bound() -> None:
    n = 3000
    window_s = n * DT
    t = np.arange(n) * DT
    worst = 0.0
    for frac in np.linspace(0.0, 1.0, 21):
        f = (12 + frac) / window_s
        h = identify_harmonics(2.0 * np.cos(2 * np.pi * f * t + 0.7), DT, 1, zero_pad=4)
        worst = max(worst, abs(h.freq_hz[0] - f) * window_s)
        assert h.amp[0] == pytest.approx(2.0, rel=0.01)
    assert worst <= FREQ_BOUND_BINS_SINGLE


@pytest.mark.parametrize('seed', range(5))
def test_multi_tone_frequencies_within_the_stated_bound(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 3000
    window_s = n * DT
    t = np.arange(n) * DT
    for _ in range(20):
        bins = np.cumsum([rng.uniform(4, 8), rng.uniform(4, 10), rng.uniform(4, 10)])
        f = bins / window_s
        amp = rng.uniform(0.33, 1.0, 3)
        x = 0.5 + sum(
            a * np.cos(2 * np.pi * fi * t + rng.uniform(0, 2 * np.pi)) for a, fi in zip(amp, f)
        )
        h = identify_harmonics(x, DT, 3, zero_pad=4)
        assert np.max(np.abs(np.sort(h.freq_hz) - f)) * window_s <= FREQ_BOUND_BINS


def test_noise_free_sinusoids_2s_forecast_within_1_percent() -> None:
    for seed in (0, 1):
        err, p = _run(seed, None)
        assert np.max(np.abs(err)) <= 0.01 * AMPS.max()
        f = np.array(p.frequencies_hz[0])
        assert f.size == 3 and np.max(np.abs(f - FREQS)) <= FREQ_BOUND_BINS / p.config.window_s
        assert p.offset[0] == pytest.approx(OFFSET, abs=0.01)
        amp, _ = p.amplitudes_phases()  # Eq. 19-23
        assert np.sort(amp[0][amp[0] > 0]) == pytest.approx(np.sort(AMPS), abs=0.02)
        assert p.healthy


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_snr_20db_white_noise_2s_forecast_within_5_percent(seed: int) -> None:
    # RMS over the 300 forecasts of the last 60 s of 360 s (the low-Q filters of the bank need a
    # few minutes to converge). Over seeds 0-19 the error is 1.5-3.0 % of A_max (median 1.8 %),
    # so the 5 % bound holds with margin for any seed, not by luck.
    err, p = _run(seed, 20.0, duration_s=360.0)
    assert np.sqrt(np.mean(err**2)) <= 0.05 * AMPS.max()
    f = np.array(p.frequencies_hz[0])
    assert f.size == 3 and np.max(np.abs(f - FREQS)) <= FREQ_BOUND_BINS / p.config.window_s


def _converged() -> FftKalmanPredictor:
    _, p = _run(0, 20.0, duration_s=90.0, score_s=1.0)
    return p


def test_gain_solves_the_discrete_riccati_equation_and_the_observer_is_stable() -> None:
    p = _converged()
    for level in range(len(p.config.q_levels)):  # every filter of the bank
        m = p.gain_matrices(0, level)
        a, c, q, r, k, pp = m['A'], m['C'], m['Q'], m['R'], m['K'], m['P']
        s = c @ pp @ c.T + r
        rhs = a @ pp @ a.T - a @ pp @ c.T @ np.linalg.solve(s, c @ pp @ a.T) + q
        assert np.linalg.norm(rhs - pp) / np.linalg.norm(pp) <= 1e-9  # Eq. 17-18, discrete
        err_dyn = a - np.outer(k, c) @ a  # e⁺_k = (A − K C A) e⁺_{k−1}
        assert np.max(np.abs(np.linalg.eigvals(err_dyn))) < 1.0
        assert np.allclose(k, (pp @ c.T / s)[:, 0])


def test_gain_matches_python_control() -> None:
    control = pytest.importorskip('control')
    f = np.array([0.07, 0.12, 0.21])
    q = process_noise(f, DT, np.array([0.5, 1.0, 2.0]), 0.01, 'velocity')
    k, p = observer_gain(f, DT, q, 0.3, decay=0.999)
    a, c = oscillator_model(f, DT, decay=0.999)
    x, _, _ = control.dare(a.T, c.T, q, np.array([[0.3]]))
    assert np.allclose(p, x, rtol=1e-7, atol=1e-12)
    for forcing in ('velocity', 'amplitude'):
        qq = process_noise(f, DT, 1.0, 0.01, forcing)
        assert np.allclose(qq, qq.T) and np.min(np.linalg.eigvalsh(qq)) >= -1e-15


def test_velocity_forcing_is_the_integrated_oscillator_noise() -> None:
    """Q = ∫₀^dt e^{Aτ} b bᵀ e^{Aᵀτ} dτ with b on ṡ, checked by quadrature."""
    f, dt = np.array([0.3]), 0.5
    q = process_noise(f, dt, 2.0, 0.0, 'velocity')[:2, :2]
    w = 2 * np.pi * f[0]
    tau = np.linspace(0.0, dt, 20001)
    g = np.stack([-np.sin(w * tau), np.cos(w * tau)])
    num = 2.0 * np.trapezoid(g[:, None, :] * g[None, :, :], tau, axis=2)
    assert np.allclose(q, num, rtol=1e-7, atol=1e-12)


def test_reproject_keeps_the_trajectory_when_the_set_is_unchanged() -> None:
    f = np.array([0.1, 0.2])
    x = np.array([0.3, -0.2, 0.1, 0.4, 0.05])
    assert np.allclose(reproject(f, x, f, 5.0, match_tol_hz=0.01), x, atol=1e-6)


def test_handover_does_not_make_the_forecast_jump() -> None:
    """At every re-identification that changes the harmonic set, the forecast over the hand-over
    span (0-2 s) just after equals the one just before: within 1e-3 of the signal std at h = 0,
    within 5 % (90 % of hand-overs within 2 %) over the span — while re-initialising the observer
    from the data window instead (least squares on the new frequencies) jumps by far more."""
    rng = np.random.default_rng(5)
    dt = 0.05
    t = np.arange(int(200 / dt)) * dt
    # the spectrum drifts: a chirping main tone plus tones that fade in and out
    y = (
        np.cos(2 * np.pi * (0.10 * t + 0.0002 * t**2))
        + 0.5 * np.cos(2 * np.pi * 0.19 * t + 1.0) * (t > 60)
        + 0.4 * np.cos(2 * np.pi * 0.31 * t + 2.0) * (t < 120)
        + 0.02 * rng.normal(size=t.size)
    )
    sd = float(np.std(y))
    p = FftKalmanPredictor(dt, FftKalmanConfig(update_period_s=1.0))
    hs = np.linspace(0.0, p.config.handover_span_s, 41)
    jumps: list[tuple[float, float, float]] = []
    original = p._identify_channel

    def wrapped(ch: int) -> None:
        before = p.predict(hs)[:, 0] if p.healthy else None
        n0 = p.n_handovers
        original(ch)
        if before is not None and p.n_handovers > n0:
            after = p.predict(hs)[:, 0]
            f = np.array(p.frequencies_hz[0])
            x = ls_fit_state(p._buf.last(p._cap)[:, 0], dt, f)  # naive re-initialisation
            w = 2 * np.pi * f
            naive = (
                x[-1]
                + np.cos(np.outer(hs, w)) @ x[: f.size]
                - np.sin(np.outer(hs, w)) @ x[f.size : 2 * f.size]
            )
            jumps.append(
                (
                    abs(after[0] - before[0]) / sd,
                    float(np.max(np.abs(after - before))) / sd,
                    float(np.max(np.abs(naive - before))) / sd,
                )
            )

    p._identify_channel = wrapped  # type: ignore[method-assign]
    for i in range(t.size):
        p.update(t[i], y[i : i + 1])
    assert len(jumps) > 20  # the set really changed, many times
    j0, jmax, jnaive = np.array(jumps).T
    assert np.max(j0) <= 1e-3
    assert np.max(jmax) <= 0.05 and np.percentile(jmax, 90) <= 0.02
    assert np.median(jnaive) > 5 * np.median(jmax)


def test_irregular_steps_are_bridged_and_reset_forgets() -> None:
    t = np.arange(int(120 / DT)) * DT
    y = np.cos(2 * np.pi * 0.2 * t)
    keep = np.ones(t.size, bool)
    keep[3000:3010] = False  # a 0.2 s dropout
    p = FftKalmanPredictor(DT)
    for ti, yi in zip(t[keep], y[keep]):
        p.update(ti, np.array([yi]))
    assert p.healthy
    assert p.predict(np.array([1.0]))[0, 0] == pytest.approx(
        np.cos(2 * np.pi * 0.2 * (t[-1] + 1.0)), abs=0.02
    )
    p.reset()
    assert not p.healthy and p.t_last is None and p.n_updates == 0


def test_multichannel_is_independent_per_channel() -> None:
    t = np.arange(int(100 / DT)) * DT
    y = np.stack(
        [np.cos(2 * np.pi * 0.2 * t), 0.05 * np.sin(2 * np.pi * 0.15 * t), np.zeros(t.size)], axis=1
    )
    p = FftKalmanPredictor(DT)
    for i in range(t.size):
        p.update(t[i], y[i])
    out = p.predict(np.array([0.0, 1.5]))
    assert out.shape == (2, 3)
    want = np.array(
        [
            np.cos(2 * np.pi * 0.2 * (t[-1] + 1.5)),
            0.05 * np.sin(2 * np.pi * 0.15 * (t[-1] + 1.5)),
            0.0,
        ]
    )
    assert out[1] == pytest.approx(want, abs=0.01)
    assert p.frequencies_hz[2] == []  # a flat channel has no harmonics


@pytest.mark.parametrize(
    ('field', 'value'),
    [
        ('window_s', 0.5),
        ('n_harmonics', 0),
        ('q_levels', (-1.0,)),
        ('q_levels', ()),
        ('window', 'boxcar'),
        ('min_window_s', 1000.0),
    ],
)
def test_config_is_validated(field: str, value: object) -> None:
    with pytest.raises(ConfigError, match=field):
        dataclasses.replace(FftKalmanConfig(), **{field: value})
