"""Experiment configuration: one YAML file per experiment, validated before any process starts.

The file has one section per component; each section is the frozen config dataclass of the
package that owns it, so a key means the same thing in the YAML, in the node's ROS parameters and
in the pure module (one source of truth for defaults, ranges and units). Defaults live in
``wave_bringup/config/default.yaml``; a user's file overrides them key by key. Any unknown key,
wrong type or out-of-range value is a :class:`~wavecomp_common.config.ConfigError` naming the
key path, the value and the allowed range.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import re
import shlex
import shutil
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from hinf_filter.design import HinfConfig
from hinf_filter.node_config import HinfNodeConfig
from stewart_controller.compensation import ControllerConfig
from stewart_controller.geometry import StewartGeometry
from wave_bringup.landing import LandingLimits
from wave_predictor.ar import ArConfig, ArLsConfig, ArShortConfig
from wave_predictor.fft_kalman import FftKalmanConfig
from wave_predictor.persistence import PersistenceConfig
from wave_predictor.registry import (
    PluginError,
    PredictorSettings,
    load_plugin,
    plugin_entry_points,
)
from wave_sim.actuator import ActuatorConfig
from wave_sim.faults import FaultConfig
from wave_sim.run_config import SimRunConfig
from wave_sim.sea import SeaConfig, SeaError
from wave_sim.sensor import SensorConfig
from wave_sim.ship import DeckMotionModel, ShipConfig, ShipError
from wave_sim.wave_platform import WavePlatformLimits
from wave_sim.world import WorldConfig
from wavecomp_common.config import (
    ConfigError,
    annotated_yaml,
    from_mapping,
    param,
    section,
    to_mapping,
    validate,
)
from wavecomp_common.spin import EXECUTORS

BUILTIN_PREDICTORS = ('ar_short', 'fft_kalman', 'ar', 'ar_ls', 'persistence')
#: ``run.predictor`` of a run whose predictor process is ``run.predictor_command`` (any language)
EXTERNAL_PREDICTOR = 'external'
#: what ``run.predictor`` may name: the built-ins, the installed predictor plugins, 'external'
PREDICTOR_NAMES = (*BUILTIN_PREDICTORS, *sorted(plugin_entry_points()), EXTERNAL_PREDICTOR)
#: installed plugins that cannot be used, name → why (a run that names one stops with exit 2)
PLUGIN_ERRORS: dict[str, str] = {}


class ExperimentError(ConfigError):
    """The experiment configuration is invalid."""


@dataclass(frozen=True)
class RunConfig(SimRunConfig):
    """How the run is executed and scored: the simulator's run settings (wave_sim.run_config,
    passed on as ``sim.<key>``) plus the orchestrator's own."""

    warmup_s: float = param(20.0, 0.0, 3600.0, 's', 'convergence time excluded from the metrics')
    qos_reliability: str = param(
        'reliable',
        choices=('reliable', 'best_effort'),
        doc='QoS reliability of every data topic (the recorder adapts to it)',
    )
    predictor: str = param(
        'ar_short',
        choices=PREDICTOR_NAMES,
        doc="predictor to run (built-in or plugin: `wavecomp predictors`; 'external': "
        'run.predictor_command)',
    )
    predictor_command: str = param(
        '',
        doc="with run.predictor 'external': the command line (shell words) of the graph's "
        'predictor process, in any language; started like a built-in one (same params file, '
        'environment and domain) with --ros-args --params-file FILE -r __node:=wave_predictor '
        'appended (docs/predictor_api.md §6)',
    )
    record: bool = param(True, doc='record every topic to an MCAP bag')
    report: bool = param(True, doc='render the HTML report at the end of the run')
    startup_timeout_s: float = param(60.0, 1.0, 600.0, 's', 'wall time for the graph to come up')
    stop_timeout_s: float = param(
        5.0, 0.1, 60.0, 's', 'wall time per node after SIGINT before escalating'
    )
    restart_dead_nodes: bool = param(
        False,
        doc='restart a dead hinf_filter or predictor instead of stopping the run '
        '(they re-initialise from fresh data); any other dead node stops it',
    )
    max_restarts: int = param(3, 0, 100, '', 'restarts allowed per node with restart_dead_nodes')
    stall_timeout_s: float = param(
        30.0,
        1.0,
        3600.0,
        's',
        'wall time without sim-time progress after which the run ends as stalled (exit 1)',
    )
    heartbeat_timeout_s: float = param(
        10.0,
        1.0,
        3600.0,
        's',
        'wall time without a node\'s /diagnostics, while sim time advanced by 3 diagnostics '
        'periods, after which the node is named as not answering and the run ends (exit 1)',
    )
    max_miss_fraction: float = param(
        0.05,
        0.0,
        1.0,
        '',
        'deadline misses per tick above which a finished run is failed (exit 4); fault '
        'experiments that expect misses raise it',
    )
    discovery_range: str = param(
        'LOCALHOST',
        choices=('LOCALHOST', 'SUBNET', 'OFF', 'SYSTEM_DEFAULT'),
        doc='ROS_AUTOMATIC_DISCOVERY_RANGE of every process of the run, set explicitly (the '
        "shell's value is ignored and said); wider than LOCALHOST exposes the run to the network",
    )
    check_publishers: bool = param(
        True,
        doc='end the run (exit 1) when a contract topic has a publisher other than the node '
        'started in that role (a rogue or stray process on the run\'s domain)',
    )
    executor: str = param(
        'events',
        choices=EXECUTORS,
        doc="rclpy executor of every node process: 'events' (rclpy.experimental.EventsExecutor: "
        "about half the CPU per tick, the same bag data) or 'single' (SingleThreadedExecutor)",
    )

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class FilterSection(HinfNodeConfig):
    """H-infinity filter: the node's own switches (hinf_filter.node_config, passed on
    unprefixed), the design (passed on as ``design.<key>``), and what only the orchestrator uses.

    Issue 13: the default is the paper's chain, filter in (bypass false): the 'lines' design
    (broad wave model at the measured omega0, notches at the interference lines, DC passed) is
    within ~1 % of a pure ~20 ms delay over the wave band, and that delay is in the controller's
    lead time. bypass true (forward the measurement unfiltered) stays as an ablation.
    """

    omega0_from_sea: bool = param(
        False,
        doc="start design.omega0_rad_s at the simulator's own deck-spectrum peak "
        "(oracle knowledge; default: the configured omega0, then design.adaptive_omega0 "
        "re-identifies it from the measurement)",
    )
    design: HinfConfig = section(HinfConfig)


