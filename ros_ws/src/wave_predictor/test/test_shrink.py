"""SkillShrink: forecasts shrunk toward the running mean by their causal skill (issue 18).

Checked against closed forms:

* persistence shrunk is the best forecast μ + β(y_t − μ) with β in [0, 1] (a shrink never turns
  a forecast upside down): at horizon h its factor is the autocorrelation ρ(h) clipped at 0, and
  its NRMSE √(1 − max(ρ, 0)²) ≤ 1, whatever persistence's own NRMSE (up to √2 on a broadband
  sea, where ρ < 0 half a period on);
* an exact forecast keeps β = 1 (unchanged); a forecast with no skill (noise about the mean)
  gets β ≈ 0 and the mean's NRMSE of 1.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from wave_predictor.base import Predictor
from wave_predictor.persistence import PersistencePredictor
from wave_predictor.shrink import ShrinkConfig, SkillShrink, skill_grid

sea = pytest.importorskip('wave_sim.sea')  # the seas are the simulator's (skipped without it)

RATE_HZ = 4.0
DT = 1.0 / RATE_HZ


def jonswap(seed: int, gamma: float = 1.0, duration_s: float = 1800.0) -> np.ndarray:
    """A broadband (γ = 1) long-crested sea at one point, 2048 jittered components (no short
    exact recurrence), sampled at RATE_HZ: (n,) [m]."""
    cfg = sea.SeaConfig(
        preset='custom', spectrum='jonswap', hs_m=2.0, tp_s=8.0, gamma=gamma, n_components=2048
    )
    field = sea.WaveField.from_config(cfg, seed)
    return np.asarray(field.elevation(np.arange(int(duration_s * RATE_HZ)) * DT), dtype=float)


def stream(p: Predictor, y: np.ndarray, horizons: np.ndarray) -> np.ndarray:
    """Forecasts (n, k) of y at each sample + each horizon, streamed causally."""
    out = np.empty((y.size, horizons.size))
    for i, v in enumerate(y):
        p.update(i * DT, np.array([v]))
        out[i] = p.predict(horizons)[:, 0]
    return out


def nrmse(fc: np.ndarray, y: np.ndarray, k: int, start: int) -> float:
    """NRMSE of forecasts k samples ahead, scored from sample ``start`` on."""
    err = fc[start : y.size - k] - y[start + k :]
    return float(np.sqrt(np.mean(err**2)) / np.std(y[start:]))


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_persistence_shrunk_is_the_autocorrelation_forecast(seed: int) -> None:
    y = jonswap(seed)
    horizons = np.array([1.0, 3.0, 5.0, 8.0])
    raw = stream(PersistencePredictor(DT), y, horizons)
    shrunk = stream(SkillShrink(PersistencePredictor(DT)), y, horizons)
    start = y.size // 2  # the skill statistics have had 900 s (1.5 memories) by then
    yc = y[start:] - y[start:].mean()
    for j, h in enumerate(horizons):
        k = int(round(h / DT))
        rho = float(yc[:-k] @ yc[k:] / (yc @ yc))
        closed_form = math.sqrt(1.0 - max(rho, 0.0) ** 2)
        got, before = nrmse(shrunk[:, j], y, k, start), nrmse(raw[:, j], y, k, start)
        # 0.05: the factor is estimated from ~150 wave periods of an exponential memory, the
        # closed form from the scored half itself
        assert got == pytest.approx(closed_form, abs=0.05), (h, got, closed_form, rho)
        assert got <= 1.03  # never worse than the mean (3 %: sampling noise of both)
        assert got <= before + 0.01  # and never worse than the forecast it shrinks
        if before > 1.2:  # a broadband sea past a half period: persistence is worse than the mean
            assert got < before - 0.2


class Exact(Predictor):
    """Knows the future of a sum of two sines exactly."""

    name = 'exact'

    @staticmethod
    def signal(t: np.ndarray | float) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return np.sin(2 * math.pi * 0.1 * t) + 0.5 * np.sin(2 * math.pi * 0.23 * t + 1.0)

    def _update(self, t_s: float, y: np.ndarray, dt_s: float | None) -> None:
        pass

    def _predict(self, horizons_s: np.ndarray) -> np.ndarray:
        assert self.t_last is not None
        return self.signal(self.t_last + horizons_s)[:, None]

    def _reset(self) -> None:
        pass

    @property
    def healthy(self) -> bool:
        return True


class NoSkill(Exact):
    """Forecasts seeded noise of the signal's size about zero (the mean): no skill at all."""

    name = 'no_skill'

    def __init__(self, dt: float) -> None:
        super().__init__(dt)
        self.rng = np.random.default_rng(7)

    def _predict(self, horizons_s: np.ndarray) -> np.ndarray:
        return self.rng.normal(0.0, 0.79, size=(horizons_s.size, 1))  # std of Exact.signal


def test_an_exact_forecast_is_kept_and_a_skill_free_one_becomes_the_mean() -> None:
    t = np.arange(int(1200 * RATE_HZ)) * DT
    y = Exact.signal(t)
    horizons = np.array([0.5, 2.0, 6.0])
    exact = SkillShrink(Exact(DT))
    fc = stream(exact, y, horizons)
    np.testing.assert_allclose(exact.betas(), 1.0, atol=1e-9)
    np.testing.assert_allclose(fc, np.stack([Exact.signal(t + h) for h in horizons], 1), atol=1e-9)
    none = SkillShrink(NoSkill(DT))
    fc = stream(none, y, horizons)
    assert np.all(none.betas() < 0.1)  # ~ 1/√(pairs in a memory) of sampling noise
    start = y.size // 2
    for j, h in enumerate(horizons):
        k = int(round(h / DT))
        assert nrmse(fc[:, j], y, k, start) == pytest.approx(1.0, abs=0.05)


