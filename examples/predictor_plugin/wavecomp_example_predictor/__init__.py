"""Example wavecomp predictor plugin: damped-trend exponential smoothing (Gardner & McKenzie 1985).

Per channel, a level ℓ and a trend b (per second) are smoothed from each sample y_t that arrives
after a step Δt:

    ℓ_t = α·y_t + (1 − α)·(ℓ + b·Δt),        b_t = β·(ℓ_t − ℓ)/Δt + (1 − β)·b

and the forecast h seconds ahead lets the trend die out with time constant τ (``damping_s``):

    ŷ(t + h) = ℓ_t + b_t·τ·(1 − exp(−h/τ)).

It is a classical short-horizon forecaster with no model of the waves, so it sits between the
persistence baseline and the project's AR and harmonic predictors. It is written only from
docs/predictor_api.md: a subclass of ``wave_predictor.base.Predictor`` with a frozen config
dataclass whose fields are made with ``param()``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from wave_predictor.base import Predictor
from wavecomp_common.config import param, validate


@dataclasses.dataclass(frozen=True)
class DampedTrendConfig:
    """Parameters: ``--set predictor.damped_trend.<field>=`` and the node's ROS parameters."""

    alpha: float = param(0.3, 0.001, 1.0, '', 'level smoothing weight α of each new sample')
    beta: float = param(0.1, 0.0, 1.0, '', 'trend smoothing weight β')
    damping_s: float = param(0.5, 0.01, 60.0, 's', 'time constant τ over which the trend dies out')
    min_samples: int = param(10, 2, 100_000, '', 'samples before the forecast counts as healthy')

    def __post_init__(self) -> None:
        validate(self)


class DampedTrendPredictor(Predictor):
    """damped-trend exponential smoothing (example plugin, docs/predictor_api.md)"""

    name = 'damped_trend'
    config_cls = DampedTrendConfig

    def __init__(self, sample_dt_s: float, config: DampedTrendConfig | None = None) -> None:
        super().__init__(sample_dt_s)
        self.config = config or DampedTrendConfig()
        self._reset()

    def _reset(self) -> None:
        self._level: np.ndarray | None = None
        self._trend: np.ndarray | None = None
        self._n = 0

    def _update(self, t_s: float, y: np.ndarray, dt_s: float | None) -> None:
        c = self.config
        if self._level is None or self._trend is None or dt_s is None:
            self._level, self._trend = y.copy(), np.zeros_like(y)
        else:
            prev = self._level
            self._level = c.alpha * y + (1.0 - c.alpha) * (prev + self._trend * dt_s)
            self._trend = c.beta * (self._level - prev) / dt_s + (1.0 - c.beta) * self._trend
        self._n += 1

    def _predict(self, horizons_s: np.ndarray) -> np.ndarray:
        assert self._level is not None and self._trend is not None
        tau = self.config.damping_s
        gain = tau * -np.expm1(-horizons_s / tau)  # (k,) seconds of trend: τ(1 − e^{−h/τ})
        return self._level[None, :] + gain[:, None] * self._trend[None, :]

    @property
    def healthy(self) -> bool:
        return self._n >= self.config.min_samples
