"""Persistence baseline: no prediction, the forecast is the newest sample at every horizon."""

from __future__ import annotations

import dataclasses

import numpy as np

from wave_predictor.base import Predictor
from wavecomp_common.config import validate


@dataclasses.dataclass(frozen=True)
class PersistenceConfig:
    """Persistence has no tunables (the dataclass keeps the registry uniform)."""

    def __post_init__(self) -> None:
        validate(self)


class PersistencePredictor(Predictor):
    """ŷ(t_last + h) = y(t_last) for every h: what a controller without prediction does."""

    name = 'persistence'

    def __init__(self, sample_dt_s: float, config: PersistenceConfig | None = None) -> None:
        super().__init__(sample_dt_s)
        self.config = config or PersistenceConfig()

    def _update(self, t_s: float, y: np.ndarray, dt_s: float | None) -> None:
        return None

    def _predict(self, horizons_s: np.ndarray) -> np.ndarray:
        return self._persistence(horizons_s)

    def _reset(self) -> None:
        return None

    @property
    def healthy(self) -> bool:
        return self._y_last is not None
