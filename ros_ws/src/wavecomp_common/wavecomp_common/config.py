"""Frozen config dataclasses: range metadata, validation once, construction from YAML mappings.

Every tunable of the graph lives in a frozen dataclass whose fields carry their allowed range and
unit as metadata (``param(default, lo, hi, unit, doc)``). ``validate(obj)`` checks types and ranges
once (call it from ``__post_init__``); ``from_mapping(cls, data, path)`` builds a (nested) config
from a YAML mapping and names the offending key, its value and the allowed range on any error.
The same metadata drives ROS parameter descriptors (see :mod:`wavecomp_common.ros_params`).
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

import yaml

T = TypeVar('T')


class ConfigError(ValueError):
    """A configuration value is unknown, of the wrong type or out of its allowed range."""


def param(
    default: Any,
    lo: float | None = None,
    hi: float | None = None,
    unit: str = '',
    doc: str = '',
    choices: tuple[str, ...] | None = None,
) -> Any:
    """Dataclass field with range/unit/choices metadata (``lo``/``hi`` inclusive)."""
    meta = {'lo': lo, 'hi': hi, 'unit': unit, 'doc': doc, 'choices': choices}
    if isinstance(default, (list, tuple)):
        value = tuple(default)
        return dataclasses.field(default_factory=lambda: value, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def section(cls: type) -> Any:
    """Dataclass field holding a nested config section, defaulting to ``cls()``."""
    return dataclasses.field(default_factory=cls, metadata={'section': True})


def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _range_text(meta: Mapping[str, Any], kind: Any = None) -> str:
    if kind is bool:
        return 'true or false'
    if meta.get('choices'):
        return 'one of ' + ', '.join(repr(c) for c in meta['choices'])
    lo, hi = meta.get('lo'), meta.get('hi')
    unit = f" {meta['unit']}" if meta.get('unit') else ''
    if lo is not None and hi is not None:
        return f'[{lo}, {hi}]{unit}'
    if lo is not None:
        return f'>= {lo}{unit}'
    if hi is not None:
        return f'<= {hi}{unit}'
    return 'any value'


def describe(cls: type, name: str) -> str:
    """Human text of a field's allowed range, e.g. ``'[0.0, 2.0] s'``."""
    f = {f.name: f for f in dataclasses.fields(cls)}[name]
    return _range_text(f.metadata)


def _show(value: Any, limit: int = 60) -> str:
    """``repr(value)``, shortened to ``limit`` characters (a 4000-digit integer is not echoed)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**limit:
        return (
            f'an integer of {math.floor(math.log10(abs(value))) + 1} digits'  # str() may refuse it
        )
    text = repr(value)
    return text if len(text) <= limit else f'{text[: limit - 3]}...'


def _check_scalar(path: str, value: Any, kind: Any, meta: Mapping[str, Any]) -> Any:
    """Type-check and range-check one scalar; return it coerced (int -> float where needed)."""
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(f'{path}: expected true/false, got {_show(value)}')
        return value
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(
                f'{path}: expected an integer, got {_show(value)} ({type(value).__name__})'
            )
    elif kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(
                f'{path}: expected a number, got {_show(value)} ({type(value).__name__})'
            )
        try:
            value = float(value)
        except OverflowError:  # an integer beyond the float range
            raise ConfigError(
                f'{path}: {_show(value)} is out of range; allowed {_range_text(meta)}'
            ) from None
        if not math.isfinite(value):
            raise ConfigError(f'{path}: must be finite, got {value!r}; allowed {_range_text(meta)}')
    elif kind is str:
        if not isinstance(value, str):
            raise ConfigError(
                f'{path}: expected a string, got {_show(value)} ({type(value).__name__})'
            )
        choices = meta.get('choices')
        if choices and value not in choices:
            raise ConfigError(f'{path}: {_show(value)} is not allowed; allowed {_range_text(meta)}')
        return value
    lo, hi = meta.get('lo'), meta.get('hi')
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise ConfigError(f'{path}: {_show(value)} is out of range; allowed {_range_text(meta)}')
    return value


def _elem_type(kind: Any) -> Any:
    args = typing.get_args(kind)
    return args[0] if args else float


def _is_tuple(kind: Any) -> bool:
    return typing.get_origin(kind) is tuple


def validate(obj: Any, path: str = '') -> None:
    """Check every field of a config dataclass instance against its type and range metadata.

    Raises:
        ConfigError: naming ``path.field``, the value and the allowed range.
    """
    hints = _hints(type(obj))
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        where = f'{path}.{f.name}' if path else f.name
        if f.metadata.get('section'):
            validate(value, where)
            continue
        kind = hints[f.name]
        if _is_tuple(kind):
            if not isinstance(value, (tuple, list)):
                raise ConfigError(f'{where}: expected a list, got {_show(value)}')
            for i, v in enumerate(value):
                _check_scalar(f'{where}[{i}]', v, _elem_type(kind), f.metadata)
        else:
            _check_scalar(where, value, kind, f.metadata)


def from_mapping(cls: type[T], data: Mapping[str, Any] | None, path: str = '') -> T:
    """Build config dataclass ``cls`` from a (nested) mapping, validating every key.

    Unknown keys, wrong types and out-of-range values raise :class:`ConfigError` naming the full
    key path (``sea.hs_m``), the value and what is allowed.
    """
    data = dict(data or {})
    if not isinstance(data, dict):
        raise ConfigError(f'{path or "config"}: expected a mapping, got {_show(data)}')
    hints = _hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        where = f'{path}.' if path else ''
        raise ConfigError(
            f"unknown key '{where}{unknown[0]}'; allowed keys: {', '.join(sorted(fields))}"
        )
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        f = fields[name]
        where = f'{path}.{name}' if path else name
        if f.metadata.get('section'):
            if value is not None and not isinstance(value, Mapping):
                raise ConfigError(f'{where}: expected a mapping (section), got {_show(value)}')
            kwargs[name] = from_mapping(hints[name], value, where)
            continue
        kind = hints[name]
        if _is_tuple(kind):
            if not isinstance(value, (list, tuple)):
                raise ConfigError(f'{where}: expected a list, got {_show(value)}')
            kwargs[name] = tuple(
                _check_scalar(f'{where}[{i}]', v, _elem_type(kind), f.metadata)
                for i, v in enumerate(value)
            )
        else:
            kwargs[name] = _check_scalar(where, value, kind, f.metadata)
    try:
        obj = cls(**kwargs)
    except ConfigError as exc:
        raise ConfigError(f'{path + ": " if path else ""}{exc}') from None
    validate(obj, path)
    return obj


def to_mapping(obj: Any) -> dict[str, Any]:
    """Plain nested dict of a config dataclass (tuples as lists), for YAML/JSON output."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if f.metadata.get('section'):
            out[f.name] = to_mapping(v)
        elif isinstance(v, tuple):
            out[f.name] = list(v)
        else:
            out[f.name] = v
    return out


