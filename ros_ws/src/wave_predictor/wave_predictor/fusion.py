"""Forecast fusion: exponential averaging of successive forecasts of the *same* future instant.

Every tick a predictor forecasts ``y(t_k + h)`` afresh. For the controller only the value at the
lead time matters, and the independent part of the error of successive forecasts (the
measurement noise the model passes, the jumps of an online re-fit) turns into tick-to-tick
jitter of the leg command, which the leg servos see as acceleration. Averaging the forecasts of
one absolute target time ``T`` made at ticks k, k-1, k-2, ... (horizons T - t_k, T - t_{k-1}, ...)
removes that jitter without shifting the forecast in time: every term targets ``T``::

    S_k(h) = alpha R_k(h) + (1 - alpha) S_{k-1}(h + dt)          (h on the grid 0, dt, ..., H)

R_k the wrapped predictor's raw forecast, S the fused one, dt the nominal sample period, and
S_{k-1}(H + dt) := R_k(H) at the far end. The older forecasts have longer horizons, so the price
is a mean extra horizon of ``(1 - alpha)/alpha`` samples; ``alpha = 1`` is the raw predictor.
A step that is not one nominal sample (a gap, a reset) restarts the average from the raw
forecast. Forecasts at any h in [0, H] are read by linear interpolation on the grid, beyond H
from the raw predictor.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from wave_predictor.base import Predictor, PredictorError


class FusedPredictor(Predictor):
    """Wraps any :class:`Predictor` with forecast fusion (module docstring).

    Args:
        inner: the predictor whose forecasts are fused.
        alpha: weight of the newest forecast, in (0, 1]; 1 = no fusion.
        horizon_s: H, the longest fused horizon [s] (the Path's horizon).
    """

    def __init__(self, inner: Predictor, alpha: float, horizon_s: float) -> None:
        super().__init__(inner.sample_dt_s)
        if not (0.0 < alpha <= 1.0):
            msg = f'fusion_alpha: {alpha!r} must be in (0, 1]'
            raise PredictorError(msg)
        self.inner = inner
        self.name = inner.name
        self.alpha = float(alpha)
        n = max(1, int(np.ceil(horizon_s / inner.sample_dt_s - 1e-9)))
        self._grid = np.arange(n + 1) * inner.sample_dt_s  # (K,) horizons 0..H
        self._fused: np.ndarray | None = None  # (K, m)
        self.restarts = 0

    def _update(self, t_s: float, y: np.ndarray, dt_s: float | None) -> None:
        self.inner.update(t_s, y)
        raw = self.inner.predict(self._grid)
        regular = dt_s is not None and abs(dt_s - self.sample_dt_s) <= 1e-6 * self.sample_dt_s
        if self._fused is None or not regular or self.alpha >= 1.0:
            if self._fused is not None and not regular:
                self.restarts += 1
            self._fused = raw
            return
        shifted = np.vstack([self._fused[1:], raw[-1:]])  # S_{k-1}(h + dt)
        self._fused = self.alpha * raw + (1.0 - self.alpha) * shifted

    def _predict(self, horizons_s: np.ndarray) -> np.ndarray:
        if self.alpha >= 1.0:  # no fusion: the raw forecast itself, off the grid too
            return self.inner.predict(horizons_s)
        assert self._fused is not None
        g = self._grid
        out = np.empty((horizons_s.size, self._fused.shape[1]))
        inside = horizons_s <= g[-1]
        if np.any(inside):
            for c in range(self._fused.shape[1]):
                out[inside, c] = np.interp(horizons_s[inside], g, self._fused[:, c])
        if not np.all(inside):
            out[~inside] = self.inner.predict(horizons_s[~inside])
        return out

    def _reset(self) -> None:
        self.inner.reset()
        self._fused = None

    @property
    def healthy(self) -> bool:
        return self.inner.healthy

    def stats(self) -> dict[str, Any]:
        out = self.inner.stats()
        out.update(fusion_alpha=self.alpha, fusion_restarts=self.restarts)
        return out

    def __getattr__(self, name: str) -> Any:
        # everything else (observe_truth of the oracle, coefficients, ...) is the inner predictor's
        if name == 'inner':
            raise AttributeError(name)
        return getattr(self.inner, name)
