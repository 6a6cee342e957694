"""The node graph of one run: which nodes, with which parameters, in which order.

:func:`node_specs` is the single mapping from an :class:`ExperimentConfig` to per-node ROS
parameters. The orchestrator writes them to params files for one OS process per node; the
in-process :class:`InProcessGraph` passes the same values as ``parameter_overrides`` to node
objects sharing one ``Context`` and executor (tests, ``wavecomp bench --in-process``).
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hinf_filter.design import filter_delay_s, pass_band_max_hz
from hinf_filter.node_config import HinfNodeConfig
from wave_bringup.config import ExperimentConfig, config_hash, predictor_command
from wave_predictor.registry import PredictorSettings, predictor_spec
from wave_sim import actuator, sensor
from wave_sim.faults import fault_times
from wave_sim.run_config import SimRunConfig
from wave_sim.ship import DeckMotionModel
from wavecomp_common.config import flatten, flatten_fields
from wavecomp_common.spin import spin_until

#: the module that runs a node with transport faults on one output (wave_bringup.fault_wrap)
FAULT_WRAP_MODULE = 'wave_bringup.fault_wrap'
#: every predictor runs from one module; ``--predictor NAME`` picks it (same node name, same topics).
PREDICTOR_MODULE = 'wave_predictor'
#: the simulator's measurement: tick 0 waits until its required readers have matched (start_readers)
MEASURED = '/deck/pose_measured'
#: the live view node (wave_bringup.live_node), started with ``--live``
LIVE_ROLE = 'live_view'


@dataclass(frozen=True)
class LiveView:
    """``wavecomp run --live [PORT] [--live-host HOST]``: where the live view listens.

    Not part of the experiment (a run is the same with or without it: same config hash, same bag
    data), so it is an orchestrator option rather than a config section. Port 0: any free port;
    the node writes the one it got to ``<run_dir>/live.json``.
    """

    host: str = '127.0.0.1'
    port: int = 8765

    def __post_init__(self) -> None:
        if not 0 <= self.port <= 65535:
            msg = f'--live PORT: expected a port in [0, 65535] (0: any free port), got {self.port}'
            raise ValueError(msg)
        if not self.host.strip():
            raise ValueError('--live-host: expected an address to listen on, e.g. 127.0.0.1')

    @property
    def exposed(self) -> bool:
        """True if other machines can connect (not a loopback address)."""
        return not (self.host == 'localhost' or self.host.startswith('127.') or self.host == '::1')

    @classmethod
    def from_args(cls, port: int | None, host: str | None) -> LiveView | None:
        """``--live [PORT]`` and ``--live-host HOST`` (either one asks for the live view), or
        None; ValueError naming the bad option."""
        if port is None and host is None:
            return None
        return cls(host=cls.host if host is None else host, port=cls.port if port is None else port)

    def warning(self) -> str:
        """What to say when listening beyond this machine ('' on loopback)."""
        if not self.exposed:
            return ''
        where = (
            'on every address of this machine: connect with its name or address'
            if self.host in ('0.0.0.0', '::')
            else f'on {self.host}'
        )
        return (
            f'warning: the live view listens {where}; anyone who can reach it can watch the run '
            '(the Foxglove WebSocket has no authentication)'
        )


def live_flag_argv(argv: list[str], default_port: int = 8765) -> list[str]:
    """``--live`` without a port before a positional argument (``replay --live BAG``) made
    ``--live=<default>``, so argparse does not take the positional for the port."""
    out = list(argv)
    for i, arg in enumerate(out):
        if arg == '--live' and (i + 1 == len(out) or not out[i + 1].lstrip('-').isdigit()):
            out[i] = f'--live={default_port}'
    return out


def live_spec(cfg: ExperimentConfig, live: LiveView, run_dir: Path | None) -> NodeSpec:
    """The live view node of a run: where to listen, and the geometry its scene is drawn with."""
    params: dict[str, Any] = {
        'host': live.host,
        'port': live.port,
        'port_file': str(run_dir / 'live.json') if run_dir else '',
        **flatten(cfg.geometry, 'geometry.'),
    }
    return NodeSpec(
        LIVE_ROLE, LIVE_ROLE, 'wave_bringup.live_node', 'main', params, use_sim_time=False
    )


@dataclass(frozen=True)
class NodeSpec:
    """One node of the graph."""

    role: str  # recorder, wave_sim, hinf_filter, predictor, stewart_controller
    node_name: str  # ROS node name
    module: str  # python module run as ``python -m module``
    entry: str  # function in ``module`` called as main (for -c launch)
    params: dict[str, Any] = field(default_factory=dict)
    use_sim_time: bool = True
    args: tuple[str, ...] = ()  # command-line arguments before --ros-args
    #: a command run instead of ``python -m module args`` (an external predictor,
    #: run.predictor_command); --ros-args, the params file and ``-r __node:=node_name`` follow it
    command: tuple[str, ...] = ()


def dominant_omega0(cfg: ExperimentConfig) -> float:
    """ω0 [rad/s] of the run's deck heave (peak of the response spectrum), for the H∞ design."""
    if cfg.run.scenario == 'step':
        return cfg.filter.design.omega0_rad_s
    model = DeckMotionModel(cfg.sea, cfg.ship, cfg.run.seed)
    return 2.0 * math.pi * float(model.dominant_frequency_hz)


