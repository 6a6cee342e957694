"""message_definition(): the concatenated .msg text rosbag2_storage_mcap writes, checked with
two independent parsers (rosbags, mcap_ros2) and against the installed RIHS01 type hashes."""

from __future__ import annotations

import re

import pytest
from mcap_ros2._dynamic import generate_dynamic
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.msg import get_types_from_msg

from wave_bringup.bag.errors import BagError
from wave_bringup.bag.msgdefs import (
    SEPARATOR,
    dependencies,
    field_type_of,
    message_definition,
    msg_text,
    type_hash,
)
from wave_bringup.bag.samples import CONTRACT_TOPICS

TYPES = sorted(
    set(CONTRACT_TOPICS.values())
    | {
        'rcl_interfaces/msg/Log',
        'rcl_interfaces/msg/ParameterEvent',
        'visualization_msgs/msg/MarkerArray',
    }
)


def sections(text: str) -> list[tuple[str, str]]:
    """[(name, body)] of a concatenated definition (the root first, name '')."""
    parts = text.split(f'\n{SEPARATOR}\n')
    out = [('', parts[0])]
    for part in parts[1:]:
        head, _, body = part.partition('\n')
        assert head.startswith('MSG: '), head
        out.append((head[5:], body))
    return out


@pytest.mark.parametrize('type_name', TYPES)
def test_structure_matches_rosbag2(type_name: str) -> None:
    text = message_definition(type_name)
    secs = sections(text)
    assert secs[0][1] == msg_text(type_name)  # root verbatim, first
    names = [n for n, _ in secs[1:]]
    assert len(names) == len(set(names))  # each dependency once
    for name, body in secs[1:]:
        assert re.fullmatch(r'[a-z_]+/[A-Z][A-Za-z0-9]*', name)
        assert body == msg_text(name)
    # depth-first, dependencies of each definition in sorted order (rosbag2's std::set)
    expected: list[str] = []

    def walk(name: str) -> None:
        for dep in dependencies(msg_text(name), name.split('/')[0]):
            if dep not in expected:
                expected.append(dep)
                walk(dep)

    walk(type_name)
    assert names == expected


def test_pose_stamped_exact() -> None:
    text = message_definition('geometry_msgs/msg/PoseStamped')
    names = [n for n, _ in sections(text)[1:]]
    assert names == [
        'geometry_msgs/Pose',
        'geometry_msgs/Point',
        'geometry_msgs/Quaternion',
        'std_msgs/Header',
        'builtin_interfaces/Time',
    ]
    assert text.count('=' * 80) == 5 and '=' * 81 not in text


@pytest.mark.parametrize('type_name', TYPES)
def test_rosbags_parses_and_hash_matches(type_name: str) -> None:
    """rosbags parses every section; the RIHS01 hash of the parsed types equals the installed one."""
    store = get_typestore(Stores.EMPTY)
    types = {}
    for name, body in sections(message_definition(type_name)):
        full = type_name if not name else '{}/msg/{}'.format(*name.split('/'))
        types.update(get_types_from_msg(body, full))
    store.register(types)
    assert store.hash_rihs01(type_name) == type_hash(type_name)
    assert type_hash(type_name).startswith('RIHS01_')


@pytest.mark.parametrize('type_name', TYPES)
def test_mcap_ros2_decoder_parses(type_name: str) -> None:
    decoders = generate_dynamic(type_name, message_definition(type_name))
    assert type_name in decoders


def test_rosbags_store_agrees_on_field_layout() -> None:
    """Our text of Path parses to the same fields as rosbags' bundled Jazzy store."""
    ours = get_typestore(Stores.EMPTY)
    t = {}
    for name, body in sections(message_definition('nav_msgs/msg/Path')):
        full = 'nav_msgs/msg/Path' if not name else '{}/msg/{}'.format(*name.split('/'))
        t.update(get_types_from_msg(body, full))
    ours.register(t)
    ref = get_typestore(Stores.ROS2_JAZZY)
    for name in t:
        assert ours.fielddefs[name] == ref.fielddefs[name], name


@pytest.mark.parametrize(
    ('line', 'base'),
    [
        ('float64[] positions', 'float64'),
        ('float64[36] covariance', 'float64'),
        ('int32[<=5] xs', 'int32'),
        ('string<=10 name', 'string'),
        ('string<=8[<=3] ns', 'string'),
        ('byte OK=0', 'byte'),
        ('  Pose pose  # comment', 'Pose'),
        ('# Header header', None),
        ('', None),
        ('uint8 x 7', 'uint8'),
        ('builtin_interfaces/Time stamp', 'builtin_interfaces/Time'),
    ],
)
def test_field_type_of(line: str, base: str | None) -> None:
    assert field_type_of(line) == base


def test_dependencies_resolve_package_and_skip_primitives() -> None:
    text = 'Header h\nstd_msgs/ColorRGBA c\nPoint[<=4] ps\nstring<=3 s\nwstring w\nint8 K=1\n'
    assert dependencies(text, 'geometry_msgs') == (
        'geometry_msgs/Header',
        'geometry_msgs/Point',
        'std_msgs/ColorRGBA',
    )


@pytest.mark.parametrize(
    'bad', ['PoseStamped', 'geometry_msgs/msg/NoSuchType', 'nopkg_x/msg/T', 'a/b/c/d']
)
def test_errors(bad: str) -> None:
    with pytest.raises(BagError):
        message_definition(bad)
