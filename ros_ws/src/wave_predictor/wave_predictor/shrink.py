"""Forecasts that know their skill (issue 18): shrink toward the running mean where skill is gone.

A predictor's forecast far beyond its skill horizon is noise around the mean, and worse than the
mean itself: its error variance is up to twice the signal's (NRMSE up to √2), where forecasting
the mean gives NRMSE 1. :class:`SkillShrink` wraps any predictor and, per horizon and channel,
replaces the forecast ŷ_h by

    ỹ_h = μ + β_h (ŷ_h − μ),      β_h = clip(C_h / V_h, 0, 1),

the causal least-squares regression of the outcome on the forecast's anomaly: with forecasts
issued at t and scored when y(t + h) arrives,

    C_h ← λ C_h + (1 − λ) (ŷ_h − μ_t)(y_{t+h} − μ_t),
    V_h ← λ V_h + (1 − λ) (ŷ_h − μ_t)²,       λ = exp(−Δ / skill_memory_s),

μ the running mean (the plain mean of the samples so far, then exponential with
``mean_memory_s`` once that much has come) and Δ the scoring period. β = 1 keeps a
forecast that tracks the outcome, β → 0 gives the mean where the forecast has no skill, and in
between the mean-squared-error optimal mix of the two (the expected squared error of μ + β(ŷ − μ)
is minimal at β = C/V, where it is V_y − C²/V ≤ V_y, the climatology's). Outcome noise that is
uncorrelated with the forecast leaves C unbiased.

Skill is scored on a fixed grid of horizons ``skill_horizons`` (whole input samples, from one
sample to ``max_horizon_s``, about log-spaced); β at any other horizon is interpolated linearly
(β = 1 at h = 0: the newest sample is the forecast there). Grid forecasts are issued every
``score_period_s`` (at least every sample), not at every sample: the statistics need many
independent pairs, not every correlated one; and only while the inner predictor is ``healthy``
(a warm-up fallback says nothing of the model's skill). Until a grid horizon has ``min_scored`` pairs its
β is 1 (the inner forecast unchanged). Only past forecasts and past samples are used (causal).
A gap (a step longer than 1.5 dt) discards the pending forecasts; a reset clears everything.
An inner predictor whose model changes in kind (``model_epoch``, e.g. `ar_ls` growing its order)
has its skill learnt anew from that sample on: the old model's skill says nothing of the new's
(measured: a 600 s memory of `ar_ls`'s first small-order fits shrank its later full-order forecasts
at 2-5 s, NRMSE 0.271 → 0.321 at 2 s on the 20 Hz league sea).
"""

from __future__ import annotations

import collections
import dataclasses
import math
from typing import Any

import numpy as np

from wave_predictor.base import Predictor, PredictorError
from wavecomp_common.config import param, validate


@dataclasses.dataclass(frozen=True)
class ShrinkConfig:
    """Settings of :class:`SkillShrink` (the ``skill_*`` fields of a predictor's config)."""

    skill_memory_s: float = param(
        600.0, 1.0, 1e6, 's', 'time constant of the forecast-skill statistics C_h, V_h'
    )
    mean_memory_s: float = param(600.0, 1.0, 1e6, 's', 'time constant of the running mean μ')
    max_horizon_s: float = param(10.0, 0.01, 600.0, 's', 'longest horizon scored')
    n_horizons: int = param(12, 1, 64, '', 'horizons scored (about log-spaced, whole samples)')
    score_period_s: float = param(1.0, 0.0, 60.0, 's', 'period of the scored grid forecasts')
    min_scored: int = param(50, 1, 100_000, '', 'scored pairs before a horizon is shrunk')

    def __post_init__(self) -> None:
        validate(self)


@dataclasses.dataclass(frozen=True)
class ShrinkSettings:
    """The shrink's fields of a predictor's config (its dataclass inherits them):
    :func:`with_shrink` reads them."""

    shrink: bool = param(
        True,
        doc='shrink the forecast toward the running mean where its causal skill is gone '
        '(wave_predictor.shrink: NRMSE never above climatology)',
    )
    shrink_memory_s: float = param(
        600.0, 1.0, 1e6, 's', 'time constant of the skill statistics of the shrink'
    )


def skill_grid(sample_dt_s: float, max_horizon_s: float, n: int) -> np.ndarray:
    """Scored horizons [s]: about ``n`` log-spaced whole-sample multiples from one sample to
    ``max_horizon_s`` (at least one sample), distinct, ascending."""
    k_max = max(1, int(round(max_horizon_s / sample_dt_s)))
    ks = np.unique(np.round(np.geomspace(1.0, k_max, max(1, n))).astype(int))
    return ks * sample_dt_s


