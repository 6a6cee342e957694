"""RecorderNode in-process: what is published is what the bag holds (read back with rosbags),
QoS adaptation, late topics, filters, diagnostics; record -> replay -> re-record round trip."""

from __future__ import annotations

import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader

from wave_bringup.bag.msgdefs import message_class, type_hash
from wave_bringup.bag.reader import bag_info, read_messages
from wave_bringup.bag.replay import replay_bag
from wave_bringup.bag.samples import CONTRACT_TOPICS, SpinThread, contract_samples, plain, wait_for
from wave_bringup.recorder_node import RecorderNode
from wavecomp_common.contract import DATA_QOS

TICK_S = 0.02


def make_recorder(ctx: Any, out: Path, **params: Any) -> RecorderNode:
    defaults: dict[str, Any] = {
        'output_dir': str(out),
        'diagnostics_period_s': 60.0,
        'discovery_period_s': 0.05,
    }
    defaults.update(params)
    return RecorderNode(
        context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in defaults.items()]
    )


class Publishers:
    """One node with a publisher per contract topic."""

    def __init__(
        self, ctx: Any, topics: dict[str, str] = CONTRACT_TOPICS, qos: QoSProfile = DATA_QOS
    ) -> None:
        self.node = Node('sample_pub', context=ctx)
        self.pubs = {
            t: self.node.create_publisher(message_class(ty), t, qos) for t, ty in topics.items()
        }

    def publish_ticks(self, samples: list, tick_s: float) -> list[float]:
        """Publish tick by tick (one message per topic per tick) at ``tick_s``; wall times."""
        per_tick = len(self.pubs)
        times = []
        t0 = time.perf_counter()
        for i in range(0, len(samples), per_tick):
            target = t0 + (i // per_tick) * tick_s
            while time.perf_counter() < target:
                time.sleep(0.0005)
            for s in samples[i : i + per_tick]:
                self.pubs[s.topic].publish(s.msg)
                times.append(time.perf_counter())
        return times


def ready(rec: RecorderNode, topics: Any) -> bool:
    """The recorder's subscriptions have matched a publisher on every topic (nothing is lost)."""
    matched = rec.matched_publishers()
    return all(matched.get(t, 0) > 0 for t in topics)


def recorder_status(topic: str, data: bytes) -> bool:
    """A /diagnostics message a recorder published itself (it must not be in the bag)."""
    if topic != '/diagnostics':
        return False
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    return any(s.name == '/recorder' for s in deserialize_message(data, DiagnosticArray).status)


def read_bag(path: Path) -> dict[str, list[tuple[int, bytes, Any]]]:
    """{topic: [(log_time, raw, plain value)]} through rosbags' AnyReader (no recorder status)."""
    out: dict[str, list[tuple[int, bytes, Any]]] = defaultdict(list)
    with AnyReader([path]) as reader:
        for conn, t, raw in reader.messages():
            if not recorder_status(conn.topic, raw):
                out[conn.topic].append((t, raw, plain(reader.deserialize(raw, conn.msgtype))))
    return out


def test_records_every_contract_message(ros_context: Any, tmp_path: Path) -> None:
    samples = contract_samples(40, seed=1)
    pubs = Publishers(ros_context)
    rec = make_recorder(
        ros_context,
        tmp_path / 'bag',
        custom_data_json='{"config_hash": "abc123", "predictor": "ar", "seed": 4}',
    )
    with SpinThread(ros_context, rec):
        assert wait_for(lambda: ready(rec, CONTRACT_TOPICS), 10.0)
        pubs.publish_ticks(samples, 0.002)
        assert wait_for(
            lambda: all(rec.message_counts.get(t, 0) >= 40 for t in CONTRACT_TOPICS), 10.0
        ), rec.message_counts
        time.sleep(0.2)  # nothing more arrives
    rec.close()
    rec.destroy_node()
    got = read_bag(tmp_path / 'bag')
    for topic in CONTRACT_TOPICS:
        sent = [plain(s.msg) for s in samples if s.topic == topic]
        assert [v for _, _, v in got[topic]] == sent, topic
        times = [t for t, _, _ in got[topic]]
        assert times == sorted(times)
    info = bag_info(tmp_path / 'bag')
    assert {t.name: t.type for t in info.topics if t.name in CONTRACT_TOPICS} == CONTRACT_TOPICS
    # exact counts: nothing lost, and the recorder's own status is not recorded
    assert not any(recorder_status(m.topic, m.data) for m in read_messages(tmp_path / 'bag'))
    assert all(info.counts[t] == 40 for t in CONTRACT_TOPICS)
    assert info.message_count == sum(info.counts.values())
    assert info.custom_data == {'config_hash': 'abc123', 'predictor': 'ar', 'seed': '4'}
    top = info.topic('/deck/pose_true')
    assert top.type_description_hash == type_hash('geometry_msgs/msg/PoseStamped')
    assert [q['reliability'] for q in top.offered_qos_profiles] == ['reliable']
    assert [q['durability'] for q in top.offered_qos_profiles] == ['volatile']
    msgs = [m for m in read_messages(tmp_path / 'bag') if m.topic in CONTRACT_TOPICS]
    assert len(msgs) == len(samples)
    assert all(m.publish_time > 0 for m in msgs)  # DDS source timestamps


def test_latched_late_topics_and_filters(ros_context: Any, tmp_path: Path) -> None:
    node = Node('late_pub', context=ros_context)
    latched_qos = QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
    )
    from std_msgs.msg import String

    latched = node.create_publisher(String, '/config/latched', latched_qos)
    latched.publish(String(data='before the recorder'))
    skipped = node.create_publisher(String, '/skipped', 10)
    rec = make_recorder(ros_context, tmp_path / 'bag', exclude_topics=['/skipped'])
    only = make_recorder(ros_context, tmp_path / 'only', topics=['late/topic'], bag_name='only_bag')
    with SpinThread(ros_context, rec, only):
        assert wait_for(lambda: rec.message_counts.get('/config/latched', 0) == 1, 10.0)
        late = node.create_publisher(String, 'late/topic', DATA_QOS)
        assert wait_for(lambda: ready(rec, ['/late/topic']) and ready(only, ['/late/topic']), 10.0)
        for i in range(5):
            late.publish(String(data=f'late {i}'))
            skipped.publish(String(data='x'))
        assert wait_for(
            lambda: (
                rec.message_counts.get('/late/topic', 0) == 5
                and only.message_counts.get('/late/topic', 0) == 5
            ),
            10.0,
        )
    for r in (rec, only):
        r.close()
        r.destroy_node()
    got = read_bag(tmp_path / 'bag')
    assert [v['data'] for _, _, v in got['/config/latched']] == ['before the recorder']
    assert [v['data'] for _, _, v in got['/late/topic']] == [f'late {i}' for i in range(5)]
    assert '/skipped' not in got and '/skipped' not in bag_info(tmp_path / 'bag').counts
    info = bag_info(tmp_path / 'bag')
    assert [q['durability'] for q in info.topic('/config/latched').offered_qos_profiles] == [
        'transient_local'
    ]
    assert bag_info(tmp_path / 'only').counts == {'/late/topic': 5}
    assert (tmp_path / 'only' / 'only_bag_0.mcap').is_file()


