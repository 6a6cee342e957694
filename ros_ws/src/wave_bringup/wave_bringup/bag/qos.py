"""QoS profiles in rosbag2's version-9 form, and their conversion to and from rclpy.

rosbag2 (metadata version 9) stores the QoS offered by a topic's publishers as a list of mappings
with string enums, durations as ``{sec, nsec}``::

    - history: unknown           # what DDS discovery reports for a remote publisher
      depth: 0
      reliability: reliable
      durability: volatile
      deadline: {sec: 9223372036, nsec: 854775807}   # infinite
      lifespan: {sec: 9223372036, nsec: 854775807}
      liveliness: automatic
      liveliness_lease_duration: {sec: 9223372036, nsec: 854775807}
      avoid_ros_namespace_conventions: false

``metadata.yaml`` holds that list as a YAML sequence; the MCAP channel metadata
``offered_qos_profiles`` holds the same list dumped to a YAML string.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import yaml

from .errors import BagError

if TYPE_CHECKING:
    from rclpy.qos import QoSProfile

QosDict = dict[str, Any]

INFINITE_NS = 2**63 - 1
_INFINITE = {'sec': INFINITE_NS // 10**9, 'nsec': INFINITE_NS % 10**9}
# "infinite" as Foxy-era RMW implementations wrote it (rosbag2 maps these to infinite too).
_FOXY_INFINITE = {(0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF), (9223372036, 854775807)}
KEYS = (
    'history',
    'depth',
    'reliability',
    'durability',
    'deadline',
    'lifespan',
    'liveliness',
    'liveliness_lease_duration',
    'avoid_ros_namespace_conventions',
)
_ENUMS = {
    'history': ('system_default', 'keep_last', 'keep_all', 'unknown'),
    'reliability': ('system_default', 'reliable', 'best_effort', 'unknown', 'best_available'),
    'durability': ('system_default', 'transient_local', 'volatile', 'unknown', 'best_available'),
    'liveliness': (
        'system_default',
        'automatic',
        'manual_by_node',
        'manual_by_topic',
        'unknown',
        'best_available',
    ),
}


def _time(ns: int) -> dict[str, int]:
    if ns >= INFINITE_NS:
        return dict(_INFINITE)
    return {'sec': ns // 10**9, 'nsec': ns % 10**9}


def _ns(value: Mapping[str, Any]) -> int:
    sec, nsec = int(value['sec']), int(value['nsec'])
    if (sec, nsec) in _FOXY_INFINITE:
        return INFINITE_NS
    return sec * 10**9 + nsec


def qos_to_dict(profile: QoSProfile) -> QosDict:
    """One rclpy QoS profile (e.g. a publisher's, from the graph) -> version-9 mapping."""
    return {
        'history': profile.history.name.lower(),
        'depth': int(profile.depth),
        'reliability': profile.reliability.name.lower(),
        'durability': profile.durability.name.lower(),
        'deadline': _time(profile.deadline.nanoseconds),
        'lifespan': _time(profile.lifespan.nanoseconds),
        'liveliness': profile.liveliness.name.lower(),
        'liveliness_lease_duration': _time(profile.liveliness_lease_duration.nanoseconds),
        'avoid_ros_namespace_conventions': bool(profile.avoid_ros_namespace_conventions),
    }


def _enum(key: str, value: Any) -> str:
    """Normalise a policy value: version-9 string, or a pre-9 integer enum."""
    names = _ENUMS[key]
    if isinstance(value, bool):
        msg = f'QoS {key}: invalid value {value!r}'
        raise BagError(msg)
    if isinstance(value, int):  # pre-v9 bags: the rmw enum value (same order as the names)
        return names[value] if 0 <= value < len(names) else 'unknown'
    text = str(value).lower()
    return text if text in names else 'unknown'


def normalize(item: Mapping[str, Any]) -> QosDict:
    """Check one QoS mapping (v9 strings or pre-v9 integers) and return it in v9 form."""
    try:
        return {
            'history': _enum('history', item['history']),
            'depth': int(item['depth']),
            'reliability': _enum('reliability', item['reliability']),
            'durability': _enum('durability', item['durability']),
            'deadline': _time(_ns(item['deadline'])),
            'lifespan': _time(_ns(item['lifespan'])),
            'liveliness': _enum('liveliness', item['liveliness']),
            'liveliness_lease_duration': _time(_ns(item['liveliness_lease_duration'])),
            'avoid_ros_namespace_conventions': bool(item['avoid_ros_namespace_conventions']),
        }
    except (KeyError, TypeError, ValueError) as exc:
        msg = f'invalid QoS profile {dict(item)!r}: {exc!r}'
        raise BagError(msg) from None


def parse_qos(profiles: str | Sequence[Mapping[str, Any]] | None) -> list[QosDict]:
    """A YAML string or a list of mappings -> list of version-9 QoS mappings."""
    if profiles is None or profiles == '':
        return []
    if isinstance(profiles, str):
        try:
            loaded = yaml.safe_load(profiles)
        except yaml.YAMLError as exc:
            msg = f'offered_qos_profiles is not YAML: {exc}'
            raise BagError(msg) from None
        if loaded is None:
            return []
        if not isinstance(loaded, list):
            msg = f'offered_qos_profiles must be a YAML list, got {type(loaded).__name__}'
            raise BagError(msg)
        profiles = loaded
    return [normalize(p) for p in profiles]


def dump_qos(profiles: Sequence[Mapping[str, Any]]) -> str:
    """List of QoS mappings -> YAML string (the MCAP channel metadata form; ``[]`` if empty)."""
    items = [normalize(p) for p in profiles]
    if not items:
        return '[]'
    return yaml.safe_dump(items, sort_keys=False, default_flow_style=False).rstrip('\n')


def qos_from_dict(item: Mapping[str, Any], default_depth: int = 1000) -> QoSProfile:
    """A recorded QoS mapping -> rclpy QoSProfile for a replay publisher.

    History is not part of QoS compatibility and discovery reports it as ``unknown``: the
    profile keeps the last ``depth`` (or ``default_depth`` if the recorded depth is 0).
    ``unknown``/``system_default`` reliability and durability become reliable/volatile.
    """
    from rclpy.duration import Duration, Infinite  # lazy: the bag package imports without rclpy
    from rclpy.qos import (  # lazy: rclpy (as above)
        DurabilityPolicy,
        HistoryPolicy,
        LivelinessPolicy,
        QoSProfile,
        ReliabilityPolicy,
    )

    q = normalize(item)

    def duration(value: Mapping[str, int]) -> Duration:
        ns = _ns(value)
        return Infinite if ns >= INFINITE_NS else Duration(nanoseconds=ns)

    reliability = {
        'reliable': ReliabilityPolicy.RELIABLE,
        'best_effort': ReliabilityPolicy.BEST_EFFORT,
    }.get(q['reliability'], ReliabilityPolicy.RELIABLE)
    durability = {
        'transient_local': DurabilityPolicy.TRANSIENT_LOCAL,
        'volatile': DurabilityPolicy.VOLATILE,
    }.get(q['durability'], DurabilityPolicy.VOLATILE)
    liveliness = {
        'automatic': LivelinessPolicy.AUTOMATIC,
        'manual_by_topic': LivelinessPolicy.MANUAL_BY_TOPIC,
    }.get(q['liveliness'], LivelinessPolicy.SYSTEM_DEFAULT)
    depth = q['depth'] if q['history'] == 'keep_last' and q['depth'] > 0 else default_depth
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=reliability,
        durability=durability,
        deadline=duration(q['deadline']),
        lifespan=duration(q['lifespan']),
        liveliness=liveliness,
        liveliness_lease_duration=duration(q['liveliness_lease_duration']),
        avoid_ros_namespace_conventions=q['avoid_ros_namespace_conventions'],
    )


