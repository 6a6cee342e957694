"""Skill-weighted mixture: several forecasters, each weighted by its own recent error at one horizon.

The AR memory that forecasts the deck best at the lead time depends on the sea: a long memory
(10 s) wins on a narrow-band, noisy Beaufort-3 deck, a short one (4 s) where the wave platform's
speed limit clips the deck into kinks (Beaufort 4-5) (docs/predictors.md §2b). The mixture runs
them side by side and lets their causal track record decide, per channel.

At every update t_k each member's forecast of y(t_k + h) is kept, h = ``skill_horizon_s``
rounded to whole input samples (h = n_h·dt). When the sample at t_k + h arrives, each member's
squared error e_i² updates its exponential mean per channel,

    m_i ← λ m_i + (1 − λ) e_i²,      λ = exp(−dt / skill_memory_s),

and the mixture's forecast at any horizon is Σ_i w_i ŷ_i with inverse-MSE weights
w_i = m_i⁻¹ / Σ_j m_j⁻¹ (the minimum-variance combination of unbiased forecasts with uncorrelated
errors; correlated errors make it conservative, never worse than the worst member). Until a member
has been scored the weights are equal. Only past forecasts and past samples are used (causal).
A gap (a step longer than 1.5 dt) or a reset discards the pending forecasts; the scores are kept
across a gap (they describe the members, not the last minute's data) and cleared by a reset.
"""

from __future__ import annotations

import collections
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from wave_predictor.base import Predictor, PredictorError


class SkillMix(Predictor):
    """Inverse-MSE mixture of ``members`` scored at ``skill_horizon_s`` (module docstring).

    Args:
        members: two or more predictors with the same ``sample_dt_s``.
        skill_horizon_s: h [s], the horizon the weights are earned at (the controller's lead time);
            0 is refused (every forecast is the newest sample there).
        skill_memory_s: time constant of the running squared error [s].
        name: registry name of the mixture.
    """

    def __init__(
        self,
        members: Sequence[Predictor],
        skill_horizon_s: float,
        skill_memory_s: float,
        name: str = 'mix',
    ) -> None:
        if len(members) < 2:
            msg = f'SkillMix needs at least 2 members, got {len(members)}'
            raise PredictorError(msg)
        dt = members[0].sample_dt_s
        super().__init__(dt)
        if any(abs(m.sample_dt_s - dt) > 1e-12 * dt for m in members):
            raise PredictorError('SkillMix members must share sample_dt_s')
        n_h = int(round(skill_horizon_s / dt))
        if not (math.isfinite(skill_horizon_s) and n_h >= 1):
            msg = f'skill_horizon_s: {skill_horizon_s!r} must be at least one sample ({dt} s)'
            raise PredictorError(msg)
        if not (math.isfinite(skill_memory_s) and skill_memory_s > 0.0):
            msg = f'skill_memory_s: {skill_memory_s!r} must be a finite number > 0 s'
            raise PredictorError(msg)
        self.members = list(members)
        self.name = name
        self.horizon_s = n_h * dt
        self._h = np.array([self.horizon_s])  # the scoring horizon, as predict() takes it
        self._lam = math.exp(-dt / skill_memory_s)
        self._clear()

    def _clear(self) -> None:
        self._pending: collections.deque[tuple[float, np.ndarray]] = collections.deque()
        self._mse: np.ndarray | None = None  # (M, m) running squared error; NaN = not scored
        self.n_scored = 0

    def _update(self, t_s: float, y: np.ndarray, dt_s: float | None) -> None:
        for m in self.members:
            m.update(t_s, y)
        if self._mse is None or self._mse.shape[1] != y.size:
            self._mse = np.full((len(self.members), y.size), np.nan)
        if dt_s is not None and dt_s > 1.5 * self.sample_dt_s:
            self._pending.clear()  # forecasts made before a gap target instants we may not see
        half = 0.5 * self.sample_dt_s
        while self._pending and self._pending[0][0] <= t_s + half:
            t_target, fc = self._pending.popleft()
            if abs(t_target - t_s) <= half:
                e2 = (fc - y[None, :]) ** 2
                fresh = np.isnan(self._mse)
                lam = self._lam
                self._mse = np.where(fresh, e2, lam * self._mse + (1.0 - lam) * e2)
                self.n_scored += 1
        fc_h = np.stack([m.predict(self._h)[0] for m in self.members])  # (M, m)
        self._pending.append((t_s + self.horizon_s, fc_h))

    @property
    def weights(self) -> np.ndarray:
        """(M, m) current weight of each member per channel (columns sum to 1)."""
        assert self._mse is not None
        m = self._mse
        if np.any(np.isnan(m)):
            return np.full(m.shape, 1.0 / m.shape[0])
        inv = 1.0 / np.maximum(m, 1e-300)
        return inv / inv.sum(axis=0, keepdims=True)

    def _predict(self, horizons_s: np.ndarray) -> np.ndarray:
        w = self.weights  # (M, m)
        fc = np.stack([m.predict(horizons_s) for m in self.members])  # (M, k, m)
        return np.einsum('im,ikm->km', w, fc)

    def _reset(self) -> None:
        for m in self.members:
            m.reset()
        self._clear()

    @property
    def healthy(self) -> bool:
        return all(m.healthy for m in self.members)

    def stats(self) -> dict[str, Any]:
        out = super().stats()
        out['skill_horizon_s'] = self.horizon_s
        out['n_scored'] = self.n_scored
        if self._mse is not None:
            out['mix_weights'] = self.weights.round(4).tolist()
        out['members'] = [m.stats() for m in self.members]
        return out
