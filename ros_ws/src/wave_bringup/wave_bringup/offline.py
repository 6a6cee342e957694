"""The offline tools of the chain's packages, given the simulator's sea model.

hinf_filter and wave_predictor import nothing of wave_sim (issue 16), so their offline tools take
the deck model or record they are scored on as an argument; this module is where the simulator's
is handed to them, for the commands ``wavecomp predict-eval`` (synthetic records),
``wavecomp predict-bench`` and ``wavecomp filter-report``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hinf_filter import report as filter_report
from wave_predictor import bench as predict_bench
from wave_predictor import eval_cli
from wave_sim.sea import SeaConfig
from wave_sim.sensor import MotionSensor, SensorConfig
from wave_sim.ship import DeckMotionModel, ShipConfig

#: the paper's Fig. 8 case: strong engine/structural interference (5 cm / 0.2 deg per line)
FIG8_SENSOR = SensorConfig(interference_amp_heave_m=0.05, interference_amp_angle_deg=0.2)


def deck_model(preset: str, seed: int, ship_mode: str = 'vessel') -> DeckMotionModel:
    """wave_sim's DeckMotionModel of sea ``preset`` ('beaufort_4', ...) and the default ship in
    ``ship_mode`` ('vessel', ...), seeded: a :data:`wave_predictor.evaluate.DeckModelFactory`."""
    ship = (
        ShipConfig() if ship_mode == 'vessel' else dataclasses.replace(ShipConfig(), mode=ship_mode)
    )
    return DeckMotionModel(SeaConfig(preset=preset), ship, int(seed))


def fig8_record(duration_s: float, dt_s: float, seed: int = 1) -> filter_report.Record:
    """Seeded Beaufort-4 deck motion (vessel) and its reading by the Fig. 8 sensor (``seed + 1``):
    a :data:`hinf_filter.report.RecordSource`."""
    t = np.arange(int(round(duration_s / dt_s))) * dt_s
    model = DeckMotionModel(SeaConfig(), ShipConfig(), int(seed))
    true = np.asarray(model.motion(t))
    sensor = MotionSensor(FIG8_SENSOR, dt_s, int(seed) + 1)
    meas = np.array([sensor.measure(tk, xk) for tk, xk in zip(t, true)])
    return filter_report.Record(
        t,
        true,
        meas,
        float(model.dominant_frequency_hz),
        f'wave_sim: DeckMotionModel(SeaConfig() [beaufort_4], ShipConfig() [vessel], '
        f'seed={seed}) + MotionSensor(fig8_sensor, seed={seed + 1})',
    )


def predict_eval_main(argv: list[str] | None = None) -> int:
    """``wavecomp predict-eval``: wave_predictor.eval_cli with the simulator's deck model."""
    return eval_cli.main(argv, deck_model=deck_model)


def predict_bench_main(argv: list[str] | None = None) -> int:
    """``wavecomp predict-bench``: wave_predictor.bench on the simulator's Beaufort-4 deck."""
    return predict_bench.main(argv, deck_model=deck_model)


def filter_report_main(argv: list[str] | None = None) -> int:
    """``wavecomp filter-report``: hinf_filter.report on the simulator's Fig. 8 record."""
    return filter_report.main(argv, record=fig8_record, prog='wavecomp filter-report')