def adapt_offer(profiles: Sequence[Mapping[str, Any]], default_depth: int = 1000) -> QoSProfile:
    """One publisher profile that offers what the recorded publishers offered.

    If all recorded profiles agree on the policies that matter for compatibility (reliability,
    durability, deadline, liveliness, lease), that profile; otherwise rclpy's default
    (reliable, volatile), as ``ros2 bag play`` falls back to.
    """
    from rclpy.qos import QoSProfile  # lazy: rclpy (as above)

    items = [normalize(p) for p in profiles]
    keys = ('reliability', 'durability', 'deadline', 'liveliness', 'liveliness_lease_duration')
    if items and all(all(p[k] == items[0][k] for k in keys) for p in items[1:]):
        return qos_from_dict(items[0], default_depth)
    return QoSProfile(depth=default_depth)


def adapt_request(profiles: Sequence[Mapping[str, Any]], depth: int = 1000) -> QoSProfile:
    """A subscription profile compatible with every offered profile (rosbag2's recorder rule).

    Reliable if all publishers are reliable, else best effort; transient local if all are,
    else volatile; keep-last ``depth`` (deep enough that a busy executor loses nothing).
    """
    from rclpy.qos import (  # lazy: rclpy (as above)
        DurabilityPolicy,
        HistoryPolicy,
        QoSProfile,
        ReliabilityPolicy,
    )

    items = [normalize(p) for p in profiles]
    reliable = bool(items) and all(p['reliability'] == 'reliable' for p in items)
    latched = bool(items) and all(p['durability'] == 'transient_local' for p in items)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )
