"""ar_ls: the exponentially weighted least-squares AR on the input's own grid (issue 18).

Checked against a known AR(2) process (coefficients recovered within their sampling error),
against numpy's batch least squares on the same record (fit_ls_ar: the same model fitted
independently), for causality, and for the grid it picks.
"""

from __future__ import annotations

import numpy as np
import pytest

from wave_predictor.ar import ArLsConfig, ArLsPredictor, ar_grid, fit_ls_ar
from wave_predictor.registry import make_predictor


def ar2(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """x_n = 1.6 x_{n-1} − 0.8 x_{n-2} + e_n (a damped oscillator, poles at 0.89∠26.6°)."""
    a = np.array([1.6, -0.8])
    rng = np.random.default_rng(seed)
    e = rng.normal(size=n + 200)
    x = np.zeros(n + 200)
    for k in range(2, x.size):
        x[k] = a[0] * x[k - 1] + a[1] * x[k - 2] + e[k]
    return x[200:], a


@pytest.mark.parametrize('seed', [1, 2])
def test_recovers_a_known_ar2(seed: int) -> None:
    x, a_true = ar2(20000, seed)
    cfg = ArLsConfig(order=2, fit_rate_hz=1000.0, memory_s=1e6, refit_period_s=1.0, shrink=False)
    p = ArLsPredictor(0.01, cfg)
    for k, v in enumerate(x):
        p.update(k * 0.01, np.array([v]))
    assert p.decimation == 1 and p.order == 2 and p.healthy
    # sampling error of each coefficient ~ sqrt((1 - a2²)/n) ≈ 0.004 at n = 20 000: 5σ
    np.testing.assert_allclose(p.coefficients[0], a_true, atol=0.02)
    # the one-step forecast is the AR's own: a1 x_n + a2 x_{n-1} about the tracked mean
    mu = p._mu[0]
    expect = mu + p.coefficients[0] @ (x[-1:-3:-1] - mu)
    assert p.predict(np.array([0.01]))[0, 0] == pytest.approx(expect, abs=1e-9)


def test_matches_the_batch_least_squares_fit_of_the_same_record() -> None:
    """With no forgetting to speak of (memory 1e6 s) the weighted normal equations are the batch
    ones: the coefficients equal numpy's lstsq fit of AR(8) on the record, up to the running
    mean (the batch fit removes the record's mean once)."""
    rng = np.random.default_rng(3)
    t = np.arange(6000) * 0.25
    y = (
        np.sin(2 * np.pi * 0.11 * t)
        + 0.6 * np.sin(2 * np.pi * 0.17 * t + 1.0)
        + 0.05 * rng.normal(size=t.size)
    )
    cfg = ArLsConfig(order=8, fit_rate_hz=4.0, memory_s=1e6, refit_period_s=0.25, shrink=False)
    p = ArLsPredictor(0.25, cfg)
    for tk, v in zip(t, y):
        p.update(tk, np.array([v]))
    a_batch, _mu = fit_ls_ar(y[:, None], 8)
    got = p.coefficients[0]
    assert np.linalg.norm(got - a_batch[0]) / np.linalg.norm(a_batch[0]) < 0.01


def test_is_causal_and_picks_the_input_grid_up_to_its_cap() -> None:
    assert ar_grid(0.05, ArLsConfig()) == (1, 600)  # 20 Hz input: its own grid, 30 s = 600 lags
    assert ar_grid(0.01, ArLsConfig()) == (5, 600)  # 100 Hz input: the 20 Hz cap
    assert ar_grid(0.78125, ArLsConfig()) == (1, 38)  # the buoy's 1.28 Hz
    rng = np.random.default_rng(4)
    y = np.cumsum(rng.normal(size=1500)) * 0.01 + np.sin(np.arange(1500) * 0.3)
    y2 = y.copy()
    y2[1000:] += 5.0
    cfg = ArLsConfig(order=20, fit_rate_hz=10.0, refit_period_s=1.0, shrink=False)
    outs = []
    for series in (y, y2):
        p = ArLsPredictor(0.1, cfg)
        fc = []
        for k, v in enumerate(series):
            p.update(k * 0.1, np.array([v]))
            fc.append(p.predict(np.array([0.5, 2.0]))[:, 0])
        outs.append(np.array(fc))
    np.testing.assert_array_equal(outs[0][:1000], outs[1][:1000])


def test_is_registered_with_the_shrink() -> None:
    from wave_predictor.shrink import SkillShrink

    p = make_predictor('ar_ls', 0.05)
    assert isinstance(p, SkillShrink) and p.name == 'ar_ls' and p.order == 600
    assert isinstance(make_predictor('ar_ls', 0.05, shrink=False), ArLsPredictor)


def _sea(seed: int, rate_hz: float, duration_s: float) -> tuple[np.ndarray, np.ndarray]:
    """40 seeded random-phase components over 0.08-0.3 Hz plus 3 % white noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(duration_s * rate_hz)) / rate_hz
    f = rng.uniform(0.08, 0.3, 40)
    x = np.sin(2 * np.pi * f[:, None] * t + rng.uniform(0, 2 * np.pi, 40)[:, None]).sum(axis=0)
    return t, x + 0.03 * x.std() * rng.normal(size=t.size)


def test_the_order_grows_with_the_data() -> None:
    """Each refit uses the largest of p, p/2, p/4, ... with 10 pairs per lag (no forgetting to
    speak of, so the effective number of pairs is the count)."""
    t, x = _sea(4, 20.0, 90.0)
    cfg = ArLsConfig(order_s=30.0, memory_s=1e6, refit_period_s=0.05, shrink=False)
    p = ArLsPredictor(0.05, cfg)
    assert p.order == 600 and p.candidate_orders == [600, 300, 150, 75, 37, 18, 9, 4, 2]
    seen = []
    for tk, v in zip(t, x):
        p.update(tk, np.array([v]))
        if p.selected_order:
            n, n_eff = p.stats()['n_ls'], p.n_effective
            assert n * (1.0 - 1e-6) < n_eff <= n * (1.0 + 1e-12)  # memory 1e6 s: all but equal
            seen.append((n, p.selected_order))
            fits = [q for q in p.candidate_orders if 10 * q <= n_eff] or [2]  # first: 20 pairs
            assert p.selected_order == max(fits)
            assert np.all(p.coefficients[0, p.selected_order :] == 0.0)
    # 1200 pairs after the 30 s history: 75 lags (150 would need 1500)
    assert seen[0][1] == 2 and seen[-1] == (1800 - 605 + 1, 75)  # 90 s at 20 Hz, 605 of history
    fixed = ArLsPredictor(0.05, ArLsConfig(pairs_per_lag=0.0, memory_s=1e6, shrink=False))
    assert fixed.candidate_orders == [600]


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_a_short_record_is_better_forecast_with_the_order_it_supports(seed: int) -> None:
    """120 s at 20 Hz: 600 lags fitted on 1800 pairs or fewer interpolate the noise; the grown
    order forecasts 0.25 s ahead better over the last 40 s (the closed loop's case)."""
    t, x = _sea(seed, 20.0, 120.0)
    score = {}
    for ppl in (10.0, 0.0):
        p = ArLsPredictor(0.05, ArLsConfig(pairs_per_lag=ppl, shrink=False))
        err = []
        for k, (tk, v) in enumerate(zip(t, x)):
            p.update(tk, np.array([v]))
            if tk >= 80.0 and k + 5 < t.size:
                err.append(p.predict(np.array([0.25]))[0, 0] - x[k + 5])
        score[ppl] = float(np.sqrt(np.mean(np.square(err))) / x.std())
    assert score[10.0] < score[0.0], score


def test_fewer_pairs_than_lags_is_refused() -> None:
    """pairs_per_lag in (0, 1) would fit more lags than regression pairs: refused by name."""
    from wavecomp_common.config import ConfigError

    with pytest.raises(ConfigError, match=r'pairs_per_lag: 0\.5 .*allowed 0 \(always p\) or \[1'):
        ArLsConfig(pairs_per_lag=0.5)
    assert ArLsConfig(pairs_per_lag=0.0).pairs_per_lag == 0.0
    assert ArLsConfig(pairs_per_lag=1.0).pairs_per_lag == 1.0