def flatten(obj: Any, prefix: str = '') -> dict[str, Any]:
    """Flat ``{'section.field': value}`` view of a nested config (ROS parameter names)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        key = f'{prefix}{f.name}'
        if f.metadata.get('section'):
            out.update(flatten(v, key + '.'))
        else:
            out[key] = list(v) if isinstance(v, tuple) else v
    return out


def flatten_fields(obj: Any, cls: type, prefix: str = '') -> dict[str, Any]:
    """:func:`flatten` of only the fields ``cls`` declares (``obj`` is a ``cls`` or a subclass):
    a node's share of a config section that adds the orchestrator's own keys."""
    names = {f.name for f in dataclasses.fields(cls)}
    return {
        k: v for k, v in flatten(obj, prefix).items() if k[len(prefix) :].split('.', 1)[0] in names
    }


def subset(cls: type, names: tuple[str, ...], name: str, doc: str, module: str) -> type:
    """A frozen dataclass ``name`` holding the fields ``names`` of config class ``cls`` as they are
    declared there (type, default, range, unit, doc), validated on construction: a consumer that
    mirrors some of another component's parameters declares none of them again (the oracle's
    view of the simulator's seed, scenario and physics rate)."""
    hints = _hints(cls)
    by_name = {f.name: f for f in dataclasses.fields(cls)}
    missing = [n for n in names if n not in by_name]
    if missing:
        msg = f'{cls.__name__} has no field(s) {", ".join(missing)}'
        raise ConfigError(msg)
    fields = []
    for n in names:
        f = by_name[n]
        kw: dict[str, Any] = {'metadata': f.metadata}
        if f.default_factory is not dataclasses.MISSING:
            kw['default_factory'] = f.default_factory
        else:
            kw['default'] = f.default
        fields.append((n, hints[n], dataclasses.field(**kw)))
    return dataclasses.make_dataclass(
        name,
        fields,
        frozen=True,
        namespace={'__doc__': doc, '__module__': module, '__post_init__': validate},
    )


def annotated_yaml(obj: Any, header: str = '') -> str:
    """YAML of a nested config with a comment per key: its doc, unit and allowed range."""
    lines = [f'# {line}' if line else '#' for line in header.splitlines()]
    if lines:
        lines.append('')

    def emit(o: Any, indent: int) -> None:
        hints = _hints(type(o))
        for f in dataclasses.fields(o):
            v = getattr(o, f.name)
            pad = '  ' * indent
            if f.metadata.get('section'):
                doc = (type(v).__doc__ or '').strip().splitlines()[0]
                lines.append(f'{pad}{f.name}:  # {doc}')
                emit(v, indent + 1)
                continue
            val = yaml.safe_dump(
                list(v) if isinstance(v, tuple) else v, default_flow_style=True
            ).strip()
            val = val.removesuffix('...').strip()
            kind = hints[f.name]
            rng = _range_text(f.metadata, _elem_type(kind) if _is_tuple(kind) else kind)
            doc = f.metadata.get('doc', '')
            lines.append(f'{pad}{f.name}: {val}  # {doc} (allowed {rng})'.replace(' ()', ''))

    emit(obj, 0)
    return '\n'.join(lines) + '\n'
