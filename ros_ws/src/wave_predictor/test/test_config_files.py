"""The installed params files equal the dataclass defaults (no drift), and a node accepts them."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from rclpy.parameter import Parameter

from wave_predictor.registry import PREDICTORS, node_parameters

CONFIG = Path(__file__).resolve().parents[1] / 'config'
NODE_PREDICTORS = [n for n, s in PREDICTORS.items() if s.node]


@pytest.mark.parametrize('name', NODE_PREDICTORS)
def test_params_file_matches_the_defaults(name: str) -> None:
    data = yaml.safe_load((CONFIG / f'{name}.yaml').read_text())
    assert data == {'wave_predictor': {'ros__parameters': node_parameters(name)}}


def test_the_oracle_s_params_file_is_wave_sim_s_and_matches_its_defaults() -> None:
    """The oracle's file moved with it (wave_sim/config/oracle.yaml); skipped without wave_sim."""
    pytest.importorskip('wave_sim.oracle')
    assert not (CONFIG / 'oracle.yaml').exists()
    path = Path(__file__).resolve().parents[2] / 'wave_sim' / 'config' / 'oracle.yaml'
    data = yaml.safe_load(path.read_text())
    assert data == {'wave_predictor': {'ros__parameters': node_parameters('oracle')}}


def test_a_node_accepts_its_params_file(ros_context: object) -> None:
    from wave_predictor.nodes import PredictorNode

    params = yaml.safe_load((CONFIG / 'ar.yaml').read_text())['wave_predictor']['ros__parameters']
    node = PredictorNode(
        'ar',
        context=ros_context,
        parameter_overrides=[Parameter(k, value=v) for k, v in params.items()],
    )
    try:
        assert node.predictor_config.order_s == params['order_s']
        assert node.cfg.horizon_s == params['horizon_s']
    finally:
        node.destroy_node()
