"""Predictor registry: one name per predictor, its config dataclass and its factory."""
from __future__ import annotations

import dataclasses
from typing import Any, Callable, NamedTuple

from wavecomp_common.config import ConfigError, flatten, from_mapping, param, validate

from wave_predictor.ar import ArConfig, ArPredictor, LsArConfig, LsArReference
from wave_predictor.base import Predictor
from wave_predictor.fft_kalman import FftKalmanConfig, FftKalmanPredictor
from wave_predictor.oracle import OracleConfig, OraclePredictor, build_deck_model
from wave_predictor.persistence import PersistenceConfig, PersistencePredictor


#: Paths longer than this are refused at configuration (the controller rejects > 100 000 poses).
MAX_PATH_POSES = 100_000


@dataclasses.dataclass(frozen=True)
class PredictorNodeConfig:
    """Parameters common to every predictor node."""

    horizon_s: float = param(1.0, 0.0, 60.0, 's', 'last pose of the Path is this far ahead of the input stamp')
    path_dt_s: float = param(0.02, 0.001, 5.0, 's', 'time step between Path poses')
    sample_dt_s: float = param(0.02, 0.0001, 10.0, 's', 'nominal input period (sizes buffers and Kalman gains)')
    gap_reset_s: float = param(1.0, 0.001, 3600.0, 's', 'input gap after which the predictor re-initialises')
    coast_limit_s: float = param(1.0, 0.0, 60.0, 's',
                                 'on invalid input, forecast open-loop from the model this long, then publish empty Paths')
    diagnostics_period_s: float = param(1.0, 0.05, 60.0, 's', 'node-clock (sim-time) period of /diagnostics')

    def __post_init__(self) -> None:
        validate(self)
        if self.n_poses > MAX_PATH_POSES:
            msg = (f'horizon_s / path_dt_s = {self.horizon_s} / {self.path_dt_s} gives {self.n_poses} poses; '
                   f'at most {MAX_PATH_POSES} allowed')
            raise ConfigError(msg)

    @property
    def n_poses(self) -> int:
        """Poses per Path: round(horizon_s / path_dt_s) + 1."""
        return int(round(self.horizon_s / self.path_dt_s)) + 1


@dataclasses.dataclass(frozen=True)
class OracleSeed:
    """The oracle's ``seed`` parameter: the seed of wave_sim's DeckMotionModel."""

    seed: int = param(1, 0, 2**31 - 1, '', 'seed of the wave field (wave_sim sim.seed)')

    def __post_init__(self) -> None:
        validate(self)


class PredictorSpec(NamedTuple):
    """A registered predictor: config class, factory ``(sample_dt_s, config, **extra)``, summary."""

    config_cls: type
    factory: Callable[..., Predictor]
    summary: str
    node: bool   # has a ROS node executable


def _oracle(dt: float, cfg: OracleConfig, model: Any = None, sea: Any = None, ship: Any = None,
            seed: int = 1, channels: tuple[int, ...] = (0, 1, 2)) -> Predictor:
    return OraclePredictor(dt, model if model is not None else build_deck_model(sea, ship, seed), cfg,
                           channels=channels)


def _ls_ar(dt: float, cfg: ArConfig, training: Any = None) -> Predictor:
    if training is None:
        raise ConfigError('ls_ar_ref needs training=<(n, m) array> (offline evaluation only)')
    return LsArReference(dt, training, cfg)


PREDICTORS: dict[str, PredictorSpec] = {
    'fft_kalman': PredictorSpec(FftKalmanConfig, lambda dt, cfg: FftKalmanPredictor(dt, cfg),
                                "adaptive FFT + Kalman harmonic predictor (the paper's, Eq. 10-25)", True),
    'ar': PredictorSpec(ArConfig, lambda dt, cfg: ArPredictor(dt, cfg),
                        'recursive least-squares AR(p) with forgetting, iterated multi-step', True),
    'persistence': PredictorSpec(PersistenceConfig, lambda dt, cfg: PersistencePredictor(dt, cfg),
                                 'no prediction: the newest sample', True),
    'oracle': PredictorSpec(OracleConfig, _oracle,
                            'ORACLE, simulation only: the seeded deck model read ahead (upper bound)', True),
    'ls_ar_ref': PredictorSpec(LsArConfig, _ls_ar,
                               'reference: batch least-squares AR(30 s) fitted on a training record, frozen', False),
}

#: extra keyword arguments a factory takes besides config fields
_EXTRA = {'oracle': ('model', 'sea', 'ship', 'seed', 'channels'), 'ls_ar_ref': ('training',)}


def make_predictor(name: str, sample_dt_s: float, config: Any = None, **cfg: Any) -> Predictor:
    """Build a registered predictor.

    Args:
        name: 'fft_kalman', 'ar', 'persistence', 'oracle' or 'ls_ar_ref'.
        sample_dt_s: nominal input period [s].
        config: a ready config dataclass of the predictor (else defaults).
        **cfg: config field overrides (e.g. ``window_s=120``), plus for 'oracle'
            ``model=DeckMotionModel`` (or ``sea=, ship=, seed=`` to build one) and ``channels``,
            for 'ls_ar_ref' ``training=(n, m) array``.

    Raises:
        ConfigError: unknown name, unknown field or out-of-range value.
    """
    spec = PREDICTORS.get(name)
    if spec is None:
        msg = f'unknown predictor {name!r}; known: {", ".join(PREDICTORS)}'
        raise ConfigError(msg)
    extra = {k: cfg.pop(k) for k in list(cfg) if k in _EXTRA.get(name, ())}
    if config is None:
        config = from_mapping(spec.config_cls, cfg, name)
    else:
        if not isinstance(config, spec.config_cls):
            msg = f'{name}: config must be {spec.config_cls.__name__}, got {type(config).__name__}'
            raise ConfigError(msg)
        if cfg:
            config = dataclasses.replace(config, **cfg)
    return spec.factory(float(sample_dt_s), config, **extra)


def node_parameters(name: str) -> dict[str, Any]:
    """Flat default ROS parameters of a predictor node (``{'horizon_s': 1.0, 'window_s': 60.0, ...}``).

    Node config + the predictor's config (unprefixed); the oracle adds ``sea.*``, ``ship.*``
    (wave_sim's SeaConfig/ShipConfig) and ``seed``. Pure (no rclpy): for params files and the
    orchestrator.
    """
    spec = PREDICTORS.get(name)
    if spec is None or not spec.node:
        msg = f'unknown predictor node {name!r}'
        raise ConfigError(msg)
    out = flatten(PredictorNodeConfig())
    out.update(flatten(spec.config_cls()))
    if name == 'oracle':
        from wave_sim.sea import SeaConfig
        from wave_sim.ship import ShipConfig
        out.update(flatten(SeaConfig(), 'sea.'))
        out.update(flatten(ShipConfig(), 'ship.'))
        out.update(flatten(OracleSeed()))
    return out
