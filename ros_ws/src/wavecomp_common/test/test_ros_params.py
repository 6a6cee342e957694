"""declare_config on a real node fed a params file as the orchestrator writes it: values, ranges
and the empty array (which a params file cannot type)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import yaml
from rclpy.node import Node

from wavecomp_common.config import ConfigError, param, validate
from wavecomp_common.ros_params import declare_config


@dataclass(frozen=True)
class _Cfg:
    gain: float = param(1.0, 0.0, 2.0, '', 'a gain')
    orders_s: tuple[float, ...] = param((4.0,), 1.0, 60.0, 's', 'extra orders (may be empty)')
    none_yet: tuple[float, ...] = param((), 0.0, 1.0, '', 'empty by default')

    def __post_init__(self) -> None:
        validate(self)


def _node(ctx: Any, tmp_path: Path, params: dict[str, Any]) -> Node:
    path = tmp_path / 'p.yaml'
    path.write_text(yaml.safe_dump({'probe': {'ros__parameters': params}}))
    return Node('probe', context=ctx, cli_args=['--ros-args', '--params-file', str(path)])


def test_params_file_values_arrive_validated(ros_context: Any, tmp_path: Path) -> None:
    node = _node(ros_context, tmp_path, {'gain': 1.5, 'orders_s': [2.0, 8.0], 'none_yet': [0.5]})
    try:
        assert declare_config(node, _Cfg) == _Cfg(1.5, (2.0, 8.0), (0.5,))
    finally:
        node.destroy_node()


def test_an_empty_array_in_a_params_file_is_the_empty_tuple(
    ros_context: Any, tmp_path: Path
) -> None:
    """`orders_s: []` (what --set predictor.ar_short.mix_orders_s=[] writes) reaches rclpy as an
    unset value; it means the empty tuple, not a type error (the node died with exit 2)."""
    node = _node(ros_context, tmp_path, {'orders_s': [], 'none_yet': []})
    try:
        assert declare_config(node, _Cfg) == _Cfg(1.0, (), ())
    finally:
        node.destroy_node()


def test_a_value_out_of_range_is_refused_naming_it(ros_context: Any, tmp_path: Path) -> None:
    node = _node(ros_context, tmp_path, {'orders_s': [0.5]})
    try:
        with pytest.raises(ConfigError, match='orders_s'):
            declare_config(node, _Cfg)
    finally:
        node.destroy_node()
