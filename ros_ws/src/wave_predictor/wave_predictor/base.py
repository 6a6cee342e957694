"""The interface every deck-motion predictor implements, and small shared helpers.

A predictor is a causal, streaming forecaster of an m-channel signal ``y(t)`` (the graph uses
m = 3: ``[heave_m, roll_rad, pitch_rad]``, DESIGN.md §4). It is fed one sample at a time with
:meth:`Predictor.update` and asked for ``y(t_last + h)`` at any horizons ``h >= 0`` with
:meth:`Predictor.predict`. Nothing here imports ``rclpy``: the same objects run inside the ROS
node (:mod:`wave_predictor.nodes`) and in the offline evaluator (:mod:`wave_predictor.evaluate`).
"""

from __future__ import annotations

import abc
from typing import Any

import numpy as np
from scipy.interpolate import make_interp_spline


class PredictorError(ValueError):
    """A predictor was given an invalid sample, horizon or configuration."""


class Predictor(abc.ABC):
    """Causal m-channel forecaster (abstract base).

    Contract (checked by every implementation):

    * ``update(t_s, y)``: one new sample, ``t_s`` strictly increasing [s], ``y`` shape ``(m,)``
      finite. Steps longer than the nominal ``sample_dt_s`` are bridged (model propagation or
      interpolation); whether a long gap should reset the predictor is the caller's decision
      (:meth:`reset`).
    * ``predict(horizons_s)``: ``horizons_s`` shape ``(k,)``, each ``>= 0`` [s] →
      ``(k, m)`` forecasts of ``y(t_last + h)``. Before the first sample: :class:`PredictorError`.
      Before a predictor is ready (e.g. buffer still filling) it returns the persistence forecast
      and reports ``healthy = False``.
    * ``reset()``: forget everything (back to the state after construction).
    * ``healthy``: the forecast comes from a converged model (not a fallback).
    * ``stats()``: JSON-able dict of internal state for /diagnostics and reports.
    """

    #: registry name ('fft_kalman', 'ar', ...), set by subclasses
    name: str = ''

    def __init__(self, sample_dt_s: float) -> None:
        if not (np.isfinite(sample_dt_s) and sample_dt_s > 0.0):
            msg = f'sample_dt_s must be a positive finite number, got {sample_dt_s!r}'
            raise PredictorError(msg)
        self.sample_dt_s = float(sample_dt_s)
        self._t_last: float | None = None
        self._y_last: np.ndarray | None = None
        self.n_updates = 0

    # -- interface ---------------------------------------------------------------------------
    @abc.abstractmethod
    def _update(self, t_s: float, y: np.ndarray, dt_s: float | None) -> None:
        """Absorb a validated sample; ``dt_s`` is the step since the previous one (None: first)."""

    @abc.abstractmethod
    def _predict(self, horizons_s: np.ndarray) -> np.ndarray:
        """(k,) validated horizons -> (k, m) forecasts (at least one sample has been seen)."""

    @abc.abstractmethod
    def _reset(self) -> None:
        """Forget the model state."""

    @property
    @abc.abstractmethod
    def healthy(self) -> bool:
        """True when the forecast comes from a converged model rather than a fallback."""

    def update(self, t_s: float, y: np.ndarray) -> None:
        """Absorb one causal sample ``y`` (shape (m,)) taken at time ``t_s`` [s]."""
        t_s = float(t_s)
        y = np.asarray(y, dtype=float).reshape(-1)
        if not np.isfinite(t_s):
            msg = f'{self.name}: non-finite sample time {t_s!r}'
            raise PredictorError(msg)
        if not np.all(np.isfinite(y)):
            msg = f'{self.name}: non-finite sample {y!r} at t={t_s}'
            raise PredictorError(msg)
        if self._y_last is not None and y.shape != self._y_last.shape:
            msg = f'{self.name}: sample has {y.size} channels, expected {self._y_last.size}'
            raise PredictorError(msg)
        dt = None
        if self._t_last is not None:
            dt = t_s - self._t_last
            if dt <= 0.0:
                msg = f'{self.name}: sample time {t_s} is not after the previous one {self._t_last}'
                raise PredictorError(msg)
        self._update(t_s, y, dt)
        self._t_last, self._y_last = t_s, y.copy()
        self.n_updates += 1

    def predict(self, horizons_s: np.ndarray) -> np.ndarray:
        """Forecasts of ``y(t_last + h)`` for each horizon ``h`` [s]: (k,) -> (k, m)."""
        h = np.atleast_1d(np.asarray(horizons_s, dtype=float))
        # finite and >= 0 in two reductions (a NaN makes min() NaN, which fails the comparison)
        if h.ndim != 1 or (h.size > 0 and not (h.min() >= 0.0 and h.max() < np.inf)):
            msg = f'{self.name}: horizons must be a 1-D array of finite values >= 0, got {horizons_s!r}'
            raise PredictorError(msg)
        if self._t_last is None:
            msg = f'{self.name}: predict() before the first update()'
            raise PredictorError(msg)
        return self._predict(h)

    def reset(self) -> None:
        """Forget every sample (state as after construction)."""
        self._t_last = None
        self._y_last = None
        self.n_updates = 0
        self._reset()

    def stats(self) -> dict[str, Any]:
        """Diagnostic counters (JSON-able)."""
        return {
            'predictor': self.name,
            'healthy': self.healthy,
            'n_updates': self.n_updates,
            't_last_s': self._t_last,
        }

    # -- helpers -----------------------------------------------------------------------------
    @property
    def t_last(self) -> float | None:
        """Time of the newest sample [s] (None before the first)."""
        return self._t_last

    @property
    def n_channels(self) -> int | None:
        """m, known after the first sample."""
        return None if self._y_last is None else int(self._y_last.size)

    def _persistence(self, horizons_s: np.ndarray) -> np.ndarray:
        assert self._y_last is not None
        return np.tile(self._y_last, (horizons_s.size, 1))

    def _missing_steps(self, dt_s: float | None) -> int:
        """Number of nominal samples missing inside a step of ``dt_s`` (0 for a regular step)."""
        if dt_s is None:
            return 0
        return max(0, int(round(dt_s / self.sample_dt_s)) - 1)


