"""Predictor registry: one name per predictor, its config dataclass and its factory.

Built-in predictors are in :data:`PREDICTORS`; installed packages add their own through the entry
point group ``wavecomp.predictors`` (:data:`ENTRY_POINT_GROUP`, docs/predictor_api.md): the entry
point's name is the predictor's name, its object a subclass of :class:`~wave_predictor.base.Predictor`
built as ``Cls(sample_dt_s)``, or ``Cls(sample_dt_s, config)`` when the class names a config
dataclass in ``config_cls`` (fields made with :func:`wavecomp_common.config.param`), or a ready
:class:`PredictorSpec` when it needs more (wave_sim's oracle registers itself this way). Every lookup
by name goes through :func:`predictor_spec`, so every command that takes a predictor name finds them.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.metadata
import inspect
import keyword
from collections.abc import Callable
from typing import Any, NamedTuple

from wave_predictor.ar import (
    ArConfig,
    ArLsConfig,
    ArLsPredictor,
    ArPredictor,
    ArShortConfig,
    LsArConfig,
    LsArReference,
)
from wave_predictor.base import Predictor, PredictorError
from wave_predictor.fft_kalman import FftKalmanConfig, FftKalmanPredictor
from wave_predictor.fusion import FusedPredictor
from wave_predictor.mix import SkillMix
from wave_predictor.persistence import PersistenceConfig, PersistencePredictor
from wave_predictor.shrink import with_shrink
from wavecomp_common.config import ConfigError, flatten, from_mapping, param, validate
from wavecomp_common.pose_bounds import PoseBounds

#: Paths longer than this are refused at configuration (the controller rejects > 100 000 poses).
MAX_PATH_POSES = 100_000


@dataclasses.dataclass(frozen=True)
class PredictorSettings(PoseBounds):
    """Settings common to every predictor node: ``ExperimentConfig.predictor`` (wave_bringup's
    PredictorSection) inherits them, so each has one declaration and one default (issue 17)."""

    horizon_s: float = param(1.0, 0.05, 30.0, 's', 'forecast horizon of the published Path')
    path_dt_s: float = param(
        0.05,
        0.001,
        1.0,
        's',
        'time step between the Path poses (linear interpolation between them)',
    )
    gap_reset_s: float = param(
        0.5, 0.01, 60.0, 's', 'input gap after which the predictor re-initialises'
    )
    coast_limit_s: float = param(
        1.0,
        0.0,
        60.0,
        's',
        'on invalid input, forecast open-loop from the model this long, then publish empty '
        'Paths (the controller holds)',
    )
    fusion_alpha: float = param(
        0.3,
        0.01,
        1.0,
        '',
        'forecast fusion: weight of the newest forecast of each future instant '
        '(1 = off; wave_predictor.fusion)',
    )

    def __post_init__(self) -> None:
        validate(self)
        if self.n_poses > MAX_PATH_POSES:
            msg = (
                f'horizon_s / path_dt_s = {self.horizon_s} / {self.path_dt_s} gives '
                f'{self.n_poses} poses; at most {MAX_PATH_POSES} allowed'
            )
            raise ConfigError(msg)

    @property
    def n_poses(self) -> int:
        """Poses per Path: round(horizon_s / path_dt_s) + 1."""
        return int(round(self.horizon_s / self.path_dt_s)) + 1


@dataclasses.dataclass(frozen=True)
class PredictorNodeConfig(PredictorSettings):
    """Parameters of a predictor node: the shared settings plus what only the node has."""

    sample_dt_s: float = param(
        0.02, 0.0001, 10.0, 's', 'nominal input period (sizes buffers and Kalman gains)'
    )
    diagnostics_period_s: float = param(
        1.0, 0.05, 60.0, 's', 'node-clock (sim-time) period of /diagnostics'
    )


class PredictorSpec(NamedTuple):
    """A registered predictor: config class, factory ``(sample_dt_s, config, **extra)``, summary."""

    config_cls: type
    factory: Callable[..., Predictor]
    summary: str
    node: bool  # has a ROS node executable
    origin: str = 'built-in'  # or the plugin's 'distribution version (entry point value)'
    #: extra parameter groups of its node: factory keyword → (ROS parameter prefix, config
    #: dataclass), filled by the graph from the experiment section named like the prefix (else
    #: from ``run``) by field name; a callable, so a simulator-side class is imported on use only
    sections: Callable[[], dict[str, tuple[str, type]]] | None = None
    #: its node also subscribes /deck/pose_true and feeds ``observe_truth`` (simulation only)
    observes_truth: bool = False
    #: said first in its node's log and /diagnostics message ('' for an ordinary predictor)
    label: str = ''
    #: offline evaluation (predict-eval, bench): it reads the record's deck model (``model=``,
    #: ``channels=``, no input delay), so only synthetic records can score it
    needs_model: bool = False
    #: offline evaluation: fitted on the warm-up part of the record (``training=``)
    needs_training: bool = False
    #: keyword arguments the factory takes besides the config's fields (``make_predictor``)
    extra_kwargs: tuple[str, ...] = ()


#: entry-point group of predictor plugins (``[project.entry-points."wavecomp.predictors"]``)
ENTRY_POINT_GROUP = 'wavecomp.predictors'


class PluginError(ConfigError):
    """A predictor plugin that cannot be used: it does not import, or is not a Predictor class."""


@dataclasses.dataclass(frozen=True)
class NoConfig:
    """Config of a plugin that declares no ``config_cls``: no parameters of its own."""

    def __post_init__(self) -> None:
        validate(self)


def _refusal(ep: importlib.metadata.EntryPoint) -> str | None:
    """Why entry point ``ep`` of the group cannot name a predictor, or None if it can."""
    if ep.name in PREDICTORS:
        return f'entry point {ep.value!r} is refused: {ep.name!r} is a built-in name'
    if not ep.name.isidentifier() or keyword.iskeyword(ep.name):
        return (
            f'entry point {ep.value!r} is refused: {ep.name!r} is not a Python identifier '
            '(it names the config section predictor.<name>)'
        )
    return None


@functools.cache
def plugin_entry_points() -> dict[str, importlib.metadata.EntryPoint]:
    """Installed predictor plugins by name (nothing imported). A name that is a built-in's, or
    not a Python identifier (it names a config section), is left out: :func:`plugin_problems`."""
    out = {}
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        if _refusal(ep) is None:
            out.setdefault(ep.name, ep)
    return out


def plugin_problems() -> dict[str, str]:
    """Installed entry points of the group that cannot be predictors, name → why (for listings)."""
    eps = importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)
    return {ep.name: why for ep in eps if (why := _refusal(ep)) is not None}


def _dist(ep: importlib.metadata.EntryPoint) -> str:
    """'name version' of the distribution that declares ``ep``."""
    dist = getattr(ep, 'dist', None)
    return f'{dist.name} {dist.version}' if dist is not None else 'unknown distribution'


def _check_config_cls(where: str, cfg_cls: Any) -> None:
    """A plugin's config class must be a dataclass whose defaults are valid."""
    if not (inspect.isclass(cfg_cls) and dataclasses.is_dataclass(cfg_cls)):
        msg = f'{where}: config_cls must be a dataclass (fields made with param()), got {cfg_cls!r}'
        raise PluginError(msg)
    try:
        cfg_cls()
    except Exception as exc:  # noqa: BLE001 - its defaults must be valid
        msg = f'{where}: config_cls() with its defaults fails: {type(exc).__name__}: {exc}'
        raise PluginError(msg) from exc