def test_diagnostics_report_subscriptions(ros_context: Any, tmp_path: Path) -> None:
    from diagnostic_msgs.msg import DiagnosticArray

    node = Node('diag_listener', context=ros_context)
    seen: list[dict[str, str]] = []
    node.create_subscription(
        DiagnosticArray,
        '/diagnostics',
        lambda m: seen.extend(
            {kv.key: kv.value for kv in s.values} for s in m.status if s.name == '/recorder'
        ),
        10,
    )
    rec = make_recorder(ros_context, tmp_path / 'bag', diagnostics_period_s=0.1)
    with SpinThread(ros_context, rec, node):
        assert wait_for(lambda: any(int(d.get('subscribed_topics', 0)) >= 1 for d in seen), 10.0)
    rec.close()
    last = seen[-1]
    assert last['bag'] == str(tmp_path / 'bag') and 'write_errors' in last
    assert '/diagnostics' in last['subscribed'].split(',')
    assert (tmp_path / 'bag' / 'metadata.yaml').is_file()


def test_round_trip_record_replay_rerecord(ros_context: Any, tmp_path: Path) -> None:
    """Bytes identical, and the relative timing kept within one tick (20 ms), after replay."""
    samples = contract_samples(40, seed=2)
    pubs = Publishers(ros_context)
    topics = list(CONTRACT_TOPICS)
    first = make_recorder(ros_context, tmp_path / 'a', topics=topics)
    with SpinThread(ros_context, first):
        assert wait_for(lambda: ready(first, topics), 10.0)
        pubs.publish_ticks(samples, TICK_S)
        assert wait_for(lambda: sum(first.message_counts.values()) >= len(samples), 10.0)
    first.close()
    first.destroy_node()
    pubs.node.destroy_node()

    second = make_recorder(ros_context, tmp_path / 'b', topics=topics)
    replayer = Node('replayer', context=ros_context)
    with SpinThread(ros_context, second):
        stats = replay_bag(
            replayer,
            str(tmp_path / 'a'),
            wait_for_subscribers_s=10.0,
            ready=lambda: ready(second, topics),
        )
        assert stats.messages == len(samples)
        assert wait_for(lambda: sum(second.message_counts.values()) >= len(samples), 10.0)
        time.sleep(0.2)
    second.close()
    second.destroy_node()
    replayer.destroy_node()

    # b is a, byte for byte (and neither holds a recorder's own status)
    a = list(read_messages(tmp_path / 'a'))
    b = list(read_messages(tmp_path / 'b'))
    assert len(a) == len(b) == len(samples)
    for topic in topics:
        assert [m.data for m in a if m.topic == topic] == [m.data for m in b if m.topic == topic]
    # same relative timing: message i of a topic keeps its offset (anchored at the median
    # offset, so one late first delivery does not shift the rest)
    pairs = list(
        zip(
            sorted(a, key=lambda m: (m.topic, m.log_time)),
            sorted(b, key=lambda m: (m.topic, m.log_time)),
        )
    )
    shift = sorted(y.log_time - x.log_time for x, y in pairs)[len(pairs) // 2]
    devs = sorted(abs(y.log_time - x.log_time - shift) for x, y in pairs)
    # receive times carry the receiving executor's scheduling: on a loaded 2-core machine many
    # deliveries come late (measured beside two graph runs: median 3.5 ms, 90th percentile
    # 12-24 ms, worst 31-68 ms). The replay keeps the recorded timing if the median message
    # keeps its offset within one tick (20 ms); a replay that ignored the timing (all at once,
    # or at another rate) moves the median by a whole run's length.
    assert devs[len(devs) // 2] <= 20_000_000, devs[len(devs) // 2]
    assert bag_info(tmp_path / 'b').counts == dict.fromkeys(topics, 40)


@pytest.mark.parametrize('clock', [True, False])
def test_replay_clock_remap_start_rate(ros_context: Any, tmp_path: Path, clock: bool) -> None:
    from wave_bringup.bag.samples import cdr
    from wave_bringup.bag.writer import BagWriter

    samples = contract_samples(
        10,
        seed=5,
        topics={
            '/clock': 'rosgraph_msgs/msg/Clock',
            '/deck/pose_true': 'geometry_msgs/msg/PoseStamped',
        },
    )
    with BagWriter(tmp_path / 'src') as w:
        w.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        w.add_topic('/deck/pose_true', 'geometry_msgs/msg/PoseStamped')
        for i, s in enumerate(samples):
            w.write(s.topic, cdr(s), 5_000_000_000 + (i // 2) * 100_000_000 + (i % 2) * 1000)
    rec = make_recorder(ros_context, tmp_path / 'out', topics=['/clock', '/pose'])
    node = Node('replayer', context=ros_context)
    with SpinThread(ros_context, rec):
        t0 = time.perf_counter()
        stats = replay_bag(
            node,
            str(tmp_path / 'src'),
            clock=clock,
            rate=4.0,
            start_s=0.2,
            remap={'/deck/pose_true': '/pose'},
            wait_for_subscribers_s=10.0,
            ready=lambda: ready(rec, ['/clock', '/pose']),
        )
        wall = time.perf_counter() - t0
        n_pose = 8  # ticks 2..9 (start 0.2 s in)
        assert stats.counts['/deck/pose_true'] == n_pose
        assert wait_for(lambda: rec.message_counts.get('/pose', 0) == n_pose, 3.0), (
            rec.message_counts
        )
        assert wait_for(lambda: rec.message_counts.get('/clock', 0) == n_pose, 10.0)
    rec.close()
    assert 0.9 * 0.7 / 4.0 <= wall < 5.0  # 0.7 s of bag at rate 4 (+ discovery)
    from rclpy.serialization import deserialize_message
    from rosgraph_msgs.msg import Clock

    values = [
        deserialize_message(m.data, Clock).clock
        for m in read_messages(tmp_path / 'out', topics=['/clock'])
    ]
    ns = [v.sec * 10**9 + v.nanosec for v in values]
    if clock:  # the message times of the bag (not its recorded /clock)
        assert ns == [5_000_000_000 + k * 100_000_000 + 1000 for k in range(2, 10)]
    else:  # the recorded /clock, replayed as a topic
        assert ns == [k * 20_000_000 for k in range(2, 10)]


def test_log_time_is_sim_time(ros_context: Any, tmp_path: Path) -> None:
    """With use_sim_time the log time is the /clock time (0 before the first /clock)."""
    from geometry_msgs.msg import PoseStamped
    from rosgraph_msgs.msg import Clock

    from wavecomp_common.contract import CLOCK_QOS
    from wavecomp_common.time_utils import ns_to_stamp

    node = Node('sim', context=ros_context)
    clock_pub = node.create_publisher(Clock, '/clock', CLOCK_QOS)
    pose_pub = node.create_publisher(PoseStamped, 'deck/pose_true', DATA_QOS)
    rec = make_recorder(
        ros_context, tmp_path / 'bag', topics=['/clock', '/deck/pose_true'], use_sim_time=True
    )
    ticks = [1_000_000_000 + k * 20_000_000 for k in range(10)]
    with SpinThread(ros_context, rec):
        assert wait_for(
            lambda: (
                ready(rec, ['/clock', '/deck/pose_true'])
                and clock_pub.get_subscription_count() >= 2
            ),
            10.0,
        )  # + the time source
        pose_pub.publish(PoseStamped())  # before any /clock
        assert wait_for(lambda: rec.message_counts.get('/deck/pose_true') == 1, 10.0)
        for k, t in enumerate(ticks):  # lockstep: the next tick after the last is recorded
            clock_pub.publish(Clock(clock=ns_to_stamp(t)))
            assert wait_for(lambda t=t: rec.get_clock().now().nanoseconds == t, 10.0)
            msg = PoseStamped()
            ns_to_stamp(t, msg.header.stamp)
            pose_pub.publish(msg)
            assert wait_for(lambda k=k: rec.message_counts.get('/deck/pose_true') == k + 2, 10.0)
    rec.close()
    poses = list(read_messages(tmp_path / 'bag', topics=['/deck/pose_true']))
    assert [m.log_time for m in poses] == [0, *ticks]
    assert bag_info(tmp_path / 'bag').start_ns == 0