def filter_design(cfg: ExperimentConfig) -> Any:
    """The HinfConfig the filter node runs with (ω0 from the sea unless told otherwise)."""
    d = cfg.filter.design
    changes: dict[str, Any] = {'sample_dt_s': 1.0 / cfg.run.control_rate_hz}
    if cfg.filter.omega0_from_sea:
        changes['omega0_rad_s'] = dominant_omega0(cfg)
    return dataclasses.replace(d, **changes)


def lead_time_parts(cfg: ExperimentConfig) -> dict[str, float]:
    """The controller's lead time τ split by cause [s] (DESIGN.md §5, issue 6, issue 13 item 5).

    Delays are exactly the ones the simulator applies, from the functions its models use: the
    sensor delay as configured (:func:`wave_sim.sensor.applied_delay_s`: interpolated between
    physics-step samples of the true deck), the actuator transport delay in whole physics steps
    (:func:`wave_sim.actuator.applied_delay_s`: 0.15 s at 250 Hz is 38 × 4 ms = 0.152 s; the
    orchestrator states that rounding in the log, ``config.yaml`` and ``metrics.json``).
    """
    physics_dt = 1.0 / cfg.world.physics_hz
    fdelay = 0.0 if cfg.filter.bypass else float(filter_delay_s(filter_design(cfg)))
    return {
        'actuator_delay_s': actuator.applied_delay_s(cfg.actuator.delay_s, physics_dt),
        'actuator_lag_s': cfg.actuator.lag_s,
        'sensor_delay_s': sensor.applied_delay_s(cfg.sensor.delay_s),
        'filter_delay_s': fdelay,
    }


