"""Every parameter a node declares is supplied by the graph, and nothing supplied is undeclared.

rclpy ignores a parameter override (or a params-file entry) that the node never declares, and a
declared parameter nobody supplies silently keeps the node's own default: either way the run
differs from its config without a word (issue 13 item 7: ``sim.scenario`` was lost in
``graph.node_specs`` and ``--scenario step`` ran the sea). So each node is constructed for real,
with a fresh rclpy Context, from the parameters of :func:`wave_bringup.graph.node_specs`, along
both routes a run takes:

* ``overrides``: ``parameter_overrides`` as :class:`wave_bringup.graph.InProcessGraph` passes them;
* ``params_file``: the params files :meth:`Orchestrator.prepare` writes, read by rcl from
  ``--ros-args --params-file`` as in a node process;

and the declared set is compared with the supplied set, less the node-only parameters listed
below with the reason each one is not the run's to set. The installed per-package params files
(``ros_ws/src/*/config/<node>.yaml``, for ``ros2 run ... --params-file`` under colcon; the
orchestrator does not read them) are checked the same way: every entry is declared, and every
declared parameter is listed except the documented ones. Their values are checked against the
dataclass defaults by each package's own tests.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

from wave_bringup.config import BUILTIN_PREDICTORS, ExperimentConfig, load_config
from wave_bringup.graph import NodeSpec, node_class, node_specs

SRC = Path(__file__).resolve().parents[1] / 'ros_ws' / 'src'

#: declared by rclpy itself on every node; not part of any config
RCLPY_BUILTIN = {'start_type_description_service'}

#: role -> {parameter: why the run does not set it (the node's default is what every run uses)}
NODE_ONLY: dict[str, dict[str, str]] = {
    'wave_sim': {
        'sim.autostart': 'for a standalone ros2 run; the orchestrator starts the clock with ~/start',
        'sim.diagnostics_period_s': 'period of /diagnostics, not an experiment setting',
    },
    'hinf_filter': {},
    'predictor': {
        'diagnostics_period_s': 'period of /diagnostics, not an experiment setting',
    },
    'stewart_controller': {
        'diagnostics_period_s': 'period of /diagnostics, not an experiment setting',
        'fk_monitor_period_s': 'period of the forward-kinematics self-check, not an experiment setting',
    },
    'recorder': {
        'topics': 'the orchestrator records every topic (empty filter)',
        'exclude_topics': 'the orchestrator records every topic (no exclusions)',
        'include_hidden': 'hidden topics stay out of the bag, as with ros2 bag record',
        'discovery_period_s': 'wall-clock discovery period of the recorder, not an experiment setting',
        'max_cache': 'subscription depth of the recorder, not an experiment setting',
        'chunk_size_bytes': 'MCAP chunking, not an experiment setting',
        'flush_period_s': 'MCAP chunking, not an experiment setting',
        'diagnostics_period_s': 'period of /diagnostics, not an experiment setting',
    },
    'live_view': {  # only with --live (the 'live' case)
        'max_rate_hz': 'send rate per channel of the viewer, not an experiment setting',
        'scene_rate_hz': 'scene rate of the viewer, not an experiment setting',
        'backlog_messages': 'per-client send queue of the viewer, not an experiment setting',
        'poll_period_s': 'how often the viewer follows what clients watch, not an experiment setting',
        'diagnostics_period_s': 'period of /diagnostics, not an experiment setting',
    },
}
#: roles started only on request: role -> the case that starts it
OPTIONAL_ROLES = {'live_view': 'live'}

#: the transport-fault window (issue 9) around hinf_filter: declared by wave_bringup.fault_wrap
#: and supplied exactly when cfg.faults.transport_active; the production node has none
FAULT_PREFIX = 'fault.'

#: the project's own predictors: the built-ins and wave_sim's oracle plugin (its package's file)
PROJECT_PREDICTORS = {
    **{name: 'wave_predictor' for name in BUILTIN_PREDICTORS},
    'oracle': 'wave_sim',
}

CASES: dict[str, dict[str, Any]] = {
    **{name: {'run': {'predictor': name}} for name in PROJECT_PREDICTORS},
    'step': {'run': {'scenario': 'step', 'step_height_m': 0.3, 'step_time_s': 4.0}},
    'transport_faults': {'faults': {'transport_duration_s': 2.0, 'drop_probability': 0.2}},
    'live': {},  # wavecomp run --live 0 (an orchestrator option, not a config key)
}


def _plain(value: Any) -> Any:
    """A parameter value as a plain Python value (rclpy returns arrays for typed lists)."""
    if isinstance(value, (str, bytes)) or not hasattr(value, '__iter__'):
        return value
    return list(value)


@pytest.fixture
def ros_lease() -> Iterator[Any]:
    """One leased domain with an initialised Context: (lease, context)."""
    import rclpy
    from rclpy.context import Context

    from wavecomp_common.domain import lease_domain

    with lease_domain() as lease:
        ctx = Context()
        rclpy.init(context=ctx, domain_id=lease.domain_id)
        try:
            yield lease, ctx
        finally:
            rclpy.try_shutdown(context=ctx)


def _supplied(
    cfg: ExperimentConfig, route: str, lease: Any, run_dir: Path, live: Any = None
) -> list[tuple[NodeSpec, dict[str, Any], dict[str, Any]]]:
    """(spec, supplied parameters, Node kwargs) for every node, along one route of a run."""
    from rclpy.parameter import Parameter

    if route == 'overrides':  # what InProcessGraph passes
        out = []
        for spec in node_specs(cfg, run_dir, live=live):
            params = {**spec.params, 'use_sim_time': spec.use_sim_time}
            kwargs = {'parameter_overrides': [Parameter(k, value=v) for k, v in params.items()]}
            out.append((spec, params, kwargs))
        return out
    from wave_bringup.orchestrator import Orchestrator

    orch = Orchestrator(cfg, run_dir, run_id='run', domain=lease, progress=False, live=live)
    out = []
    for spec in orch.prepare():  # the files a node process is started with
        path = orch.run_dir / 'params' / f'{spec.role}.yaml'
        data = yaml.safe_load(path.read_text())
        assert list(data) == [spec.node_name]
        params = data[spec.node_name]['ros__parameters']
        out.append((spec, params, {'cli_args': ['--ros-args', '--params-file', str(path)]}))
    return out


def _build(spec: NodeSpec, ctx: Any, kwargs: dict[str, Any]) -> Any:
    return node_class(spec)(context=ctx, **kwargs)


def _destroy(node: Any) -> None:
    close = getattr(node, 'close', None)
    if callable(close):
        close()
    node.destroy_node()


@pytest.mark.parametrize('route', ['overrides', 'params_file'])
@pytest.mark.parametrize('case', list(CASES))
def test_every_declared_parameter_is_supplied_and_nothing_else(
    ros_lease: Any, tmp_path: Path, case: str, route: str
) -> None:
    from wave_bringup.graph import LiveView

    lease, ctx = ros_lease
    cfg = load_config(overrides=CASES[case])
    live = LiveView(port=0) if case == 'live' else None
    nodes = _supplied(cfg, route, lease, tmp_path, live)
    started = {r for r, c in OPTIONAL_ROLES.items() if c == case}
    assert {s.role for s, _p, _k in nodes} == set(NODE_ONLY) - set(OPTIONAL_ROLES) | started
    for spec, supplied, kwargs in nodes:
        node = _build(spec, ctx, kwargs)
        try:
            declared = set(node._parameters)
            assert node.get_name() == spec.node_name
            undeclared = set(supplied) - declared
            assert not undeclared, (
                f'{spec.role}: supplied but never declared (rclpy ignores them): {sorted(undeclared)}'
            )
            node_only = NODE_ONLY[spec.role]
            missing = declared - set(supplied) - RCLPY_BUILTIN - set(node_only)
            if spec.role == 'hinf_filter':  # the fault window is the wrapper's, never the node's
                window = {k for k in declared if k.startswith(FAULT_PREFIX)}
                assert bool(window) == cfg.faults.transport_active, sorted(window)
            assert not missing, (
                f'{spec.role}: declared but not supplied by the graph: {sorted(missing)}'
            )
            stale = set(node_only) - declared
            assert not stale, f'{spec.role}: exempted but no longer declared: {sorted(stale)}'
            assert not set(node_only) & set(supplied), f'{spec.role}: exempted but supplied'
            for key, value in supplied.items():  # and each value arrives as supplied
                assert _plain(node.get_parameter(key).value) == _plain(value), f'{spec.role}: {key}'
            if spec.role == 'wave_sim':  # the run section reaches the simulator
                run = cfg.run
                assert (node.sim.scenario, node.sim.step_height_m, node.sim.step_time_s) == (
                    run.scenario,
                    run.step_height_m,
                    run.step_time_s,
                )
                if run.scenario == 'step':
                    heave = node._deck_target([run.step_time_s - 0.02, run.step_time_s])[:, 0]
                    assert heave.tolist() == [0.0, run.step_height_m]
        finally:
            _destroy(node)


def _installed() -> dict[str, tuple[Path, Any]]:
    from hinf_filter.hinf_filter_node import HinfFilterNode
    from stewart_controller.stewart_controller_node import StewartControllerNode
    from wave_predictor.nodes import PredictorNode

    files: dict[str, tuple[Path, Any]] = {
        'hinf_filter': (SRC / 'hinf_filter' / 'config' / 'hinf_filter.yaml', HinfFilterNode),
        'stewart_controller': (
            SRC / 'stewart_controller' / 'config' / 'stewart_controller.yaml',
            StewartControllerNode,
        ),
    }
    for name, package in PROJECT_PREDICTORS.items():
        files[name] = (
            SRC / package / 'config' / f'{name}.yaml',
            functools.partial(PredictorNode, name),
        )
    return files


#: declared parameters an installed params file may leave out (the node's default applies), and why
NOT_IN_INSTALLED_FILE: dict[str, str] = {
    'use_sim_time': 'rclpy built-in; a colcon user sets it for the run (the orchestrator writes it)',
    'qos_reliability': "not listed yet (default 'reliable'); for the package owners to add (issue 17)",
    'fk_monitor_period_s': 'stewart_controller: not listed yet; for the package owner to add (issue 17)',
    **{
        f'{FAULT_PREFIX}{k}': 'hinf_filter: test-only transport-fault window, off by default (issue 9)'
        for k in ('drop_probability', 'delay_s', 'start_s', 'duration_s', 'seed')
    },
}


@pytest.mark.parametrize('name', ['hinf_filter', 'stewart_controller', *PROJECT_PREDICTORS])
def test_installed_params_file_lists_what_its_node_declares(ros_context: Any, name: str) -> None:
    path, cls = _installed()[name]
    data = yaml.safe_load(path.read_text())
    ((node_name, body),) = data.items()
    listed = set(body['ros__parameters'])
    node = cls(context=ros_context, cli_args=['--ros-args', '--params-file', str(path)])
    try:
        assert node.get_name() == node_name, (
            f'{path.name} is keyed {node_name!r}: rcl would not apply it'
        )
        declared = set(node._parameters)
        assert not listed - declared, (
            f'{path.name}: listed but never declared: {sorted(listed - declared)}'
        )
        missing = declared - listed - RCLPY_BUILTIN - set(NOT_IN_INSTALLED_FILE)
        assert not missing, f'{path.name}: declared but not listed: {sorted(missing)}'
        for key, value in body['ros__parameters'].items():
            assert _plain(node.get_parameter(key).value) == _plain(value), key
    finally:
        node.destroy_node()