@dataclass(frozen=True)
class PredictorSection(PredictorSettings):
    """Predictor: the settings every predictor node shares (wave_predictor.registry, passed on
    unprefixed), plus each predictor's own section (the chosen one passed on unprefixed)."""

    fft_kalman: FftKalmanConfig = section(FftKalmanConfig)
    ar: ArConfig = section(ArConfig)
    ar_short: ArShortConfig = section(ArShortConfig)
    ar_ls: ArLsConfig = section(ArLsConfig)
    persistence: PersistenceConfig = section(PersistenceConfig)


def _with_plugin_sections(base: type) -> type:
    """``base`` plus a section ``predictor.<name>`` per installed plugin that imports, holding
    its ``config_cls`` (so its fields are YAML keys, ``--set predictor.<name>.<field>=`` keys and
    its node's ROS parameters, validated like every other); the others go to PLUGIN_ERRORS."""
    extra = []
    for name in sorted(plugin_entry_points()):
        try:
            cls = load_plugin(name).config_cls
        except PluginError as exc:
            PLUGIN_ERRORS[name] = str(exc)
            continue
        extra.append((name, cls, section(cls)))
    if not extra:
        return base
    return dataclasses.make_dataclass(
        base.__name__,
        extra,
        bases=(base,),
        frozen=True,
        namespace={'__doc__': base.__doc__, '__module__': __name__},
    )


PredictorSection = _with_plugin_sections(PredictorSection)  # type: ignore[misc]