def node_specs(
    cfg: ExperimentConfig,
    run_dir: Path | None = None,
    run_id: str = 'run',
    live: LiveView | None = None,
) -> list[NodeSpec]:
    """Nodes in start order (recorder first, then the live view if asked, the simulator last).
    Stop in reverse order of data flow. The live view changes no other node's parameters."""
    dt = 1.0 / cfg.run.control_rate_hz
    # each node's parameters: its config section's fields (one declaration, issue 17), plus what
    # only the orchestrator knows (the control period, lead-time parts, omega0, start readers)
    sim_params: dict[str, Any] = flatten_fields(cfg.run, SimRunConfig, 'sim.')
    sim_params['sim.start_readers'] = ','.join(sorted(required_subscribers(cfg)[MEASURED]))
    for name in (
        'sea',
        'ship',
        'sensor',
        'actuator',
        'world',
        'geometry',
        'wave_platform',
        'faults',
    ):
        sim_params.update(flatten(getattr(cfg, name), name + '.'))

    filt = flatten_fields(cfg.filter, HinfNodeConfig)
    filt.update(flatten(filter_design(cfg), 'design.'))
    filt_spec = ('hinf_filter.hinf_filter_node', 'main', ())
    # issue 9: transport faults on the filter's output, injected by a wrapper around the node
    if cfg.faults.transport_active:  # (fault_wrap)
        filt_spec = (
            FAULT_WRAP_MODULE,
            'main',
            (
                '--node',
                'hinf_filter.hinf_filter_node:HinfFilterNode',
                '--topic',
                '/deck/pose_filtered',
            ),
        )

        f = cfg.faults
        filt.update(
            {
                'fault.drop_probability': f.drop_probability,
                'fault.delay_s': f.delay_s,
                'fault.start_s': fault_times(f, cfg.run.seed).transport,
                'fault.duration_s': f.transport_duration_s,
                'fault.seed': cfg.run.seed + f.seed,
            }
        )

    pred = {**flatten_fields(cfg.predictor, PredictorSettings), 'sample_dt_s': dt}
    external = predictor_command(cfg.run)
    if not external:  # an external predictor gets the shared settings only
        pred.update(predictor_params(cfg))
        pred.update(band_limits(cfg))
        pred.update(skill_horizon(cfg))

    ctrl_cfg = flatten(cfg.controller, 'controller.')
    ctrl_cfg.update({f'controller.{k}': v for k, v in lead_time_parts(cfg).items()})
    ctrl = {'control_dt_s': dt, **ctrl_cfg, **flatten(cfg.geometry, 'geometry.')}

    # issue 20: the controller's forecast plausibility bounds are node settings (its own default)
    from stewart_controller.stewart_controller_node import (  # lazy: rclpy, kept off --help
        NodeConfig as ControllerNodeConfig,
    )

    ctrl.update(
        {k: getattr(ControllerNodeConfig(), k) for k in ('max_abs_position_m', 'max_abs_angle_rad')}
    )

    qos = {'qos_reliability': cfg.run.qos_reliability}
    for params in (sim_params, filt, pred, ctrl):
        params.update(qos)

    specs = []
    if cfg.run.record:
        rec = {
            'output_dir': str(run_dir) if run_dir else '.',
            'bag_name': run_id,
            'custom_data_json': json.dumps(
                {
                    'config_hash': config_hash(cfg),
                    'predictor': cfg.run.predictor,
                    'seed': str(cfg.run.seed),
                    'sea_state': cfg.sea.preset,
                }
            ),
        }
        specs.append(NodeSpec('recorder', 'recorder', 'wave_bringup.recorder_node', 'main', rec))
    if live is not None:
        specs.append(live_spec(cfg, live, run_dir))
    name = cfg.run.predictor
    specs += [
        NodeSpec(
            'stewart_controller',
            'stewart_controller',
            'stewart_controller.stewart_controller_node',
            'main',
            ctrl,
        ),
        NodeSpec(
            'predictor',
            'wave_predictor',
            PREDICTOR_MODULE,
            'main',
            pred,
            args=('--predictor', name),
            command=tuple(external),
        ),
        NodeSpec('hinf_filter', 'hinf_filter', filt_spec[0], filt_spec[1], filt, args=filt_spec[2]),
        NodeSpec(
            'wave_sim', 'wave_sim', 'wave_sim.wave_sim_node', 'main', sim_params, use_sim_time=False
        ),
    ]
    return specs


def band_limits(cfg: ExperimentConfig) -> dict[str, Any]:
    """Predictor parameters capped to the filter's pass band (DESIGN.md §6a, issue 13).

    A predictor with a harmonic search band (``f_max_hz``: fft_kalman) identifies harmonics only up
    to ``min(f_max_hz, pass_band_max_hz)`` of the filter design (0.8 x its lowest interference
    line): a sensor line must never be taken for a wave harmonic, with the filter in or bypassed
    (the lines are the sensor's, not the filter's).
    """
    section = getattr(cfg.predictor, cfg.run.predictor, None)  # None: an external predictor
    if not hasattr(section, 'f_max_hz'):
        return {}
    return {'f_max_hz': min(section.f_max_hz, pass_band_max_hz(filter_design(cfg)))}


def skill_horizon(cfg: ExperimentConfig) -> dict[str, Any]:
    """A predictor that scores itself at one horizon (``skill_horizon_s``: ar_short's mixture)
    is scored at the controller's lead time, the sum of :func:`lead_time_parts` (issue 13)."""
    section = getattr(cfg.predictor, cfg.run.predictor, None)  # None: an external predictor
    if not hasattr(section, 'skill_horizon_s'):
        return {}
    return {'skill_horizon_s': sum(lead_time_parts(cfg).values())}


def predictor_sections(cfg: ExperimentConfig) -> dict[str, Any]:
    """The chosen predictor's extra parameter groups as config objects (factory keyword → object).

    Its spec names them (``PredictorSpec.sections``: keyword → (prefix, config class)); each is
    filled by field name from the experiment section named like the prefix (``sea.`` →
    ``cfg.sea``), else from ``cfg.run`` (``sim.scenario``, ``seed``). The oracle gets the sea, the
    ship, the wave platform's limits, the physics rate, the scenario and the seed this way.
    """
    return {kw: obj for kw, (_prefix, obj) in _predictor_groups(cfg).items()}