@functools.cache
def load_plugin(name: str) -> PredictorSpec:
    """Import plugin ``name`` and check it; :class:`PluginError` naming the entry point if it
    does not import or is neither a Predictor subclass (with a valid ``config_cls``) nor a ready
    :class:`PredictorSpec` (for a predictor whose factory takes more than ``(dt, config)``, whose
    node mirrors other parameter groups or observes the truth: wave_sim's oracle)."""
    ep = plugin_entry_points().get(name)
    if ep is None:
        msg = f'no predictor plugin {name!r} is installed (entry point group {ENTRY_POINT_GROUP})'
        raise PluginError(msg)
    where = f'predictor plugin {name!r} (entry point {ep.value!r} of {_dist(ep)})'
    origin = f'plugin: {_dist(ep)} ({ep.value})'
    try:
        obj = ep.load()
    except Exception as exc:  # noqa: BLE001 - any import failure of foreign code is reported
        msg = f'{where} does not import: {type(exc).__name__}: {exc}'
        raise PluginError(msg) from exc
    if isinstance(obj, PredictorSpec):
        _check_config_cls(where, obj.config_cls)
        if not callable(obj.factory) or (obj.sections is not None and not callable(obj.sections)):
            msg = f'{where}: a PredictorSpec needs a callable factory (and sections, if given)'
            raise PluginError(msg)
        return obj._replace(origin=origin)
    if not (inspect.isclass(obj) and issubclass(obj, Predictor)) or inspect.isabstract(obj):
        msg = (
            f'{where} is {obj!r}, not a concrete subclass of wave_predictor.base.Predictor '
            '(nor a wave_predictor.registry.PredictorSpec)'
        )
        raise PluginError(msg)
    cfg_cls = getattr(obj, 'config_cls', None)
    if cfg_cls is not None:
        _check_config_cls(where, cfg_cls)

    def factory(dt: float, cfg: Any) -> Predictor:
        p = obj(dt) if cfg_cls is None else obj(dt, cfg)
        if not getattr(p, 'name', ''):
            p.name = name
        return p

    summary = (inspect.getdoc(obj) or '').strip().splitlines()
    return PredictorSpec(
        cfg_cls or NoConfig,
        factory,
        summary[0] if summary else '(no docstring)',
        True,
        origin,
    )