def test_forecasts_are_causal_and_unscored_horizons_unchanged() -> None:
    y = jonswap(4, duration_s=400.0)
    y2 = y.copy()
    cut = 1000
    y2[cut:] += 3.0  # a different future
    horizons = np.array([1.0, 4.0])
    cfg = ShrinkConfig(skill_memory_s=60.0, min_scored=20)
    a = stream(SkillShrink(PersistencePredictor(DT), cfg), y, horizons)
    b = stream(SkillShrink(PersistencePredictor(DT), cfg), y2, horizons)
    np.testing.assert_array_equal(a[:cut], b[:cut])  # nothing before the cut saw what came after
    # before min_scored pairs at a horizon, its forecast is the inner one, untouched
    fresh = SkillShrink(PersistencePredictor(DT), cfg)
    fc = stream(fresh, y[:20], horizons)  # fewer than min_scored (20) pairs at any horizon
    assert fresh._n.max() < cfg.min_scored
    np.testing.assert_allclose(fc, np.tile(y[:20, None], (1, 2)), rtol=0, atol=1e-12)


def test_a_gap_drops_pending_forecasts_and_reset_forgets_the_scores() -> None:
    p = SkillShrink(PersistencePredictor(DT), ShrinkConfig(min_scored=1))
    y = jonswap(5, duration_s=100.0)
    for i, v in enumerate(y):
        p.update(i * DT, np.array([v]))
    scored = p._n.copy()
    assert scored[0] > 0
    p.update((y.size + 40) * DT, np.array([0.0]))  # a 10 s gap: what was pending is dropped
    assert all(not q for q in p._pending) or min(q[0][0] for q in p._pending if q) > y.size * DT
    assert np.array_equal(p._n, scored)
    p.reset()
    assert not p._n.any() and p.n_updates == 0 and p.inner.n_updates == 0


def test_skill_grid_is_whole_samples_from_one_to_the_longest_horizon() -> None:
    g = skill_grid(0.25, 10.0, 12)
    assert g[0] == 0.25 and g[-1] == 10.0 and np.all(np.diff(g) > 0)
    assert np.allclose(g / 0.25, np.round(g / 0.25))
    assert skill_grid(0.78125, 0.5, 12).tolist() == [0.78125]  # at least one sample


def test_the_registry_wraps_on_request_and_checks_the_settings() -> None:
    from wave_predictor.fft_kalman import FftKalmanPredictor
    from wave_predictor.registry import make_predictor
    from wavecomp_common.config import ConfigError

    wrapped = make_predictor('fft_kalman', 0.02, shrink=True, shrink_memory_s=120.0)
    assert isinstance(wrapped, SkillShrink) and wrapped.name == 'fft_kalman'
    assert isinstance(wrapped.inner, FftKalmanPredictor)
    assert wrapped.shrink_config.skill_memory_s == 120.0
    assert wrapped.config.shrink_memory_s == 120.0  # the inner predictor's own, read through
    plain = make_predictor('ar', 0.02, shrink=False)
    assert not isinstance(plain, SkillShrink)
    assert isinstance(make_predictor('ar', 0.02, shrink=True), SkillShrink)
    with pytest.raises(ConfigError, match='shrink_memory_s'):
        make_predictor('ar', 0.02, shrink=True, shrink_memory_s=0.0)
    assert 'skill_shrink' in wrapped.stats()


class _Switching(PersistencePredictor):
    """Persistence that says its model changed (``model_epoch``) at sample ``at``; before it, its
    forecasts are noise about 0 (no skill), after it the plain persistence."""

    def __init__(self, at: int) -> None:
        super().__init__(DT)
        self.at, self.i = at, 0
        self.rng = np.random.default_rng(7)

    @property
    def model_epoch(self) -> int:
        return int(self.i >= self.at)

    def _update(self, t_s: float, y: np.ndarray, dt_s: float | None) -> None:
        self.i += 1
        super()._update(t_s, y, dt_s)

    def _predict(self, horizons_s: np.ndarray) -> np.ndarray:
        if self.i < self.at:
            return self.rng.normal(size=(horizons_s.size, 1))
        return super()._predict(horizons_s)


def test_a_new_model_has_its_skill_learnt_anew() -> None:
    """A slowly varying sinusoid: the skill-less first model earns β ≈ 0; from the sample its
    model_epoch changes, its statistics start over (β = 1 until min_scored pairs), so the new
    model's near-perfect forecasts are not shrunk by the old one's record."""
    t = np.arange(4000) * DT
    y = np.sin(2 * np.pi * t / 60.0)
    cfg = ShrinkConfig(skill_memory_s=600.0)
    p = SkillShrink(_Switching(at=2000), cfg)
    j = int(np.searchsorted(p.grid_s, 1.0))  # the 1 s grid horizon
    for i, v in enumerate(y):
        p.update(t[i], np.array([v]))
        if i == 1998:  # 1999 updates: the first model still
            assert p.betas()[j, 0] < 0.2  # noise forecasts: shrunk to the mean
        if i == 1999:  # the 2000th update: the new model
            assert np.all(p.betas() == 1.0) and p._n.sum() == 0  # learnt anew
    assert p.betas()[j, 0] > 0.9  # persistence of a 60 s sine 1 s ahead: skilful
