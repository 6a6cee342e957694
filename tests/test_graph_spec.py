"""The graph a run starts: swapping the predictor changes one process's selection, nothing else."""

from __future__ import annotations

import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest

from wave_bringup.config import BUILTIN_PREDICTORS, load_config
from wave_bringup.graph import lead_time_parts, node_specs, required_subscribers


def _specs(predictor: str) -> dict:
    cfg = load_config(overrides={'run': {'predictor': predictor}})
    return {s.role: s for s in node_specs(cfg, Path('/tmp/run'), 'run')}


@pytest.mark.parametrize('name', [*(n for n in BUILTIN_PREDICTORS if n != 'fft_kalman'), 'oracle'])
def test_swapping_the_predictor_changes_nothing_else(name: str) -> None:
    base, other = _specs('fft_kalman'), _specs(name)
    assert base.keys() == other.keys()
    for role in base:
        if role == 'predictor':
            continue
        if role == 'recorder':  # only the bag's custom data names the predictor
            a = {k: v for k, v in base[role].params.items() if k != 'custom_data_json'}
            b = {k: v for k, v in other[role].params.items() if k != 'custom_data_json'}
            assert a == b
            continue
        assert base[role] == other[role], role
    p0, p1 = base['predictor'], other['predictor']
    # same module, same node name (so the same topics), only the selection differs
    assert (
        (p0.module, p0.node_name)
        == (p1.module, p1.node_name)
        == ('wave_predictor', 'wave_predictor')
    )
    assert p0.args == ('--predictor', 'fft_kalman') and p1.args == ('--predictor', name)
    common = ('horizon_s', 'path_dt_s', 'gap_reset_s', 'sample_dt_s')
    assert {k: p0.params[k] for k in common} == {k: p1.params[k] for k in common}


def test_lead_time_is_the_sum_of_the_graph_delays() -> None:
    cfg = load_config(
        overrides={'actuator': {'delay_s': 0.2, 'lag_s': 0.03}, 'sensor': {'delay_s': 0.04}}
    )
    parts = lead_time_parts(cfg)
    # the actuator delay in whole physics steps (250 Hz), the sensor delay exactly, as the simulator applies them
    assert parts['actuator_delay_s'] == pytest.approx(0.2)
    assert parts['sensor_delay_s'] == pytest.approx(0.04)
    assert parts['actuator_lag_s'] == pytest.approx(0.03)
    ctrl = _ctrl_params(cfg)
    for k, v in parts.items():
        assert ctrl[f'controller.{k}'] == pytest.approx(v)


def _ctrl_params(cfg: object) -> dict:
    return {s.role: s for s in node_specs(cfg, None)}['stewart_controller'].params


def test_every_contract_topic_has_the_recorder_and_its_consumers() -> None:
    cfg = load_config()
    req = required_subscribers(cfg)
    assert req['/deck/pose_measured'] == {'hinf_filter', 'recorder'}
    assert req['/stewart/leg_command'] == {'wave_sim', 'recorder'}
    assert all('recorder' in subs for subs in req.values())
    oracle = required_subscribers(load_config(overrides={'run': {'predictor': 'oracle'}}))
    assert 'wave_predictor' in oracle['/deck/pose_true']


@pytest.mark.parametrize(
    'delays', [{'actuator': 0.15, 'sensor': 0.01}, {'actuator': 0.1234, 'sensor': 0.0137}]
)
def test_lead_time_parts_are_exactly_what_the_simulator_applies(
    ros_context: object, delays: dict
) -> None:
    from rclpy.parameter import Parameter

    from wave_sim.wave_sim_node import WaveSimNode

    cfg = load_config(
        overrides={
            'actuator': {'delay_s': delays['actuator']},
            'sensor': {'delay_s': delays['sensor']},
            'run': {'predictor': 'oracle'},
        }
    )
    parts = lead_time_parts(cfg)
    specs = {s.role: s for s in node_specs(cfg, None)}
    sim = WaveSimNode(
        context=ros_context,
        parameter_overrides=[Parameter(k, value=v) for k, v in specs['wave_sim'].params.items()],
    )
    try:
        assert (
            parts['actuator_delay_s'] == sim.actuators.effective_delay_s
        )  # whole 4 ms physics steps
        assert (
            parts['sensor_delay_s'] == sim.sensor.effective_delay_s == delays['sensor']
        )  # exactly
        assert parts['actuator_lag_s'] == sim.actuator_cfg.lag_s
        text = sim.delays_text()
    finally:
        sim.close()
        sim.destroy_node()
    steps = round(delays['actuator'] / 0.004)
    assert parts['actuator_delay_s'] == pytest.approx(steps * 0.004, abs=1e-15)
    assert f'{steps} physics steps' in text and 'applied exactly' in text
    assert ('rounded by' in text) == (abs(steps * 0.004 - delays['actuator']) > 1e-12)
    ctrl = specs['stewart_controller'].params
    assert all(
        ctrl[f'controller.{k}'] == v for k, v in parts.items()
    )  # the controller's lead uses them
    assert (
        specs['predictor'].params['input_delay_s']
        == parts['sensor_delay_s'] + parts['filter_delay_s']
    )