@dataclass(frozen=True)
class ExperimentConfig:
    """The whole experiment: one section per component."""

    run: RunConfig = section(RunConfig)
    sea: SeaConfig = section(SeaConfig)
    ship: ShipConfig = section(ShipConfig)
    wave_platform: WavePlatformLimits = section(WavePlatformLimits)
    sensor: SensorConfig = section(SensorConfig)
    actuator: ActuatorConfig = section(ActuatorConfig)
    world: WorldConfig = section(WorldConfig)
    geometry: StewartGeometry = section(StewartGeometry)
    filter: FilterSection = section(FilterSection)
    predictor: PredictorSection = section(PredictorSection)
    controller: ControllerConfig = section(ControllerConfig)
    landing: LandingLimits = section(LandingLimits)
    faults: FaultConfig = section(FaultConfig)


def default_config_path() -> Path:
    """``<share>/wave_bringup/config/default.yaml`` (installed) or the source-tree copy."""
    try:
        from ament_index_python.packages import (
            get_package_share_directory,  # lazy: optional (ament installs only)
        )

        p = Path(get_package_share_directory('wave_bringup')) / 'config' / 'default.yaml'
        if p.exists():
            return p
    except Exception:  # noqa: BLE001 - not installed through ament (editable/dev install)
        pass
    return Path(__file__).resolve().parents[1] / 'config' / 'default.yaml'