class RingBuffer:
    """Fixed-capacity (capacity, m) sample history with O(1) append and a contiguous view.

    Every row is written twice (at ``i`` and ``i + capacity``), so the newest ``n`` rows are
    always the contiguous slice ``_data[j - n + 1 : j + 1]`` with no copy.
    """

    def __init__(self, capacity: int, m: int) -> None:
        self.capacity = int(capacity)
        self._data = np.zeros((2 * self.capacity, m))
        self._i = -1
        self.size = 0

    def append(self, row: np.ndarray) -> None:
        self._i = (self._i + 1) % self.capacity
        self._data[self._i] = row
        self._data[self._i + self.capacity] = row
        self.size = min(self.size + 1, self.capacity)

    def last(self, n: int) -> np.ndarray:
        """The newest ``min(n, size)`` rows, oldest first: (n, m) view."""
        n = min(int(n), self.size)
        j = self._i + self.capacity
        return self._data[j - n + 1 : j + 1]

    def strided(self, n: int, stride: int) -> np.ndarray:
        """Rows newest, newest-stride, ...: (n, m) view, newest FIRST ((n-1)*stride < capacity)."""
        j = self._i + self.capacity
        start = j - (int(n) - 1) * int(stride)
        if start < 0:
            msg = f'strided({n}, {stride}) exceeds the buffer capacity {self.capacity}'
            raise PredictorError(msg)
        return self._data[start : j + 1 : stride][::-1]

    def clear(self) -> None:
        self._data[:] = 0.0
        self._i = -1
        self.size = 0


class GridInterpolator:
    """Cubic-spline weights from a uniform grid of values to arbitrary horizons (cached).

    Given values on the grid ``tau_j = (j - n_past + 1)·step``, j = 0..n_past+n_future-1 (past
    samples up to tau = 0, then forecasts), the not-a-knot cubic spline through them evaluated at
    ``h`` is linear in the values: ``y(h) = W(h) @ values``. ``W`` (k, n_grid) is computed once
    per horizon set. Horizons beyond the last grid point are clamped to it.
    """

    def __init__(self, step_s: float, n_past: int, n_future: int) -> None:
        self.step_s = float(step_s)
        self.n_past = int(n_past)
        self.n_future = int(n_future)
        self.grid = (np.arange(self.n_past + self.n_future) - (self.n_past - 1)) * self.step_s
        self._cache: dict[bytes, np.ndarray] = {}

    def weights(self, horizons_s: np.ndarray) -> np.ndarray:
        key = horizons_s.tobytes()
        w = self._cache.get(key)
        if w is None:
            if len(self._cache) > 64:
                self._cache.clear()
            h = np.clip(horizons_s, self.grid[0], self.grid[-1])
            eye = np.eye(self.grid.size)
            w = make_interp_spline(self.grid, eye, k=min(3, self.grid.size - 1))(h)
            w[np.isclose(h, 0.0)] = eye[self.n_past - 1]  # exactly the newest sample at h = 0
            self._cache[key] = w
        return w
