"""Adaptive FFT + Kalman deck-motion predictor (Eq. 10-25), baselines (persistence, AR), forecast
fusion, offline scoring, the predictor registry (built-ins and plugins) and the predictor nodes.

May import: numpy, scipy, wavecomp_common (rclpy only in the node module). Imports nothing of
wave_bringup or wave_sim: the oracle, which reads the simulator's own future, lives in wave_sim
and registers itself as a plugin (wave_sim.oracle); the offline tools take a synthetic record's
deck model as an argument (wave_bringup.offline gives them the simulator's).

Importing the package sets ``OPENBLAS_NUM_THREADS=1`` (unless already set) before numpy loads:
the predictors work on tiny matrices (DARE of 2N+1 ≤ 65 states), where BLAS threads only add
contention — measured 4-5x slower DARE solves on this shared 2-core machine.
"""

from __future__ import annotations

import os as _os

_os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

from typing import Any as _Any  # noqa: E402 (after the BLAS thread setting)

_API = {
    'Predictor': 'wave_predictor.base',
    'PredictorError': 'wave_predictor.base',
    'make_predictor': 'wave_predictor.registry',
    'PREDICTORS': 'wave_predictor.registry',
    'node_parameters': 'wave_predictor.registry',
    'PredictorNodeConfig': 'wave_predictor.registry',
    'FftKalmanConfig': 'wave_predictor.fft_kalman',
    'FftKalmanPredictor': 'wave_predictor.fft_kalman',
    'ArConfig': 'wave_predictor.ar',
    'ArPredictor': 'wave_predictor.ar',
    'LsArReference': 'wave_predictor.ar',
    'PersistencePredictor': 'wave_predictor.persistence',
}
__all__ = sorted(_API)


def __getattr__(name: str) -> _Any:
    """Lazy public API (``from wave_predictor import make_predictor``) without import-time cost."""
    if name in _API:
        import importlib  # lazy: attribute access loads its submodule (PEP 562)

        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