def test_a_rounded_delay_is_stated_in_the_resolved_config(tmp_path: Path) -> None:
    import yaml

    from wave_bringup.orchestrator import Orchestrator, lead_time_budget
    from wavecomp_common.domain import lease_domain

    cfg = load_config(overrides={'actuator': {'delay_s': 0.15}, 'sensor': {'delay_s': 0.01}})
    with lease_domain() as lease:
        orch = Orchestrator(cfg, tmp_path, run_id='run', domain=lease, progress=False)
        orch.prepare()
    resolved = yaml.safe_load((tmp_path / 'run' / 'config.yaml').read_text())['_resolved']
    budget = resolved['lead_time']
    assert budget == lead_time_budget(cfg)
    assert budget['configured_s']['actuator_delay_s'] == 0.15
    assert budget['applied_s']['actuator_delay_s'] == pytest.approx(0.152, abs=1e-15)  # 38 x 4 ms
    assert budget['configured_s']['sensor_delay_s'] == budget['applied_s']['sensor_delay_s'] == 0.01
    assert budget['rounded'] == ['actuator_delay_s']
    assert resolved['lead_time_parts_s'] == budget['applied_s'] == lead_time_parts(cfg)
    assert budget['lead_time_s'] == pytest.approx(sum(lead_time_parts(cfg).values()), abs=1e-15)
    note = next(n for n in budget['notes'] if n.startswith('actuator.delay_s'))
    assert '0.152 s' in note and '38 steps' in note and 'rounded by +2 ms' in note
    assert any(
        n.startswith('sensor.delay_s 0.01 s applied as 0.01 s, exactly') for n in budget['notes']
    )


def test_an_external_predictor_is_started_by_its_command_with_the_shared_settings_only() -> None:
    """run.predictor 'external': the predictor spec runs run.predictor_command (shell words), with
    the settings every predictor shares and nothing of a built-in's own section; the other nodes
    are those of any run."""
    cfg = load_config(
        overrides={
            'run': {'predictor': 'external', 'predictor_command': "ls -l 'my dir'"},
        }
    )
    spec = {s.role: s for s in node_specs(cfg, Path('/tmp/run'), 'run')}['predictor']
    assert spec.command == ('ls', '-l', 'my dir') and spec.node_name == 'wave_predictor'
    base = _specs('fft_kalman')['predictor']
    shared = {'horizon_s', 'path_dt_s', 'gap_reset_s', 'coast_limit_s', 'fusion_alpha',
              'sample_dt_s', 'max_abs_position_m', 'max_abs_angle_rad', 'qos_reliability'}  # fmt: skip
    assert set(spec.params) == shared
    assert {k: spec.params[k] for k in shared} == {k: base.params[k] for k in shared}
    from wave_bringup.orchestrator import node_command

    argv = node_command(spec, Path('/tmp/run/params/predictor.yaml'))
    assert argv == ['ls', '-l', 'my dir', '--ros-args', '--params-file',
                    '/tmp/run/params/predictor.yaml', '-r', '__node:=wave_predictor']  # fmt: skip


class _Graph:
    """What missing_links reads of a node's graph view: every node and subscription there."""

    def __init__(self, cfg: Any) -> None:
        self._req = required_subscribers(cfg)

    def get_node_names_and_namespaces(self) -> list[tuple[str, str]]:
        names = {n for subs in self._req.values() for n in subs} | {'wave_sim'}
        return [(n, '/') for n in names]

    def get_subscriptions_info_by_topic(self, topic: str) -> list[Any]:
        return [SimpleNamespace(node_name=n) for n in self._req.get(topic, ())]


def test_tick_0_waits_for_every_chain_writer_to_match_its_readers() -> None:
    """The writer's side of DDS matching (issue 14's tick-0 race): the graph is complete only
    when the filter, predictor and controller report as many matched readers on their topic as
    it has required subscribers (the node and the recorder); an external predictor reports
    nothing and is not waited for."""
    from wave_bringup.graph import CHAIN_WRITERS, missing_links, writer_matches

    cfg = load_config()
    graph = _Graph(cfg)
    names = {n for n, _ns in graph.get_node_names_and_namespaces()}
    recorded = set(required_subscribers(cfg))
    full = {w: {t: 2} for t, w in CHAIN_WRITERS.items()}  # the reader and the recorder
    assert missing_links(graph, cfg, names, recorded, full) == []
    assert missing_links(graph, cfg, names, recorded, None) == []  # not asked: not checked
    short = {**full, 'wave_predictor': {'/deck/pose_predicted': 1}}
    assert missing_links(graph, cfg, names, recorded, short) == [
        'wave_predictor writer on /deck/pose_predicted matched readers (1 of 2)'
    ]
    silent = {w: v for w, v in full.items() if w != 'hinf_filter'}
    assert missing_links(graph, cfg, names, recorded, silent) == [
        'hinf_filter writer on /deck/pose_filtered matched readers (not reported yet)'
    ]
    external = load_config(
        overrides={'run': {'predictor': 'external', 'predictor_command': sys.executable}}
    )
    ext_graph = _Graph(external)
    ext_names = {n for n, _ns in ext_graph.get_node_names_and_namespaces()}
    no_predictor = {w: v for w, v in full.items() if w != 'wave_predictor'}
    assert missing_links(ext_graph, external, ext_names, recorded, no_predictor) == []
    # as the nodes publish them: 'matched.<topic>' with the topic as the node names it
    status = {
        '/hinf_filter': {'level': 0, 'matched.deck/pose_filtered': 2, 'accepted': 5},
        '/stewart_controller': {'matched./stewart/leg_command': 1},
        '/wave_sim': {'sim_time_s': 0.0},
    }
    assert writer_matches(status) == {
        'hinf_filter': {'/deck/pose_filtered': 2},
        'stewart_controller': {'/stewart/leg_command': 1},
    }