def predictor_spec(name: str) -> PredictorSpec:
    """The spec of a built-in or installed predictor; ConfigError naming the known ones."""
    spec = PREDICTORS.get(name)
    if spec is not None:
        return spec
    if name in plugin_entry_points():
        return load_plugin(name)
    msg = f'unknown predictor {name!r}; known: {", ".join(predictor_names(node_only=False))}'
    raise ConfigError(msg)


def predictor_names(node_only: bool = True) -> tuple[str, ...]:
    """Built-in (with a node, unless ``node_only`` is False) and installed plugin names."""
    builtin = [k for k, v in PREDICTORS.items() if v.node or not node_only]
    return (*builtin, *sorted(plugin_entry_points()))


def _ar_short(dt: float, cfg: ArShortConfig) -> Predictor:
    """The order_s AR, or its skill-weighted mixture with the mix_orders_s ARs (wave_predictor.mix)."""
    main = ArPredictor(dt, cfg, name='ar_short')
    if not cfg.mix_orders_s:
        return with_shrink(main, cfg)
    others = [
        ArPredictor(dt, dataclasses.replace(cfg, order_s=o, order=0), name=f'ar_short[{o:g} s]')
        for o in cfg.mix_orders_s
    ]
    try:
        mix = SkillMix([main, *others], cfg.skill_horizon_s, cfg.skill_memory_s, name='ar_short')
        return with_shrink(mix, cfg)
    except PredictorError as e:  # a setting that does not fit the sample rate: the user's to fix
        raise ConfigError(str(e)) from e


def _ls_ar(dt: float, cfg: ArConfig, training: Any = None) -> Predictor:
    if training is None:
        raise ConfigError('ls_ar_ref needs training=<(n, m) array> (offline evaluation only)')
    return with_shrink(LsArReference(dt, training, cfg), cfg)