class SkillShrink(Predictor):
    """``inner``'s forecast shrunk toward the running mean by its causal skill (module docstring).

    Args:
        inner: the predictor whose forecasts are shrunk (its name is kept).
        config: :class:`ShrinkConfig`.
    """

    def __init__(self, inner: Predictor, config: ShrinkConfig | None = None) -> None:
        super().__init__(inner.sample_dt_s)
        self.inner = inner
        self.name = inner.name
        self.shrink_config = cfg = config or ShrinkConfig()
        dt = self.sample_dt_s
        self.grid_s = skill_grid(dt, cfg.max_horizon_s, cfg.n_horizons)
        self._stride = max(1, int(round(cfg.score_period_s / dt)))
        period = self._stride * dt
        self._lam = math.exp(-period / cfg.skill_memory_s)
        self._mean_alpha = 1.0 - math.exp(-dt / cfg.mean_memory_s)
        self._clear()

    def __getattr__(self, name: str) -> Any:
        """The inner predictor's own attributes (``config``, ``order``, ``weights`` ...) read
        through the wrapper (called only for names the wrapper does not have)."""
        if name.startswith('__') or name == 'inner':
            raise AttributeError(name)
        return getattr(self.inner, name)

    def _clear(self) -> None:
        #: per grid horizon: (target time, forecast anomaly (m,), mean at issue (m,)), in order
        self._pending: list[collections.deque[tuple[float, np.ndarray, np.ndarray]]] = [
            collections.deque() for _ in self.grid_s
        ]
        self._c: np.ndarray | None = None  # (J, m)
        self._v: np.ndarray | None = None  # (J, m)
        self._n = np.zeros(self.grid_s.size, dtype=int)
        self._mu: np.ndarray | None = None
        self._n_mean = 0
        self._since = 0
        self._epoch = 0  # the inner model's model_epoch the skill statistics belong to

    def _update(self, t_s: float, y: np.ndarray, dt_s: float | None) -> None:
        self.inner.update(t_s, y)
        if self._mu is None or self._mu.size != y.size:
            self._mu = np.zeros_like(y)
            self._n_mean = 0
            self._c = np.zeros((self.grid_s.size, y.size))
            self._v = np.zeros((self.grid_s.size, y.size))
        assert self._c is not None and self._v is not None
        epoch = getattr(self.inner, 'model_epoch', 0)
        if (dt_s is not None and dt_s > 1.5 * self.sample_dt_s) or epoch != self._epoch:
            for q in self._pending:
                q.clear()  # targets that may fall into the gap, or the old model's forecasts
        if epoch != self._epoch:  # a new model: its skill is learnt from now on
            self._epoch = epoch
            self._c[:] = 0.0
            self._v[:] = 0.0
            self._n[:] = 0
        half = 0.5 * self.sample_dt_s
        lam = self._lam
        for j, q in enumerate(self._pending):
            while q and q[0][0] <= t_s + half:
                t_target, anom, mu = q.popleft()
                if abs(t_target - t_s) > half:
                    continue  # its sample never came (a jitter of the input times)
                out = y - mu
                self._c[j] = lam * self._c[j] + (1.0 - lam) * anom * out
                self._v[j] = lam * self._v[j] + (1.0 - lam) * anom * anom
                self._n[j] += 1
        self._n_mean += 1  # the plain mean of what came until the memory is full, then the EMA
        self._mu += max(1.0 / self._n_mean, self._mean_alpha) * (y - self._mu)
        self._since += 1
        if self._since >= self._stride and self.inner.healthy:  # a fallback is not its skill
            self._since = 0
            anom = self.inner.predict(self.grid_s) - self._mu  # (J, m)
            mu = self._mu.copy()
            for j, h in enumerate(self.grid_s):
                self._pending[j].append((t_s + float(h), anom[j], mu))

    def betas(self) -> np.ndarray:
        """(J, m) current shrink factor per scored horizon and channel (1 until scored)."""
        if self._c is None or self._v is None:
            return np.ones((self.grid_s.size, 1))
        pos = self._v > 0.0
        b = np.where(pos, self._c / np.where(pos, self._v, 1.0), 1.0)  # no 0/0 to silence
        b = np.clip(b, 0.0, 1.0)
        b[self._n < self.shrink_config.min_scored] = 1.0
        return b

    def _predict(self, horizons_s: np.ndarray) -> np.ndarray:
        fc = self.inner.predict(horizons_s)
        if self._mu is None:
            return fc
        b = self.betas()  # (J, m)
        grid = np.concatenate([[0.0], self.grid_s])
        full = np.concatenate([np.ones((1, b.shape[1])), b], axis=0)
        beta = np.stack(
            [np.interp(horizons_s, grid, full[:, c]) for c in range(full.shape[1])], axis=1
        )
        return self._mu + beta * (fc - self._mu)

    def _reset(self) -> None:
        self.inner.reset()
        self._clear()

    @property
    def healthy(self) -> bool:
        return self.inner.healthy

    def stats(self) -> dict[str, Any]:
        out = self.inner.stats()
        out['skill_shrink'] = {
            'horizons_s': self.grid_s.round(4).tolist(),
            'beta': self.betas().round(3).tolist(),
            'n_scored': self._n.tolist(),
        }
        return out


def with_shrink(inner: Predictor, config: Any) -> Predictor:
    """``inner`` wrapped in :class:`SkillShrink` if ``config.shrink`` is set, with
    ``config.shrink_memory_s`` as its skill memory and ``config.max_horizon_s`` (if any) as the
    longest horizon scored; else ``inner`` itself."""
    if not getattr(config, 'shrink', False):
        return inner
    try:
        cfg = ShrinkConfig(
            skill_memory_s=float(config.shrink_memory_s),
            max_horizon_s=float(getattr(config, 'max_horizon_s', ShrinkConfig.max_horizon_s)),
        )
    except ValueError as exc:
        raise PredictorError(str(exc)) from exc
    return SkillShrink(inner, cfg)