def _predictor_groups(cfg: ExperimentConfig) -> dict[str, tuple[str, Any]]:
    """:func:`predictor_sections` with each group's parameter prefix: keyword → (prefix, object)."""
    spec = predictor_spec(cfg.run.predictor) if not predictor_command(cfg.run) else None
    if spec is None or spec.sections is None:
        return {}
    out = {}
    for kw, (prefix, cls) in spec.sections().items():
        src = getattr(cfg, prefix.rstrip('.'), None) if prefix else None
        values = {
            f.name: getattr(src, f.name) if hasattr(src, f.name) else getattr(cfg.run, f.name)
            for f in dataclasses.fields(cls)
        }
        out[kw] = (prefix, cls(**values))
    return out


def predictor_params(cfg: ExperimentConfig) -> dict[str, Any]:
    """Parameters of the chosen predictor (its own section, unprefixed, as the node declares them).

    Plus its extra parameter groups under their prefixes (:func:`predictor_sections`), and, for a
    predictor with an ``input_delay_s`` field (the oracle), the sensor + filter delay: it forecasts
    the filtered input, which lags the true deck by those.
    """
    section = getattr(cfg.predictor, cfg.run.predictor)
    out = flatten(section)
    if hasattr(section, 'input_delay_s'):
        parts = lead_time_parts(cfg)
        out['input_delay_s'] = parts['sensor_delay_s'] + parts['filter_delay_s']
    for prefix, obj in _predictor_groups(cfg).values():
        out.update(flatten(obj, prefix))
    return out


def _observes_truth(cfg: ExperimentConfig) -> bool:
    """The run's predictor subscribes /deck/pose_true (the oracle)."""
    return not predictor_command(cfg.run) and predictor_spec(cfg.run.predictor).observes_truth


def required_subscribers(cfg: ExperimentConfig) -> dict[str, set[str]]:
    """Topic → node names that must be subscribed before the first tick (nothing is lost)."""
    rec = {'recorder'} if cfg.run.record else set()
    sim_time_nodes = {'hinf_filter', 'wave_predictor', 'stewart_controller'} | rec
    links = {
        '/clock': sim_time_nodes,
        MEASURED: {'hinf_filter'} | rec,
        '/deck/pose_filtered': {'wave_predictor'} | rec,
        '/deck/pose_predicted': {'stewart_controller'} | rec,
        '/stewart/leg_command': {'wave_sim'} | rec,
        '/stewart/joint_states': {'stewart_controller'} | rec,
        '/deck/pose_true': ({'wave_predictor'} if _observes_truth(cfg) else set()) | rec,
        '/wave/elevation': set(rec),
        '/platform/pose': set(rec),
        '/diagnostics': set(rec),
    }
    return {t: n for t, n in links.items() if n}


#: the node name rclpy reports for an endpoint whose participant's names are not known yet
UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'
#: eProsima's RTPS vendor id: the first two bytes of a Fast DDS GUID prefix
FASTDDS_VENDOR = b'\x01\x0f'


def participant_prefix(endpoint_gid: Any) -> bytes:
    """The DDS participant (its 12-byte GUID prefix) that owns an endpoint (16-byte GID)."""
    return bytes(endpoint_gid)[:12]


def fastdds_pid16(prefix: bytes) -> int | None:
    """The low 16 bits of the pid of the process that created a Fast DDS participant, else None.

    Fast DDS 2.x builds a GUID prefix as vendor id (2 bytes), host id (2), the process id's two low
    bytes (little-endian), 2 random bytes and the participant id (4); checked against a live
    process in wave_bringup's test_graph_identity. Another vendor's layout is not guessed: None.
    """
    if len(prefix) < 6 or prefix[:2] != FASTDDS_VENDOR:
        return None
    return prefix[4] | prefix[5] << 8


