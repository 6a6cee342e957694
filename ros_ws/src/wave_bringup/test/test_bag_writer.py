"""BagWriter / reader / recover without a ROS graph, checked with rosbags and the mcap reader."""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import StreamReader
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader as Rosbag2Reader

from wave_bringup.bag.errors import BagError
from wave_bringup.bag.msgdefs import message_definition, type_hash
from wave_bringup.bag.qos import (
    adapt_offer,
    adapt_request,
    dump_qos,
    parse_qos,
    qos_from_dict,
    qos_to_dict,
)
from wave_bringup.bag.reader import (
    bag_info,
    format_info,
    needs_recovery,
    read_messages,
    recover,
    recover_bag,
)
from wave_bringup.bag.samples import CONTRACT_TOPICS, cdr, contract_samples, plain
from wave_bringup.bag.writer import BagWriter

INF = {'sec': 9223372036, 'nsec': 854775807}
#: what discovery reports for a reliable volatile publisher (Jazzy, Fast DDS)
OFFERED = {
    'history': 'unknown',
    'depth': 0,
    'reliability': 'reliable',
    'durability': 'volatile',
    'deadline': INF,
    'lifespan': INF,
    'liveliness': 'automatic',
    'liveliness_lease_duration': INF,
    'avoid_ros_namespace_conventions': False,
}
CUSTOM = {'config_hash': 'c0ffee', 'predictor': 'fft_kalman', 'seed': '7'}


def write_bag(directory: Path, ticks: int = 20, **kwargs: object) -> list:
    samples = contract_samples(ticks, seed=3)
    with BagWriter(directory, 'run1', custom_data=CUSTOM, **kwargs) as w:
        for topic, type_name in CONTRACT_TOPICS.items():
            w.add_topic(topic, type_name, [OFFERED], type_hash(type_name))
        for i, s in enumerate(samples):
            w.write(s.topic, cdr(s), 1_000_000_000 + i * 1_000_000, 5_000_000_000 + i)
    return samples


def test_rosbags_reads_every_message(tmp_path: Path) -> None:
    samples = write_bag(tmp_path / 'run1')
    with AnyReader([tmp_path / 'run1']) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == CONTRACT_TOPICS
        assert {c.topic: c.msgcount for c in reader.connections} == dict.fromkeys(
            CONTRACT_TOPICS, 20
        )
        got = [
            (c.topic, plain(reader.deserialize(raw, c.msgtype)), t)
            for c, t, raw in reader.messages()
        ]
    assert [(s.topic, plain(s.msg)) for s in samples] == [(t, v) for t, v, _ in got]
    assert [t for *_, t in got] == [1_000_000_000 + i * 1_000_000 for i in range(len(samples))]


def test_metadata_yaml_is_complete_v9(tmp_path: Path) -> None:
    write_bag(tmp_path / 'run1')
    meta = yaml.safe_load((tmp_path / 'run1' / 'metadata.yaml').read_text())
    info = meta['rosbag2_bagfile_information']
    assert list(info) == [
        'version',
        'storage_identifier',
        'duration',
        'starting_time',
        'message_count',
        'topics_with_message_count',
        'compression_format',
        'compression_mode',
        'relative_file_paths',
        'files',
        'custom_data',
        'ros_distro',
    ]
    n = 20 * len(CONTRACT_TOPICS)
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['message_count'] == n
    assert info['starting_time'] == {'nanoseconds_since_epoch': 1_000_000_000}
    assert info['duration'] == {'nanoseconds': (n - 1) * 1_000_000}
    assert info['compression_format'] == '' and info['compression_mode'] == ''
    assert info['relative_file_paths'] == ['run1_0.mcap']
    assert info['files'] == [
        {
            'path': 'run1_0.mcap',
            'starting_time': {'nanoseconds_since_epoch': 1_000_000_000},
            'duration': {'nanoseconds': (n - 1) * 1_000_000},
            'message_count': n,
        }
    ]
    assert info['custom_data'] == CUSTOM and info['ros_distro'] == 'jazzy'
    assert sum(t['message_count'] for t in info['topics_with_message_count']) == n
    for t in info['topics_with_message_count']:
        md = t['topic_metadata']
        assert list(md) == [
            'name',
            'type',
            'serialization_format',
            'offered_qos_profiles',
            'type_description_hash',
        ]
        assert md['type'] == CONTRACT_TOPICS[md['name']] and md['serialization_format'] == 'cdr'
        assert md['offered_qos_profiles'] == [OFFERED]  # v9: a YAML list, string enums
        assert md['type_description_hash'] == type_hash(md['type'])
    # the rosbag2 reader of rosbags accepts it
    with Rosbag2Reader(tmp_path / 'run1') as r:
        assert r.message_count == n and r.ros_distro == 'jazzy' and r.compression_format is None
        assert {c.topic: c.msgcount for c in r.connections} == dict.fromkeys(CONTRACT_TOPICS, 20)


