"""SkillMix: inverse-MSE weights earned causally at one horizon, checked in closed form.

Members here are exact or biased copies of a known signal, so every error is known exactly: a
member with a constant bias b has squared error b² at every score, its running mean is b² from
the first score on, and the weights are (1/b_i²) / Σ_j (1/b_j²) to rounding.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from wave_predictor.base import Predictor, PredictorError
from wave_predictor.mix import SkillMix

DT = 0.02


def signal(t: np.ndarray | float) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    return np.stack([np.sin(2 * math.pi * 0.2 * t), 0.1 * np.cos(2 * math.pi * 0.3 * t)], axis=-1)


class Biased(Predictor):
    """Forecasts signal(t_last + h) + bias (bias (2,)): its error at every horizon is the bias."""

    name = 'biased'

    def __init__(self, bias: tuple[float, float], dt: float = DT) -> None:
        super().__init__(dt)
        self.bias = np.asarray(bias, dtype=float)

    def _update(self, t_s: float, y: np.ndarray, dt_s: float | None) -> None:
        pass

    def _predict(self, horizons_s: np.ndarray) -> np.ndarray:
        assert self.t_last is not None
        return signal(self.t_last + horizons_s) + self.bias

    def _reset(self) -> None:
        pass

    @property
    def healthy(self) -> bool:
        return True


def feed(p: Predictor, n: int, t0: float = 0.0) -> np.ndarray:
    t = t0 + np.arange(n) * DT
    for tk in t:
        p.update(tk, signal(tk))
    return t


def test_weights_are_inverse_mse_of_constant_biases_and_the_forecast_their_mix() -> None:
    b = [(0.1, -0.02), (-0.3, 0.01), (0.2, 0.04)]
    mix = SkillMix([Biased(x) for x in b], skill_horizon_s=0.23, skill_memory_s=5.0)
    assert mix.horizon_s == pytest.approx(0.24)
    feed(mix, 5)
    np.testing.assert_allclose(mix.weights, 1.0 / 3.0)  # nothing scored yet: equal weights
    feed(mix, 200, t0=5 * DT)
    inv = 1.0 / np.square(b)  # (M, m)
    w = inv / inv.sum(axis=0)
    np.testing.assert_allclose(mix.weights, w, rtol=1e-9)
    h = np.array([0.0, 0.1, 0.7])
    expected = signal(mix.t_last + h) + (w * np.asarray(b)).sum(axis=0)
    np.testing.assert_allclose(mix.predict(h), expected, atol=1e-12)


def test_an_exact_member_takes_all_the_weight() -> None:
    mix = SkillMix([Biased((0.5, 0.5)), Biased((0.0, 0.0))], 0.1, 2.0)
    feed(mix, 50)
    np.testing.assert_allclose(mix.weights[1], 1.0, atol=1e-12)
    np.testing.assert_allclose(
        mix.predict(np.array([0.3])), signal(mix.t_last + 0.3)[None], atol=1e-9
    )


def test_scores_only_forecasts_whose_target_has_arrived() -> None:
    """Causal: after k updates exactly k - n_h forecasts can have been scored (n_h = 12)."""
    mix = SkillMix([Biased((0.1, 0.1)), Biased((0.2, 0.2))], 0.24, 5.0)
    for k in range(1, 40):
        mix.update((k - 1) * DT, signal((k - 1) * DT))
        assert mix.n_scored == max(0, k - 12), k


def test_a_gap_drops_pending_forecasts_and_reset_forgets_the_scores() -> None:
    mix = SkillMix([Biased((0.1, 0.1)), Biased((0.2, 0.2))], 0.24, 5.0)
    t = feed(mix, 30)
    scored = mix.n_scored
    w = mix.weights.copy()
    feed(mix, 12, t0=t[-1] + 1.0)  # a 1 s gap, then 12 samples: no target of a kept forecast yet
    assert mix.n_scored == scored
    np.testing.assert_allclose(mix.weights, w)  # the scores survive the gap
    mix.reset()
    assert mix.n_scored == 0 and mix.t_last is None
    feed(mix, 3)
    np.testing.assert_allclose(mix.weights, 0.5)


def test_the_mixture_refuses_what_cannot_be_scored() -> None:
    with pytest.raises(PredictorError, match='at least 2'):
        SkillMix([Biased((0, 0))], 0.2, 5.0)
    with pytest.raises(PredictorError, match='skill_horizon_s'):
        SkillMix([Biased((0, 0)), Biased((0, 0))], 0.001, 5.0)
    with pytest.raises(PredictorError, match='skill_memory_s'):
        SkillMix([Biased((0, 0)), Biased((0, 0))], 0.2, 0.0)
    with pytest.raises(PredictorError, match='sample_dt_s'):
        SkillMix([Biased((0, 0)), Biased((0, 0), dt=0.01)], 0.2, 5.0)


def test_ar_short_with_a_skill_horizon_below_one_sample_is_a_config_error() -> None:
    """The user's setting (predictor.skill_horizon_s) is refused as a ConfigError naming it, so a
    standalone node and the CLI exit 2 with the field, not a PredictorError traceback."""
    from wave_predictor.registry import make_predictor
    from wavecomp_common.config import ConfigError

    with pytest.raises(ConfigError, match=r'skill_horizon_s: 0\.001 must be at least one sample'):
        make_predictor('ar_short', 0.02, skill_horizon_s=0.001)
    assert make_predictor('ar_short', 0.02, skill_horizon_s=0.02).horizon_s == pytest.approx(0.02)


def test_ar_short_mixture_beats_or_matches_its_members_on_a_clipped_deck() -> None:
    """The default ar_short (10 s + 4 s ARs mixed) on a rate-limited noisy multi-tone deck, seeds
    3 and 4: its error at the skill horizon is no worse than 1.05 x the better member's (inverse-MSE
    mixing of two forecasts is at most the better one's error when their errors are correlated,
    plus the noise of a 10 s skill estimate)."""
    from wave_predictor.registry import make_predictor

    for seed in (3, 4):
        rng = np.random.default_rng(seed)
        t = np.arange(0, 120, DT)
        f = rng.uniform(0.12, 0.3, 8)
        ph = rng.uniform(0, 2 * math.pi, 8)
        target = (0.25 * np.sin(2 * math.pi * f[:, None] * t + ph[:, None])).sum(0)
        deck = np.empty_like(target)  # a 0.5 m/s rate limiter, like the wave platform
        deck[0] = target[0]
        for k in range(1, t.size):
            deck[k] = deck[k - 1] + np.clip(target[k] - deck[k - 1], -0.5 * DT, 0.5 * DT)
        y = deck + 0.005 * rng.standard_normal(t.size)
        mix = make_predictor('ar_short', DT, shrink=False)  # the mixture itself
        assert isinstance(mix, SkillMix)
        n_h = 12
        errs: dict[str, list[float]] = {'mix': [], 'm0': [], 'm1': []}
        for k in range(t.size - n_h):
            mix.update(t[k], y[k : k + 1])
            if t[k] < 30.0:
                continue
            h = np.array([n_h * DT])
            truth = deck[k + n_h]
            errs['mix'].append(float(mix.predict(h)[0, 0] - truth))
            for i, m in enumerate(mix.members):
                errs[f'm{i}'].append(float(m.predict(h)[0, 0] - truth))
        rms: dict[str, Any] = {k: float(np.sqrt(np.mean(np.square(v)))) for k, v in errs.items()}
        assert rms['mix'] <= 1.05 * min(rms['m0'], rms['m1']), (seed, rms)