def expected_publishers(cfg: ExperimentConfig, live: bool = False) -> dict[str, set[str]]:
    """Contract topic → the node names allowed to publish on it (the roles the orchestrator starts).

    Any other publisher on these topics is a rogue (docs/security.md). /diagnostics has one
    publisher per node of the run (a stranger's status could fake the simulator's 'finished');
    /rosout and /parameter_events have one per node and carry nothing the run acts on. ``live``:
    the run has a live view, which publishes its status on /diagnostics only.
    """
    sim = {'wave_sim'}
    nodes = {'wave_sim', 'hinf_filter', 'wave_predictor', 'stewart_controller'}
    if cfg.run.record:
        nodes.add('recorder')
    if live:
        nodes.add(LIVE_ROLE)
    return {
        '/diagnostics': nodes,
        '/clock': sim,
        '/wave/elevation': sim,
        '/deck/pose_true': sim,
        '/deck/pose_measured': sim,
        '/stewart/joint_states': sim,
        '/platform/pose': sim,
        '/deck/pose_filtered': {'hinf_filter'},
        '/deck/filter_delay': {'hinf_filter'},
        '/deck/pose_predicted': {'wave_predictor'},
        '/stewart/leg_command': {'stewart_controller'},
    }


#: the chain's writers that report their matched readers before tick 0 (QosWatch.watch_matches):
#: topic → the built-in node that publishes it
CHAIN_WRITERS = {
    '/deck/pose_filtered': 'hinf_filter',
    '/deck/pose_predicted': 'wave_predictor',
    '/stewart/leg_command': 'stewart_controller',
}
MATCHED_KEY = 'matched.'


def writer_matches(node_status: dict[str, dict[str, Any]]) -> dict[str, dict[str, int]]:
    """node name → {absolute topic: matched readers} from the nodes' /diagnostics values
    (``matched.<topic>``); nodes that report none are absent."""
    out: dict[str, dict[str, int]] = {}
    for name, values in node_status.items():
        got = {
            '/' + k[len(MATCHED_KEY) :].lstrip('/'): int(v)
            for k, v in values.items()
            if k.startswith(MATCHED_KEY)
        }
        if got:
            out[name.lstrip('/')] = got
    return out


def missing_links(
    node: Any,
    cfg: ExperimentConfig,
    names: set[str],
    recorder_matched: set[str] | None,
    writer_matched: dict[str, dict[str, int]] | None = None,
) -> list[str]:
    """What is not up yet, seen from ``node``'s graph view: absent nodes, unmatched subscribers.

    ``recorder_matched``: topics whose recorder subscription has matched its publishers (from the
    recorder's /diagnostics status); a subscription visible in the graph may still be unmatched
    at the DDS level, and what is published before the match is lost. ``writer_matched``: the
    same from the writer's side (:func:`writer_matches`): every chain writer in
    :data:`CHAIN_WRITERS` must have matched as many readers as the topic has required
    subscribers (an external predictor reports none: its link is left to the settle period).
    """
    seen = {n for n, _ns in node.get_node_names_and_namespaces()}
    out = [f'node {n}' for n in sorted(names - seen)]
    if out:
        return out
    for topic, subs in required_subscribers(cfg).items():
        have = {i.node_name for i in node.get_subscriptions_info_by_topic(topic)}
        out += [f'{s} subscribed to {topic}' for s in sorted(subs - have)]
        if (
            'recorder' in subs
            and topic != '/diagnostics'
            and topic not in (recorder_matched or set())
        ):
            out.append(f'recorder matched on {topic}')
    if writer_matched is None:
        return out
    required = required_subscribers(cfg)
    for topic, writer in CHAIN_WRITERS.items():
        if writer == 'wave_predictor' and predictor_command(cfg.run):
            continue  # an external predictor node: no such report
        need = len(required.get(topic, ()))
        have = writer_matched.get(writer, {}).get(topic)
        if need and (have is None or have < need):
            shown = 'not reported yet' if have is None else f'{have} of {need}'
            out.append(f'{writer} writer on {topic} matched readers ({shown})')
    return out


#: wall time the graph must stay complete before the first tick [s] (DDS matching: endpoints
#: appear in the graph a few ms before their writer/reader pairs have matched, and a tick
#: published in between is lost). The orchestrator and the in-process graph both wait this long.
SETTLE_S = 1.0

STOP_ORDER = (
    'wave_sim',
    'hinf_filter',
    'predictor',
    'stewart_controller',
    LIVE_ROLE,
    'recorder',
)