def test_mcap_layout_is_rosbag2_storage_mcap(tmp_path: Path) -> None:
    write_bag(tmp_path / 'run1')
    with (tmp_path / 'run1' / 'run1_0.mcap').open('rb') as f:
        reader = make_reader(f, validate_crcs=True)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == 20 * len(CONTRACT_TOPICS)
        assert summary.chunk_indexes and all(c.compression == 'zstd' for c in summary.chunk_indexes)
        for ch in summary.channels.values():
            schema = summary.schemas[ch.schema_id]
            assert schema.name == CONTRACT_TOPICS[ch.topic] and schema.encoding == 'ros2msg'
            assert schema.data.decode() == message_definition(schema.name)
            assert ch.message_encoding == 'cdr'
            assert set(ch.metadata) == {'offered_qos_profiles', 'topic_type_hash'}
            assert parse_qos(ch.metadata['offered_qos_profiles']) == [OFFERED]
            assert ch.metadata['offered_qos_profiles'].startswith(
                '- history: unknown\n  depth: 0\n'
            )
            assert ch.metadata['topic_type_hash'] == type_hash(schema.name)
        records = {m.name: m.metadata for m in reader.iter_metadata()}
    serialized = yaml.safe_load(records['rosbag2']['serialized_metadata'])
    on_disk = yaml.safe_load((tmp_path / 'run1' / 'metadata.yaml').read_text())
    assert serialized == on_disk['rosbag2_bagfile_information']


def test_time_based_flush_writes_chunks(tmp_path: Path) -> None:
    w = BagWriter(tmp_path / 'b', chunk_size=1 << 30, flush_period_s=0.05)
    w.add_topic('/p', 'geometry_msgs/msg/PoseStamped', [OFFERED])
    data = cdr(contract_samples(1)[2])
    for i in range(5):
        w.write('/p', data, i)
        time.sleep(0.06)
        assert w.flush_if_due() or i >= 0  # written on write() or here
    size_open = os.path.getsize(w.path)
    n_chunks = sum(isinstance(r, Chunk) for r in _records_until_error(w.path))
    assert n_chunks >= 4 and size_open > 5 * len(data)
    w.close()


def test_size_based_chunks(tmp_path: Path) -> None:
    w = BagWriter(tmp_path / 'b', chunk_size=4096, flush_period_s=60.0)
    w.add_topic('/p', 'nav_msgs/msg/Path', [OFFERED])
    data = cdr(contract_samples(1, path_len=20)[5])
    for i in range(50):
        w.write('/p', data, i)
    chunks = [r for r in _records_until_error(w.path) if isinstance(r, Chunk)]
    # a chunk is closed as soon as it holds >= chunk_size bytes: never much more
    assert all(4096 <= c.uncompressed_size <= 4096 + len(data) + 64 for c in chunks)
    assert len(chunks) >= (50 * len(data)) // (4096 + len(data) + 64)
    w.close()


def _records_until_error(path: Path) -> list:
    out = []
    with path.open('rb') as f:
        try:
            for r in StreamReader(f, emit_chunks=True, validate_crcs=True).records:
                out.append(r)
        except Exception:  # noqa: BLE001 - an open file ends mid-way
            pass
    return out


def test_writer_errors(tmp_path: Path) -> None:
    with BagWriter(tmp_path / 'b') as w:
        w.add_topic('/p', 'geometry_msgs/msg/PoseStamped')
        w.add_topic('/p', 'geometry_msgs/msg/PoseStamped')  # idempotent
        with pytest.raises(BagError, match='already has type'):
            w.add_topic('/p', 'nav_msgs/msg/Path')
        with pytest.raises(BagError, match='unknown topic'):
            w.write('/q', b'', 0)
        with pytest.raises(BagError, match='>= 0'):
            w.write('/p', b'', -1)
    with pytest.raises(BagError, match='refusing to overwrite'):
        BagWriter(tmp_path / 'b')
    with pytest.raises(BagError, match='closed'):
        w.write('/p', b'', 0)
    BagWriter(tmp_path / 'b', overwrite=True).close()


def test_empty_bag(tmp_path: Path) -> None:
    BagWriter(tmp_path / 'e').close()
    info = bag_info(tmp_path / 'e')
    assert info.message_count == 0 and info.topics == ()
    with Rosbag2Reader(tmp_path / 'e') as r:
        assert r.message_count == 0
    assert 'Messages:          0' in format_info(info)


