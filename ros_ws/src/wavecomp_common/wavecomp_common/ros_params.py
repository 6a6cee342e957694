"""ROS 2 parameters declared from config dataclasses (descriptors with ranges and units).

A node calls ``cfg = declare_config(self, MyConfig, prefix='filter.')``: every field becomes a
declared parameter with a ``ParameterDescriptor`` (description with unit, integer/floating-point
range from the field metadata), and the values the node was started with (``--ros-args -p`` or a
params file) are read back into a validated frozen dataclass. Nested sections become dotted names.
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Any, TypeVar

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter

from wavecomp_common.config import ConfigError, _range_text, flatten, from_mapping

T = TypeVar('T')


def _descriptor(name: str, kind: Any, meta: typing.Mapping[str, Any]) -> ParameterDescriptor:
    doc = meta.get('doc', '')
    desc = ParameterDescriptor(
        name=name, description=f'{doc} (allowed {_range_text(meta, kind)})'.strip()
    )
    lo, hi = meta.get('lo'), meta.get('hi')
    if kind is float and lo is not None and hi is not None:
        desc.floating_point_range = [
            FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)
        ]
    elif kind is int and lo is not None and hi is not None:
        desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
    if meta.get('choices'):
        desc.additional_constraints = 'one of: ' + ', '.join(meta['choices'])
    return desc


def _declare(node: Node, cls: type, prefix: str) -> dict[str, Any]:
    hints = typing.get_type_hints(cls)
    values: dict[str, Any] = {}
    defaults = cls()
    for f in dataclasses.fields(cls):
        name = prefix + f.name
        if f.metadata.get('section'):
            values[f.name] = _declare(node, hints[f.name], name + '.')
            continue
        default = getattr(defaults, f.name)
        if isinstance(default, tuple):
            default = list(default)
            if not default:  # empty arrays cannot carry a type: declare as typed double array
                p = node.declare_parameter(
                    name, Parameter.Type.DOUBLE_ARRAY, _descriptor(name, float, f.metadata)
                )
                values[f.name] = list(p.value or [])
                continue
        p = node.declare_parameter(name, default, _descriptor(name, hints[f.name], f.metadata))
        v = p.value
        if v is None and isinstance(default, list):  # a params file's `[]` arrives untyped, unset
            v = []
        values[f.name] = list(v) if isinstance(v, (list, tuple)) or hasattr(v, 'tolist') else v
    return values


def declare_config(node: Node, cls: type[T], prefix: str = '') -> T:
    """Declare every field of ``cls`` as a parameter of ``node`` and return the validated config.

    Raises:
        wavecomp_common.config.ConfigError: if a supplied value has the wrong type or is out of
            range (rclpy's own descriptor checks included), naming the parameter.
    """
    try:
        values = _declare(node, cls, prefix)
    except ParameterException as exc:  # rclpy refused a value against its descriptor
        raise ConfigError(f'parameter {exc}') from None
    return from_mapping(cls, values, prefix.rstrip('.'))


def params_file_entry(obj: Any, prefix: str = '') -> dict[str, Any]:
    """Flat ROS parameter dict (``{'prefix.field': value}``) of a config, for a params YAML file."""
    return flatten(obj, prefix)