class InProcessGraph:
    """Every node of the run as objects in one rclpy Context and one executor (tests, bench).

    Usage::

        with InProcessGraph(cfg, domain_id=lease.domain_id, run_dir=tmp) as g:
            g.run()                     # until the simulator finishes
            sim = g.nodes['wave_sim']
    """

    def __init__(
        self,
        cfg: ExperimentConfig,
        domain_id: int,
        run_dir: Path | None = None,
        multithreaded: bool = False,
        record: bool | None = None,
    ) -> None:
        import rclpy  # lazy: rclpy only for the in-process graph, kept off --help
        from rclpy.context import Context  # lazy: as rclpy
        from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor  # lazy: as rclpy
        from rclpy.parameter import Parameter  # lazy: as rclpy

        if record is not None and record != cfg.run.record:
            cfg = dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, record=record))
        self.cfg = cfg
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.executor = (
            MultiThreadedExecutor(num_threads=2, context=self.context)
            if multithreaded
            else SingleThreadedExecutor(context=self.context)
        )
        self.nodes: dict[str, Any] = {}
        try:
            for spec in node_specs(cfg, run_dir):
                overrides = [Parameter(k, value=v) for k, v in spec.params.items()]
                overrides.append(Parameter('use_sim_time', value=spec.use_sim_time))
                cls = node_class(spec)
                node = cls(context=self.context, parameter_overrides=overrides)
                self.nodes[spec.role] = node
                self.executor.add_node(node)
        except BaseException:
            self.close()
            raise

    def run(self, wall_timeout_s: float | None = None) -> float:
        """Start the simulator and spin until it finishes; returns the wall time [s]."""
        sim = self.nodes['wave_sim']
        t0 = time.monotonic()
        # let discovery match every publisher/subscriber pair before the first tick
        self._spin_until(self._matched, 30.0)
        end = time.monotonic() + SETTLE_S
        self._spin_until(lambda: time.monotonic() > end, None)
        self._spin_until(self._matched, 30.0)
        self._spin_until(lambda: not sim.not_ready(), 30.0)  # the simulator's own matches
        sim.start()
        self._spin_until(lambda: sim.finished, wall_timeout_s)
        wall = time.monotonic() - t0
        # drain what is in flight (recorder, diagnostics)
        end = time.monotonic() + 0.3
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)
        return wall

    def _matched(self) -> bool:
        names = {n.get_name() for n in self.nodes.values()}
        rec = self.nodes.get('recorder')
        matched = (
            {t for t, n in rec.matched_publishers().items() if n > 0} if rec is not None else None
        )
        writers = {
            name: {
                '/' + t.lstrip('/'): pub.get_subscription_count()
                for t, pub in n.qos_watch.publishers.items()
            }
            for name, n in ((n.get_name(), n) for n in self.nodes.values())
            if hasattr(n, 'qos_watch')
        }
        return not missing_links(self.nodes['wave_sim'], self.cfg, names, matched, writers)

    def _spin_until(self, cond: Any, timeout_s: float | None) -> None:
        if not spin_until(self.executor, cond, timeout_s, period_s=0.05):
            msg = f'in-process graph: condition not reached within {timeout_s} s'
            raise TimeoutError(msg)

    def close(self) -> None:
        import rclpy  # lazy: as in __init__

        for role in STOP_ORDER:
            node = self.nodes.pop(role, None)
            if node is None:
                continue
            close = getattr(node, 'close', None)
            if callable(close):
                close()
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)

    def __enter__(self) -> InProcessGraph:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def node_class(spec: NodeSpec) -> type:
    """The Node subclass behind a spec (for in-process construction)."""
    if spec.module == FAULT_WRAP_MODULE:  # --node TARGET --topic TOPIC
        from wave_bringup.fault_wrap import factory  # lazy: rclpy, kept off --help

        return factory(spec.args[1], spec.args[3])  # type: ignore[return-value]
    if spec.command:
        msg = (
            f'{spec.role} runs the external command {" ".join(spec.command)!r}: multi-process only'
        )
        raise LookupError(msg)
    if spec.role == 'predictor':
        from wave_predictor.nodes import PredictorNode  # lazy: rclpy, kept off --help

        return functools.partial(PredictorNode, spec.args[1])  # type: ignore[return-value]
    mod = importlib.import_module(spec.module)
    for obj in vars(mod).values():
        if (
            isinstance(obj, type)
            and obj.__module__ == mod.__name__
            and hasattr(obj, 'get_logger')
            and obj.__name__.endswith('Node')
        ):
            return obj
    msg = f'no Node subclass in {spec.module}'
    raise LookupError(msg)
