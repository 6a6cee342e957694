"""Full ``ros2msg`` message definitions, as rosbag2_storage_mcap stores them in MCAP schemas.

The schema data of a topic of type ``pkg/msg/Type`` is the text of ``<share>/pkg/msg/Type.msg``
verbatim, followed by every message type it depends on, each once, depth-first: a newline, a line
of 80 ``=``, a line ``MSG: dep_pkg/DepType``, then that definition (and its own dependencies).
Like rosbag2 (whose dependencies are a ``std::set``), the dependencies of one definition are
visited in sorted order. Unqualified field types resolve against the package of the file that
uses them. Files are found through the ament index (``AMENT_PREFIX_PATH``); without one, the
running interpreter's prefix is searched (the pip ROS wheels install the .msg files there).
"""

from __future__ import annotations

import importlib
import json
import os
import re
import sys
from functools import cache
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

from .errors import BagError

#: Primitive field types of the ROS 2 .msg format (rosidl).
PRIMITIVE_TYPES = frozenset(
    {
        'bool',
        'byte',
        'char',
        'float32',
        'float64',
        'int8',
        'uint8',
        'int16',
        'uint16',
        'int32',
        'uint32',
        'int64',
        'uint64',
        'string',
        'wstring',
    }
)

SEPARATOR = '=' * 80

_TYPE_NAME = re.compile(r'^([A-Za-z][A-Za-z0-9_]*)/(?:msg/)?([A-Za-z][A-Za-z0-9_]*)$')
_MAX_DEPTH = 50


def split_type(type_name: str) -> tuple[str, str]:
    """``'pkg/msg/Type'`` or ``'pkg/Type'`` -> ``('pkg', 'Type')``."""
    match = _TYPE_NAME.match(type_name)
    if not match:
        msg = f'message type {type_name!r} is not of the form pkg/msg/Type'
        raise BagError(msg)
    return match.group(1), match.group(2)


def share_directory(package: str) -> Path:
    """The ``share/<package>`` directory through the ament index (or ``sys.prefix``)."""
    if os.environ.get('AMENT_PREFIX_PATH'):
        try:
            return Path(get_package_share_directory(package))
        except PackageNotFoundError:
            pass
    fallback = Path(sys.prefix) / 'share' / package
    if fallback.is_dir():
        return fallback
    msg = f'package {package!r} not found in AMENT_PREFIX_PATH or {sys.prefix}'
    raise BagError(msg)


@cache
def msg_text(type_name: str) -> str:
    """The verbatim text of the .msg file of ``type_name``."""
    package, name = split_type(type_name)
    path = share_directory(package) / 'msg' / f'{name}.msg'
    try:
        return path.read_bytes().decode('utf-8')
    except OSError as exc:
        msg = f'no message definition for {type_name!r}: {exc}'
        raise BagError(msg) from None


def field_type_of(line: str) -> str | None:
    """The base type of the field or constant on one .msg line (None for blank and comments).

    ``'float64[<=3] xs  # c'`` -> ``'float64'``; ``'string<=8 s'`` -> ``'string'``.
    """
    stripped = line.strip()
    if not stripped or stripped.startswith('#'):
        return None
    token = stripped.split(None, 1)[0]
    token = token.split('[', 1)[0]  # arrays: T[], T[N], T[<=N]
    return token.split('<=', 1)[0]  # bounded strings: string<=N


def dependencies(text: str, package: str) -> tuple[str, ...]:
    """Sorted, distinct ``pkg/Type`` names of the non-primitive field types in ``text``."""
    deps: set[str] = set()
    for line in text.splitlines():
        base = field_type_of(line)
        if base is None or base in PRIMITIVE_TYPES:
            continue
        if '/' in base:
            dep_pkg, dep_name = split_type(base)
        else:
            dep_pkg, dep_name = package, base
        deps.add(f'{dep_pkg}/{dep_name}')
    return tuple(sorted(deps))


@cache
def message_definition(type_name: str) -> str:
    """Concatenated ``ros2msg`` definition of ``type_name`` (``'pkg/msg/Type'``).

    Raises:
        BagError: the type name is malformed or a .msg file (of it or a dependency) is missing.
    """
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            msg = f'dependency depth exceeds {_MAX_DEPTH} resolving {type_name!r}'
            raise BagError(msg)
        text = msg_text(name)
        out = [text]
        for dep in dependencies(text, split_type(name)[0]):
            if dep not in seen:
                seen.add(dep)
                out.append(f'\n{SEPARATOR}\nMSG: {dep}\n')
                out.append(append(dep, depth - 1))
        return ''.join(out)

    return append(type_name, _MAX_DEPTH)


@cache
def type_hash(type_name: str) -> str:
    """``RIHS01_…`` type hash of ``type_name`` from its installed type description (.json).

    Returns '' if the type description is not installed. The recorder prefers the hash the
    publishers report (``get_publishers_info_by_topic``); this is the fallback.
    """
    package, name = split_type(type_name)
    try:
        path = share_directory(package) / 'msg' / f'{name}.json'
        data = json.loads(path.read_text())
    except (BagError, OSError, ValueError):
        return ''
    full = f'{package}/msg/{name}'
    for entry in data.get('type_hashes', []):
        if entry.get('type_name') == full:
            return str(entry.get('hash_string', ''))
    return ''


def message_class(type_name: str) -> type:
    """The Python message class of ``pkg/msg/Type`` (rosidl_runtime_py is not available)."""
    try:
        package, kind, name = type_name.split('/')
        return getattr(importlib.import_module(f'{package}.{kind}'), name)
    except (ValueError, ImportError, AttributeError) as exc:
        msg = f'message type {type_name!r} is not installed ({exc})'
        raise BagError(msg) from None
