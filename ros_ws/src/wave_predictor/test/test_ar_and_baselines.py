"""AR (RLS with forgetting, decimated, iterated multi-step), the batch LS reference, persistence,
and the registry (the oracle's tests are wave_sim's: test_oracle.py)."""

from __future__ import annotations

import numpy as np
import pytest

from wave_predictor.ar import (
    ArConfig,
    ArPredictor,
    LsArConfig,
    LsArReference,
    ar_grid,
    fit_ls_ar,
    forecast_matrix,
)
from wave_predictor.base import PredictorError
from wave_predictor.mix import SkillMix
from wave_predictor.persistence import PersistencePredictor
from wave_predictor.registry import PREDICTORS, make_predictor
from wavecomp_common.config import ConfigError

A_TRUE = np.array([1.6, -0.8])  # stable complex poles, |z| = 0.894


def _ar2(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    e = rng.normal(size=n)
    y = np.zeros(n)
    for i in range(2, n):
        y[i] = A_TRUE[0] * y[i - 1] + A_TRUE[1] * y[i - 2] + e[i]
    return y


def test_rls_recovers_the_coefficients_of_a_known_ar2_process() -> None:
    y = _ar2(20000, 3)
    p = ArPredictor(1.0, ArConfig(order=2, fit_rate_hz=1.0, memory_s=1e5))
    for i, v in enumerate(y):
        p.update(float(i), np.array([v]))
    # LS standard error of each coefficient ~ sqrt((1 - a2²)/n) ≈ 0.004: 0.02 is 5 sigma
    assert p.coefficients[0] == pytest.approx(A_TRUE, abs=0.02)
    a_ls, _ = fit_ls_ar(y[:, None], 2)
    assert a_ls[0] == pytest.approx(A_TRUE, abs=0.02)
    assert p.coefficients[0] == pytest.approx(a_ls[0], abs=5e-3)
    assert p.healthy


def test_multi_step_forecast_is_the_conditional_mean() -> None:
    a = np.array([[1.6, -0.8]])
    f = forecast_matrix(a, 4)
    phi = np.array([0.7, -0.3])  # y_n, y_{n-1}
    want, reg = [], list(phi)
    for _ in range(4):
        v = a[0] @ np.array(reg[:2])
        want.append(v)
        reg.insert(0, v)
    assert f[0] @ phi == pytest.approx(want)


@pytest.mark.parametrize(('p', 'k'), [(2, 4), (38, 8), (100, 101), (600, 30)])
def test_forecast_matrix_equals_the_recursion_run_forward(p: int, k: int) -> None:
    """The closed form (impulse response × Hankel) against the AR recursion iterated on its own
    outputs, for 3 channels of seeded stable-ish coefficients (relative 1e-10: round-off of
    K ≤ 101 accumulated steps)."""
    rng = np.random.default_rng(p)
    a = rng.normal(size=(3, p)) * 0.3 / p
    a[:, 0] += 1.5
    a[:, 1] -= 0.7
    phi = rng.normal(size=(3, p))
    f = forecast_matrix(a, k)
    assert f.shape == (3, k, p)
    for c in range(3):
        reg = list(phi[c])
        want = []
        for _ in range(k):
            v = float(a[c] @ np.array(reg[:p]))
            want.append(v)
            reg.insert(0, v)
        np.testing.assert_allclose(f[c] @ phi[c], want, rtol=1e-10, atol=1e-10 * np.abs(want).max())


def test_forecast_at_grid_points_and_between_them() -> None:
    y = _ar2(3000, 4)
    p = ArPredictor(1.0, ArConfig(order=2, fit_rate_hz=1.0))
    for i, v in enumerate(y):
        p.update(float(i), np.array([v]))
    a = p.coefficients[0]
    out = p.predict(np.array([0.0, 1.0, 0.5]))[:, 0]
    mu = p._mu[0]
    assert out[0] == y[-1]
    assert out[1] == pytest.approx(mu + a[0] * (y[-1] - mu) + a[1] * (y[-2] - mu), abs=1e-9)
    assert min(y[-1], out[1]) - 0.5 <= out[2] <= max(y[-1], out[1]) + 0.5


def test_decimation_keeps_a_long_memory_cheap_at_100_hz() -> None:
    assert ar_grid(0.01, ArConfig(order_s=30.0)) == (50, 60)  # 2 Hz grid, 60 lags = 30 s
    assert ar_grid(0.01, ArConfig()) == (50, 90)  # default 45 s
    assert ar_grid(0.78125, ArConfig()) == (1, 58)  # the 1.28 Hz buoy: no decimation
    assert ar_grid(0.78125, LsArConfig()) == (1, 38)  # the reference AR(30 s)


def test_decimated_ar_predicts_a_smooth_sea_at_50_hz() -> None:
    t = np.arange(0, 400, 0.02)
    y = np.cos(2 * np.pi * 0.2 * t) + 0.5 * np.cos(2 * np.pi * 0.13 * t + 1.0)
    p = ArPredictor(0.02)
    err = []
    for i in range(t.size):
        p.update(t[i], np.array([y[i]]))
        if t[i] > 300 and i % 50 == 0:
            tt = t[i] + 1.0
            err.append(
                p.predict(np.array([1.0]))[0, 0]
                - (np.cos(2 * np.pi * 0.2 * tt) + 0.5 * np.cos(2 * np.pi * 0.13 * tt + 1.0))
            )
    assert np.sqrt(np.mean(np.square(err))) < 0.01


def test_ls_reference_is_frozen_and_shares_the_forecaster() -> None:
    y = _ar2(4000, 5)
    ref = LsArReference(1.0, y[:2000], ArConfig(order=2, fit_rate_hz=1.0))
    a0, _ = fit_ls_ar(y[:2000, None], 2)
    for i, v in enumerate(y[2000:]):
        ref.update(float(i), np.array([v]))
    assert np.array_equal(ref._a, a0) and ref.healthy
    with pytest.raises(PredictorError, match='too short'):
        LsArReference(1.0, y[:5], ArConfig(order=2, fit_rate_hz=1.0))


def test_persistence_is_the_last_value() -> None:
    p = PersistencePredictor(0.1)
    with pytest.raises(PredictorError, match='before the first'):
        p.predict(np.array([1.0]))
    p.update(0.0, np.array([1.0, 2.0, 3.0]))
    p.update(0.1, np.array([4.0, 5.0, 6.0]))
    assert np.array_equal(p.predict(np.array([0.0, 0.5, 3.0])), np.tile([4.0, 5.0, 6.0], (3, 1)))


def test_interface_rejects_bad_samples() -> None:
    p = PersistencePredictor(0.1)
    p.update(1.0, np.array([1.0]))
    for bad_t, bad_y, match in [
        (1.0, [2.0], 'not after'),
        (0.5, [2.0], 'not after'),
        (2.0, [np.nan], 'non-finite'),
        (np.inf, [1.0], 'non-finite'),
        (2.0, [1.0, 2.0], 'channels'),
    ]:
        with pytest.raises(PredictorError, match=match):
            p.update(bad_t, np.array(bad_y))
    with pytest.raises(PredictorError, match='horizons'):
        p.predict(np.array([-1.0]))
    assert p.t_last == 1.0 and p.n_updates == 1


def test_registry_builds_validates_and_names_errors() -> None:
    assert set(PREDICTORS) >= {'fft_kalman', 'ar', 'ar_short', 'persistence', 'ls_ar_ref'}
    assert 'oracle' not in PREDICTORS  # a plugin of wave_sim's (issue 16)
    p = make_predictor('fft_kalman', 0.02, window_s=30.0, n_harmonics=4)
    assert p.config.window_s == 30.0 and p.name == 'fft_kalman'
    assert make_predictor('ar', 0.01, order_s=10.0).order == 20
    with pytest.raises(ConfigError, match='unknown predictor'):
        make_predictor('kalman', 0.02)
    with pytest.raises(ConfigError, match='window_s'):
        make_predictor('fft_kalman', 0.02, window_s=-3.0)
    with pytest.raises(ConfigError, match='unknown key'):
        make_predictor('ar', 0.02, nope=1)
    with pytest.raises(ConfigError, match='training'):
        make_predictor('ls_ar_ref', 0.02)


def test_ar_short_is_the_ar_with_a_short_memory_on_a_10_hz_grid() -> None:
    """ar_short's AR differs from ar only in order_s and fit_rate_hz: D = 5, p = 100 at 50 Hz;
    the buoy-rate grid (D = 1) is the same class of model with a 10 s memory. By default it is
    mixed with a 4 s AR (SkillMix); with mix_orders_s empty it is that AR alone."""
    import dataclasses

    from wave_predictor.ar import ArConfig, ArShortConfig, ar_grid

    short, base = ArShortConfig(), ArConfig()
    diff = {
        f.name
        for f in dataclasses.fields(ArConfig)
        if getattr(short, f.name) != getattr(base, f.name)
    }
    assert diff == {'order_s', 'fit_rate_hz'}
    assert ar_grid(0.02, short) == (5, 100)
    assert ar_grid(0.78125, short) == (1, 13)
    p = make_predictor('ar_short', 0.02, mix_orders_s=(), shrink=False)
    assert isinstance(p, ArPredictor) and p.name == 'ar_short' and p.order == 100
    mix = make_predictor('ar_short', 0.02, shrink=False)
    assert isinstance(mix, SkillMix) and mix.name == 'ar_short'
    from wave_predictor.shrink import SkillShrink

    default = make_predictor('ar_short', 0.02)  # by default the mixture's forecast is shrunk
    assert isinstance(default, SkillShrink) and isinstance(default.inner, SkillMix)
    assert [m.order for m in mix.members] == [100, 40]
    assert mix.horizon_s == pytest.approx(0.24)  # 0.23 s rounded to whole 20 ms samples
