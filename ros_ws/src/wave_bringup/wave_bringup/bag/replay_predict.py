"""Moved: replay-predict is :mod:`wave_bringup.replay_predict`, its scoring
:mod:`wave_predictor.scoring`. This stub only keeps the names ``wave_bringup.bag`` re-exports;
delete it together with that re-export (``bag/__init__.py``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from wave_predictor.scoring import PredictorScore


def replay_predict(*args: Any, **kwargs: Any) -> list[PredictorScore]:
    """:func:`wave_bringup.replay_predict.replay_predict`."""
    # lazy: wave_bringup.replay_predict imports this package
    from wave_bringup.replay_predict import replay_predict as impl

    return impl(*args, **kwargs)


def replay_predict_main(argv: Sequence[str] | None = None) -> int:
    """:func:`wave_bringup.replay_predict.replay_predict_main`."""
    # lazy: wave_bringup.replay_predict imports this package
    from wave_bringup.replay_predict import replay_predict_main as impl

    return impl(argv)


__all__ = ['PredictorScore', 'replay_predict', 'replay_predict_main']