def _merge(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


#: a config file larger than this is refused unread (a device or a wrong file, not a config)
MAX_CONFIG_BYTES = 1 << 20
#: integers longer than this are refused while parsing (no parameter needs more; Python itself
#: refuses to parse more than 4300 digits)
MAX_INT_DIGITS = 100

# YAML 1.2 floats: PyYAML's YAML 1.1 resolver needs a '.' and a signed exponent, so it reads
# '1e3', '1.5e3' and '-2E4' as strings.
_FLOAT_12 = re.compile(
    r"""^(?:[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+
    |[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?)$""",
    re.X,
)


#: nesting deeper than this is refused (the deepest config key is 4 levels down)
MAX_YAML_DEPTH = 32


class ConfigLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` for configs: YAML 1.2 floats, no duplicate keys, bounded integers, no
    aliases (a few hundred bytes of nested aliases expand to gigabytes: the "billion laughs") and
    bounded nesting (deep nesting exhausts the recursion of the constructor)."""

    _depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            msg = f'alias *{event.anchor}: aliases (and anchors) are not allowed in a config'
            raise yaml.composer.ComposerError(None, None, msg, event.start_mark)
        self._depth += 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                mark = self.peek_event().start_mark
                msg = f'nested more than {MAX_YAML_DEPTH} levels deep; not a config'
                raise yaml.composer.ComposerError(None, None, msg, mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: dict[Any, int] = {}
        for key_node, _value in node.value:
            if key_node.tag == 'tag:yaml.org,2002:merge':
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                first = seen.get(key)
            except TypeError:  # an unhashable key: SafeLoader reports it
                continue
            if first is not None:
                msg = f'duplicate key {key!r} (first on line {first})'
                raise yaml.constructor.ConstructorError(None, None, msg, key_node.start_mark)
            seen[key] = key_node.start_mark.line + 1
        return super().construct_mapping(node, deep=deep)

    def construct_yaml_int(self, node: yaml.ScalarNode) -> int:
        text = str(self.construct_scalar(node))
        digits = len(text.replace('_', '').lstrip('+-'))
        if digits > MAX_INT_DIGITS:
            msg = f'an integer of {digits} digits (at most {MAX_INT_DIGITS})'
            raise yaml.constructor.ConstructorError(None, None, msg, node.start_mark)
        return super().construct_yaml_int(node)


ConfigLoader.add_implicit_resolver('tag:yaml.org,2002:float', _FLOAT_12, list('-+0123456789.'))
# YAML 1.2 booleans: only true / false. YAML 1.1 also reads yes, no, on, off as booleans, so
# run.discovery_range=OFF (a ROS value) arrived as False.
ConfigLoader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers if tag != 'tag:yaml.org,2002:bool']
    for first, resolvers in ConfigLoader.yaml_implicit_resolvers.items()
}
ConfigLoader.add_implicit_resolver(
    'tag:yaml.org,2002:bool', re.compile(r'^(?:true|True|TRUE|false|False|FALSE)$'), list('tTfF')
)
ConfigLoader.add_constructor('tag:yaml.org,2002:int', ConfigLoader.construct_yaml_int)


def yaml_problem(exc: yaml.YAMLError) -> str:
    """One line for a YAML error: what is wrong and where (line and column, 1-based).

    ``'not valid YAML: ...'`` for a syntax error; a refused value (duplicate key, overlong
    integer, unsafe tag) is named as it is.
    """
    lead = '' if isinstance(exc, yaml.constructor.ConstructorError) else 'not valid YAML: '
    if isinstance(exc, yaml.MarkedYAMLError):
        what = exc.problem or exc.context or type(exc).__name__
        mark = exc.problem_mark or exc.context_mark
        where = f' (line {mark.line + 1}, column {mark.column + 1})' if mark else ''
        return f'{lead}{what}{where}'
    return lead + (' '.join(str(exc).split()) or type(exc).__name__)


def parse_yaml(text: str) -> Any:
    """YAML text -> Python data with :class:`ConfigLoader` (raises ``yaml.YAMLError``)."""
    return yaml.load(text, Loader=ConfigLoader)  # a SafeLoader subclass


def _read_yaml(path: Path) -> dict[str, Any]:
    try:
        with path.open('rb') as f:
            raw = f.read(MAX_CONFIG_BYTES + 1)
    except FileNotFoundError:
        raise ExperimentError(f'config file not found: {path}') from None
    except IsADirectoryError:
        raise ExperimentError(f'{path}: is a directory, not a config file') from None
    except OSError as exc:
        raise ExperimentError(f'{path}: cannot read ({exc.strerror or exc})') from None
    if len(raw) > MAX_CONFIG_BYTES:
        msg = f'{path}: larger than {MAX_CONFIG_BYTES >> 20} MiB; not a config file'
        raise ExperimentError(msg)
    try:
        text = raw.decode('utf-8')
    except UnicodeDecodeError as exc:
        msg = f'{path}: not a text file (invalid UTF-8 at byte {exc.start}); expected YAML'
        raise ExperimentError(msg) from None
    try:
        data = parse_yaml(text) or {}
    except yaml.YAMLError as exc:
        raise ExperimentError(f'{path}: {yaml_problem(exc)}') from None
    if not isinstance(data, dict):
        raise ExperimentError(f'{path}: the top level must be a mapping of sections')
    return data


def load_config(
    path: str | Path | None = None, overrides: Mapping[str, Any] | None = None
) -> ExperimentConfig:
    """Defaults ← the user's YAML file ← ``overrides`` (nested mapping, e.g. from CLI flags)."""
    data = _read_yaml(default_config_path())
    if path is not None:
        data = _merge(data, _read_yaml(Path(path)))
    if overrides:
        data = _merge(data, overrides)
    return build_config(data)


def predictor_command(run: RunConfig) -> list[str]:
    """``run.predictor_command`` as argv (shell words), [] when not set."""
    return shlex.split(run.predictor_command) if run.predictor_command.strip() else []


def _check_predictor_command(run: RunConfig) -> None:
    """'external' and run.predictor_command go together; the command must parse and exist."""
    external = run.predictor == EXTERNAL_PREDICTOR
    try:
        argv = predictor_command(run)
    except ValueError as exc:
        msg = f'run.predictor_command: {run.predictor_command!r} is not a command line: {exc}'
        raise ExperimentError(msg) from None
    if external and not argv:
        msg = "run.predictor 'external' needs run.predictor_command (the predictor's command line)"
        raise ExperimentError(msg)
    if argv and not external:
        msg = (
            f"run.predictor_command is set, so run.predictor must be 'external' (got "
            f'{run.predictor!r}); wavecomp run --predictor-command sets both'
        )
        raise ExperimentError(msg)
    if argv and shutil.which(argv[0]) is None:
        msg = f'run.predictor_command: {argv[0]!r} is not an executable found on PATH or by path'
        raise ExperimentError(msg)


def build_config(data: Mapping[str, Any], check_record: bool = True) -> ExperimentConfig:
    """Validate a nested mapping into an :class:`ExperimentConfig` (cross-section checks too).

    ``check_record``: check that a measured record (``sea.record_csv``) covers the run, reading
    it; off for a past run's config (its report or replay must not need the record any more).
    """
    cfg = from_mapping(ExperimentConfig, data)
    if cfg.run.predictor in PLUGIN_ERRORS:
        raise PluginError(f'run.predictor: {PLUGIN_ERRORS[cfg.run.predictor]}')
    _check_predictor_command(cfg.run)
    dt = 1.0 / cfg.run.control_rate_hz
    sub = cfg.world.physics_hz * dt
    if abs(sub - round(sub)) > 1e-9:
        msg = (
            f'world.physics_hz ({cfg.world.physics_hz}) must be an integer multiple of '
            f'run.control_rate_hz ({cfg.run.control_rate_hz})'
        )
        raise ExperimentError(msg)
    if cfg.predictor.horizon_s < cfg.actuator.delay_s + cfg.actuator.lag_s + cfg.sensor.delay_s:
        msg = (
            f'predictor.horizon_s ({cfg.predictor.horizon_s}) is shorter than the lead time the '
            f'controller needs (actuator delay + lag + sensor delay = '
            f'{cfg.actuator.delay_s + cfg.actuator.lag_s + cfg.sensor.delay_s:.3f} s)'
        )
        raise ExperimentError(msg)
    if cfg.run.warmup_s >= cfg.run.duration_s:
        msg = f'run.warmup_s ({cfg.run.warmup_s}) must be shorter than run.duration_s ({cfg.run.duration_s})'
        raise ExperimentError(msg)
    if cfg.sea.record_csv and check_record:
        _check_record_span(cfg)
    return cfg


def _check_record_span(cfg: ExperimentConfig) -> None:
    """A run on a measured record must end inside it (past its end the deck would stand still)."""
    try:
        span = DeckMotionModel(cfg.sea, cfg.ship, cfg.run.seed).duration_s
    except (SeaError, ShipError) as exc:
        raise ExperimentError(f'sea.{exc}') from None
    assert span is not None
    # the predictor's horizon reads ahead of the run's end (the oracle reads the record there)
    need = cfg.run.duration_s + cfg.predictor.horizon_s
    if need > span:
        froude = ' (Froude-scaled)' if cfg.sea.record_froude else ''
        msg = (
            f'run.duration_s: {cfg.run.duration_s:g} s plus the {cfg.predictor.horizon_s:g} s '
            f'forecast horizon runs past the end of sea.record_csv: from sea.record_start_s '
            f'{cfg.sea.record_start_s:g} s the record covers {span:.1f} s of sim time{froude}; '
            f'allowed run.duration_s (0, {max(span - cfg.predictor.horizon_s, 0.0):.1f}] s, or '
            f'an earlier sea.record_start_s'
        )
        raise ExperimentError(msg)


def config_dict(cfg: ExperimentConfig) -> dict[str, Any]:
    """Plain nested dict of the resolved config (for the run directory and the bag)."""
    return to_mapping(cfg)


def config_hash(cfg: ExperimentConfig) -> str:
    """sha256 of the canonical JSON of the resolved config (first 16 hex digits)."""
    blob = json.dumps(config_dict(cfg), sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


DEFAULTS_HEADER = """wavecomp experiment defaults: every key, its default, unit and allowed range.
Generated by `wavecomp config --annotated` from the config dataclasses (a test keeps it in sync).
Copy the sections you change into your own experiment file and run: wavecomp run --config FILE"""


def defaults_yaml() -> str:
    """The text of ``config/default.yaml``: every key with its default and allowed range."""
    return annotated_yaml(ExperimentConfig(), DEFAULTS_HEADER)