PREDICTORS: dict[str, PredictorSpec] = {
    'fft_kalman': PredictorSpec(
        FftKalmanConfig,
        lambda dt, cfg: with_shrink(FftKalmanPredictor(dt, cfg), cfg),
        "adaptive FFT + Kalman harmonic predictor (the paper's, Eq. 10-25)",
        True,
    ),
    'ar': PredictorSpec(
        ArConfig,
        lambda dt, cfg: with_shrink(ArPredictor(dt, cfg), cfg),
        'recursive least-squares AR(p) with forgetting, iterated multi-step',
        True,
    ),
    'ar_short': PredictorSpec(
        ArShortConfig,
        _ar_short,
        'RLS ARs (10 s and 4 s) on a 10 Hz grid mixed by their skill at the lead time '
        '(the graph default)',
        True,
    ),
    'ar_ls': PredictorSpec(
        ArLsConfig,
        lambda dt, cfg: with_shrink(ArLsPredictor(dt, cfg), cfg),
        'exponentially weighted least-squares AR(30 s) on the input grid (up to 20 Hz), '
        'iterated multi-step',
        True,
    ),
    'persistence': PredictorSpec(
        PersistenceConfig,
        lambda dt, cfg: PersistencePredictor(dt, cfg),
        'no prediction: the newest sample',
        True,
    ),
    'ls_ar_ref': PredictorSpec(
        LsArConfig,
        _ls_ar,
        'reference: batch least-squares AR(30 s) fitted on a training record, frozen',
        False,
        needs_training=True,
        extra_kwargs=('training',),
    ),
}


def make_predictor(name: str, sample_dt_s: float, config: Any = None, **cfg: Any) -> Predictor:
    """Build a registered predictor.

    Args:
        name: 'fft_kalman', 'ar', 'ar_short', 'persistence', 'ls_ar_ref' or an installed
            plugin's name, e.g. wave_sim's 'oracle' (:func:`predictor_spec`).
        sample_dt_s: nominal input period [s].
        config: a ready config dataclass of the predictor (else defaults).
        **cfg: config field overrides (e.g. ``window_s=120``), plus the keywords its spec names
            in ``extra_kwargs``: for 'ls_ar_ref' ``training=(n, m) array``; for the oracle
            ``model=``, ``channels=``, ``platform=``, ... (wave_sim.oracle.make_oracle).

    Raises:
        ConfigError: unknown name, unknown field or out-of-range value.
    """
    spec = predictor_spec(name)
    extra = {k: cfg.pop(k) for k in list(cfg) if k in spec.extra_kwargs}
    if config is None:
        config = from_mapping(spec.config_cls, cfg, name)
    else:
        if not isinstance(config, spec.config_cls):
            msg = f'{name}: config must be {spec.config_cls.__name__}, got {type(config).__name__}'
            raise ConfigError(msg)
        if cfg:
            config = dataclasses.replace(config, **cfg)
    return spec.factory(float(sample_dt_s), config, **extra)


def node_predictor(
    name: str, settings: PredictorNodeConfig, config: Any, **extra: Any
) -> tuple[Predictor, Any]:
    """The predictor a node runs, and the config it runs with (pure: the node and chain-eval).

    ``config`` is the predictor's own section; an AR's forecast matrix is widened to cover the
    Path's ``horizon_s``; the predictor is built by :func:`make_predictor` (``extra`` as there) and
    wrapped in forecast fusion when ``settings.fusion_alpha`` < 1.
    """
    if isinstance(config, ArConfig) and config.max_horizon_s < settings.horizon_s:
        config = dataclasses.replace(config, max_horizon_s=settings.horizon_s)
    p = make_predictor(name, settings.sample_dt_s, config=config, **extra)
    if settings.fusion_alpha < 1.0:
        p = FusedPredictor(p, settings.fusion_alpha, settings.horizon_s)
    return p, config


def node_parameters(name: str) -> dict[str, Any]:
    """Flat default ROS parameters of a predictor node (``{'horizon_s': 1.0, 'window_s': 60.0, ...}``).

    Node config + the predictor's config (unprefixed) + its spec's extra parameter groups under
    their prefixes (wave_sim's oracle: what it mirrors of the simulator under the simulator's own
    names, ``sea.*``, ``ship.*``, ``wave_platform.*``, ...). Pure (no rclpy): for params files and
    the orchestrator.
    """
    spec = predictor_spec(name)
    if not spec.node:
        msg = f'predictor {name!r} has no node (offline evaluation only)'
        raise ConfigError(msg)
    out = flatten(PredictorNodeConfig())
    out.update(flatten(spec.config_cls()))
    for prefix, cls in (spec.sections() if spec.sections else {}).values():
        out.update(flatten(cls(), prefix))
    return out