def test_bag_info_and_read_messages(tmp_path: Path) -> None:
    samples = write_bag(tmp_path / 'run1')
    info = bag_info(tmp_path / 'run1')
    assert info.counts == dict.fromkeys(CONTRACT_TOPICS, 20)
    assert info.custom_data == CUSTOM and info.ros_distro == 'jazzy'
    assert info.size_bytes == (tmp_path / 'run1' / 'run1_0.mcap').stat().st_size
    text = format_info(info)
    for topic, type_name in CONTRACT_TOPICS.items():
        assert f'Topic: {topic} ' in text and type_name in text
    assert 'Messages:          200' in text and 'Duration:          0.199000000s' in text
    assert 'Serialization Format: cdr' in text and 'Storage id:        mcap' in text
    # summary-only view (bare .mcap) agrees with metadata.yaml
    bare = bag_info(tmp_path / 'run1' / 'run1_0.mcap')
    assert bare.counts == info.counts and bare.start_ns == info.start_ns
    assert bare.duration_ns == info.duration_ns and bare.custom_data == CUSTOM
    msgs = list(read_messages(tmp_path / 'run1'))
    assert [m.data for m in msgs] == [cdr(s) for s in samples]
    assert [m.publish_time for m in msgs] == [5_000_000_000 + i for i in range(len(samples))]
    only = list(read_messages(tmp_path / 'run1', topics=['/clock'], start_ns=1_100_000_000))
    assert {m.topic for m in only} == {'/clock'} and all(m.log_time >= 1_100_000_000 for m in only)


def test_qos_conversions() -> None:
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    from wavecomp_common.contract import DATA_QOS

    d = qos_to_dict(DATA_QOS)
    assert d['history'] == 'keep_last' and d['depth'] == 100 and d['reliability'] == 'reliable'
    assert parse_qos(dump_qos([d])) == [d] == parse_qos([d])
    assert dump_qos([]) == '[]' and parse_qos('[]') == [] and parse_qos('') == []
    # pre-v9 integer enums are understood
    old = dict(OFFERED, history=3, reliability=2, durability=1, liveliness=1)
    assert parse_qos([old])[0]['reliability'] == 'best_effort'
    assert parse_qos([old])[0]['durability'] == 'transient_local'
    q = qos_from_dict(OFFERED)
    assert q.reliability == ReliabilityPolicy.RELIABLE and q.depth == 1000
    assert adapt_offer([OFFERED, OFFERED]).durability == DurabilityPolicy.VOLATILE
    latched = dict(OFFERED, durability='transient_local')
    assert adapt_request([latched]).durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert adapt_request([latched, OFFERED]).durability == DurabilityPolicy.VOLATILE
    assert (
        adapt_request([OFFERED, dict(OFFERED, reliability='best_effort')]).reliability
        == ReliabilityPolicy.BEST_EFFORT
    )
    with pytest.raises(BagError):
        parse_qos('- {history: keep_last}')


def _complete_chunk_messages(data: bytes, cut: int) -> int:
    """Messages in chunks that end at or before byte ``cut`` (independent of recover())."""
    n = 0
    with_open = _records_from_bytes(data[:cut])
    for r in with_open:
        if isinstance(r, Chunk):
            from mcap.stream_reader import breakup_chunk

            n += sum(type(x).__name__ == 'Message' for x in breakup_chunk(r))
    return n


def _records_from_bytes(data: bytes) -> list:
    import io

    out = []
    try:
        for r in StreamReader(io.BytesIO(data), emit_chunks=True, validate_crcs=True).records:
            out.append(r)
    except Exception:  # noqa: BLE001 - truncated on purpose
        pass
    return out


@pytest.mark.parametrize('fraction', [0.3, 0.55, 0.8, 0.97])
def test_recover_truncated_file(tmp_path: Path, fraction: float) -> None:
    src = tmp_path / 'full'
    samples = write_bag(src, ticks=60, chunk_size=8 * 1024)
    data = (src / 'run1_0.mcap').read_bytes()
    cut = int(len(data) * fraction)
    bag = tmp_path / 'killed'
    bag.mkdir()
    (bag / 'killed_0.mcap').write_bytes(data[:cut])
    with pytest.raises(BagError, match='recover'):
        bag_info(bag)
    assert needs_recovery(bag) and not needs_recovery(src)
    expected = _complete_chunk_messages(data, cut)
    assert expected > 0
    result = recover_bag(bag)
    assert result.truncated and result.messages == expected
    assert (bag / 'killed_0.mcap.truncated').read_bytes() == data[:cut]
    with AnyReader([bag]) as reader:
        got = [raw for _, _, raw in reader.messages()]
        assert reader.message_count == expected
    assert got == [cdr(s) for s in samples[:expected]]
    info = bag_info(bag)
    assert info.custom_data == dict(CUSTOM, recovered='true')
    assert {t.name: t.offered_qos_profiles for t in info.topics} == dict.fromkeys(
        info.counts, (OFFERED,)
    )
    assert recover(bag) == bag and not needs_recovery(bag)  # complete now: nothing to do


def test_recover_to_output_and_complete_input(tmp_path: Path) -> None:
    write_bag(tmp_path / 'run1')
    shutil.copytree(tmp_path / 'run1', tmp_path / 'copy')
    (tmp_path / 'copy' / 'metadata.yaml').unlink()
    out = recover(tmp_path / 'copy', tmp_path / 'out')
    assert out == tmp_path / 'out'
    assert bag_info(out).counts == bag_info(tmp_path / 'run1').counts
    assert 'recovered' not in bag_info(out).custom_data
    with pytest.raises(BagError, match='no bag'):
        recover(tmp_path / 'missing')
